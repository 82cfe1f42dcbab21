// hview's library parts that need no display: cameras, the hand frame, colours, frame names,
// label-map slices.
#include <gtest/gtest.h>

#include <cmath>

#include "hand/rig/skeleton.h"
#include "hand/seg/label_files.h"
#include "hand/view/camera.h"
#include "hand/view/colours.h"
#include "hand/view/frames.h"
#include "hand/view/scene.h"
#include "test_util.h"
#include "view/project.h"

using namespace hand;

namespace {

// A rig with MP and PIP II-V centres laid out as hphantom's hand (x ulnar, y distal, z dorsal),
// rotated by R; flexion about -x, so that positive angles move the fingers palmar (-z).
rig::Rig hand_rig(const Eigen::Matrix3d& R) {
  rig::Rig r;
  for (int f = 2; f <= 5; ++f)
    for (int level = 0; level < 2; ++level) {
      rig::RigJoint j;
      j.name = (level == 0 ? "mp" : "pip") + std::to_string(f);
      j.dofs = 1;
      j.center = R * Eigen::Vector3d(18.0 * (f - 3), 70.0 + 45.0 * level, 0);
      j.axis_a = R * Eigen::Vector3d(-1, 0, 0);
      r.joints.push_back(j);
    }
  return r;
}

}  // namespace

TEST(ViewCamera, FitKeepsEveryPointInsideTheMargin) {
  Eigen::MatrixXd P(5, 3);
  P << 0, 0, 0, 100, 20, 5, -30, 180, -10, 40, 60, 30, 10, -20, 0;
  for (view::View v : {view::View::Palm, view::View::Back, view::View::Side, view::View::Radial, view::View::Ulnar}) {
    const view::Camera c = view::fit_camera(v, view::HandFrame{}, P, 1.6, 25, 0.05);
    double worst = 0;  // the largest fraction of the half-picture a point reaches
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      const Eigen::Vector2d q = test::project(c, 1600, 1000, P.row(i).transpose());
      worst = std::max({worst, std::abs(q.x() - 800) / 800, std::abs(q.y() - 500) / 500});
    }
    EXPECT_LE(worst, 0.9 + 1e-9) << view::view_name(v);  // 1 - 2 * margin
    EXPECT_GE(worst, 0.85) << view::view_name(v) << ": the fit should be tight";
  }
}

TEST(ViewCamera, PalmViewLooksAtThePalmWithTheThumbRightWhenUpright) {
  Eigen::MatrixXd P(2, 3);
  P << -60, 0, 0, 60, 200, 0;
  const view::Camera c = view::fit_camera(view::View::Palm, view::HandFrame{}, P, 0.8);
  EXPECT_LT((c.position - c.focal_point).normalized().z(), -0.999);  // eye on the palmar side
  EXPECT_GT(c.view_up.y(), 0.999);                                 // fingers up
  // Radial (-x) is on the right of a palm view of a right hand.
  EXPECT_GT(test::project(c, 800, 1000, Eigen::Vector3d(-50, 100, 0)).x(), 400);
  // A landscape picture lays the hand down, fingers to the right.
  const view::Camera wide = view::fit_camera(view::View::Palm, view::HandFrame{}, P, 1.6);
  EXPECT_GT(test::project(wide, 1600, 1000, Eigen::Vector3d(0, 200, 0)).x(),
            test::project(wide, 1600, 1000, Eigen::Vector3d(0, 0, 0)).x() + 100);
}

TEST(ViewCamera, JsonRoundTripAndBadCameras) {
  view::Camera c;
  c.position = {1, 2, 300}, c.focal_point = {1, 2, 3}, c.view_up = {0, 1, 0}, c.view_angle_deg = 20;
  const view::Camera d = view::camera_from_json(view::camera_to_json(c), "cam");
  EXPECT_EQ(d.position, c.position);
  EXPECT_EQ(d.view_angle_deg, 20);
  nlohmann::json j = view::camera_to_json(c);
  j["focal_point"] = j["position"];
  test::expect_error([&] { view::camera_from_json(j, "cam.json"); }, {"cam.json", "coincide"});
  j = view::camera_to_json(c);
  j["view_up"] = {0, 0, 1};
  test::expect_error([&] { view::camera_from_json(j, "cam.json"); }, {"cam.json", "view_up"});
  j.erase("position");
  test::expect_error([&] { view::camera_from_json(j, "cam.json"); }, {"cam.json", "position"});
}

TEST(ViewCamera, HandFrameFollowsTheRig) {
  const view::HandFrame f = view::hand_frame(hand_rig(Eigen::Matrix3d::Identity()));
  EXPECT_NEAR(f.distal.y(), 1, 1e-12);
  EXPECT_NEAR(f.dorsal.z(), 1, 1e-12);
  EXPECT_NEAR(f.ulnar.x(), 1, 1e-12);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const view::HandFrame g = view::hand_frame(hand_rig(R));
  EXPECT_LT((g.distal - R.col(1)).norm(), 1e-12);
  EXPECT_LT((g.dorsal - R.col(2)).norm(), 1e-12);
  EXPECT_LT((g.ulnar - R.col(0)).norm(), 1e-12);
  // Without the finger joints: hphantom's world axes.
  EXPECT_EQ(view::hand_frame(rig::Rig{}).distal, Eigen::Vector3d::UnitY());
}

TEST(ViewColours, BonesKeepTheirLabelColourAndOtherNamesAHashedOne) {
  const rig::Skeleton s = rig::default_skeleton();
  for (const char* name : {"mc2", "prox3", "capitate"}) {
    unsigned char c[3];
    seg::label_colour(s.bones[s.bone_index(name)].label, c);
    const auto rgb = view::to_rgb8(view::bone_colour(name));
    EXPECT_EQ(rgb[0], c[0]);
    EXPECT_EQ(rgb[1], c[1]);
    EXPECT_EQ(rgb[2], c[2]);
  }
  EXPECT_EQ(view::bone_colour("my_bone"), view::bone_colour("my_bone"));
  EXPECT_NE(view::bone_colour("my_bone"), view::bone_colour("your_bone"));
  EXPECT_NE(view::material_colour("crease"), view::material_colour("dorsal"));
}

TEST(ViewFrames, OutputNamesCarryTheFrameNumber) {
  EXPECT_EQ(view::frame_output("out/f%04d.png", "sim/a/f0012.obj", 3), "out/f0012.png");
  EXPECT_EQ(view::frame_output("x%d-100%%.png", "skin.obj", 7), "x7-100%.png");
  test::expect_error([] { view::frame_output("out/f.png", "f1.obj", 0); }, {"out/f.png", "%04d"});
  test::expect_error([] { view::frame_output("%d%d.png", "f1.obj", 0); }, {"%d%d.png"});
  test::expect_error([] { view::frame_output("%s.png", "f1.obj", 0); }, {"%s.png"});
  test::expect_error([] { view::glob_files("/nonexistent-hview/f*.obj"); }, {"no file matches"});
}

TEST(ViewSlices, LabelsShowInTheirBonesColoursAtThePhysicalAspect) {
  // 40 x 60 x 10 voxels of 0.5 x 0.5 x 2 mm (20 x 30 x 20 mm); mc2 (label) in a bright box
  // of 10 x 20 x 8 mm: the picture shows the box and 3 mm around it.
  const rig::Skeleton s = rig::default_skeleton();
  const int mc2 = s.bones[s.bone_index("mc2")].label;
  auto mri = std::make_shared<Volume>(Eigen::Vector3i(40, 60, 10), Eigen::Vector3d(0.5, 0.5, 2), 100.f);
  auto lab = std::make_shared<Volume>(Eigen::Vector3i(40, 60, 10), Eigen::Vector3d(0.5, 0.5, 2), 0.f);
  lab->kind = VoxelKind::Label;
  for (int k = 3; k < 7; ++k)
    for (int j = 10; j < 50; ++j)
      for (int i = 10; i < 30; ++i) lab->at(i, j, k) = static_cast<float>(mc2), mri->at(i, j, k) = 300.f;
  const view::ImageItem item = view::slices_item(mri, lab, s);
  const io::Image img = item.draw(1000, 1000);
  // Cropped (whole voxels, 3 mm padding): i 4..35 (16 mm), j 4..55 (26 mm), k 1..8 (16 mm).
  // Width: j + gap + k; height: i + gap + k; the gap 2% of the larger sum.
  const double gap = 0.02 * 42;
  EXPECT_NEAR(static_cast<double>(img.width) / img.height, (42 + gap) / (32 + gap), 0.01);
  // Inside the bone (grey 1 at the window's top): 0.58 grey + 0.42 colour.
  const auto want = view::to_rgb8(0.58 * Eigen::Vector3d::Ones() + 0.42 * view::bone_colour("mc2"));
  int tinted = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::uint8_t* p = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * 3];
      if (std::abs(p[0] - want[0]) < 3 && std::abs(p[1] - want[1]) < 3 && std::abs(p[2] - want[2]) < 3) ++tinted;
    }
  // Three cuts through the box: 10 x 20, 10 x 8 and 20 x 8 mm.
  const double px_per_mm = 1000 / (42 + gap);
  EXPECT_GT(tinted, 0.7 * (200 + 80 + 160) * px_per_mm * px_per_mm) << "mc2's inside is not tinted";
  auto other = std::make_shared<Volume>(Eigen::Vector3i(40, 60, 11), Eigen::Vector3d(0.5, 0.5, 2), 0.f);
  test::expect_error([&] { view::slices_item(mri, other, s, "seg.nii.gz"); }, {"seg.nii.gz", "grid"});
}
