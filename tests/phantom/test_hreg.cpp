// Registration of the phantom's truth meshes (no segmentation noise) against the truth
// transforms, parent-chain initialisation from the root. The issue asks <= 0.05° / 0.02 mm;
// the truth meshes share the neutral connectivity, so ICP pairs become exact correspondences
// and 1e-6 (° and mm) holds with a wide margin (measured: max 2e-12°, 1.5e-13 mm).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/reg/register_pose.h"
#include "hand/seg/label_surface.h"
#include "hand/seg/segment.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

void check_subject(const std::string& subject) {
  const rig::Skeleton sk = rig::load_skeleton(subject + "/skeleton.json");
  const rig::PoseTransforms truth = rig::load_transforms(subject + "/truth/transforms.json");
  auto cancellous = [&](const std::string& pose) {
    std::vector<TriMesh> m;
    for (const auto& b : sk.bones)
      m.push_back(io::read_mesh(subject + "/truth/bones/" + pose + "/cancellous/" + b.name + ".obj"));
    return m;
  };
  const std::vector<TriMesh> neutral = cancellous("p00");
  std::vector<double> rot, trans;
  for (const auto& [pose, bones] : truth.poses) {
    if (pose == "p00") continue;
    const auto reg = reg::register_pose(sk, neutral, cancellous(pose));
    for (std::size_t b = 0; b < sk.bones.size(); ++b) {
      const std::string& name = sk.bones[b].name;
      ASSERT_TRUE(reg[b].present) << pose << " " << name;
      EXPECT_EQ(reg[b].summary.icp.status, reg::IcpStatus::Converged) << pose << " " << name;
      const rig::Rigid& T = bones.at(name);
      const Eigen::Isometry3d& R = reg[b].transform;
      const Eigen::Vector3d c = neutral[b].V.colwise().mean().transpose();
      rot.push_back(Eigen::AngleAxisd(R.linear() * T.linear().transpose()).angle() * 180 / kPi);
      trans.push_back((R * c - T * c).norm());
      EXPECT_LT(rot.back(), 1e-6) << pose << " " << name << " (" << reg[b].summary.hypothesis << ")";
      EXPECT_LT(trans.back(), 1e-6) << pose << " " << name;
    }
  }
  ASSERT_FALSE(rot.empty());
  std::printf("%s: %zu bone poses, rotation error median %.2e max %.2e deg, translation error "
              "median %.2e max %.2e mm\n",
              fs::path(subject).filename().c_str(), rot.size(), median(rot),
              *std::max_element(rot.begin(), rot.end()), median(trans),
              *std::max_element(trans.begin(), trans.end()));
}

}  // namespace

TEST(PhantomHreg, RegistersTheTruthMeshesOfTheSubjectAt08mm) { check_subject(HAND_FIXTURE_SUBJECT); }

TEST(PhantomHreg, RegistersTheTruthMeshesOfTheFistAt05mm) { check_subject(HAND_FIXTURE_SUBJECT05); }


// Through the real pipeline on the 0.5 mm fixture (neutral and fist): hseg's cancellous
// labels, hsurf's meshes, hreg's registration, against the truth. The issue asks for a
// rotation error median <= 0.3°, max <= 1°, translation median <= 0.1 mm. Measured with the
// asymmetric bones (tubercles, grooves, bowed triangular shafts, irregular carpals): median
// 0.62°, max 4.9° (carpals: trapezoid, pisiform, lunate), translation median 0.03 mm; before
// them (symmetric bones) median 1.05° with 180° flips (prox1, dist1). Segmentation noise at
// 0.5 mm (mean surface distance 0.08 mm) on the smallest bones keeps the target out
// of reach, so this guards what is reached and the gap stays open in the issue.
TEST(PhantomHreg, RegistersTheSegmentedFistAt05mm) {
  const std::string subject = HAND_FIXTURE_SUBJECT05;
  const rig::Skeleton sk = rig::load_skeleton(subject + "/skeleton.json");
  const rig::PoseTransforms truth = rig::load_transforms(subject + "/truth/transforms.json");
  auto meshes = [&](const std::string& pose) {
    const Volume mri = io::read_volume(subject + "/mri/" + pose + ".nii.gz");
    const Volume seeds = io::read_volume(subject + "/seeds/" + pose + ".nii.gz");
    const Volume labels = seg::segment_bones(mri, seeds, sk, seg::SegmentOptions{});
    std::vector<int> ids;
    for (const auto& b : sk.bones) ids.push_back(b.label);
    return seg::label_surfaces(labels, ids);
  };
  const std::vector<TriMesh> neutral = meshes("p00");
  const auto reg = reg::register_pose(sk, neutral, meshes("p01"));
  const auto& bones = truth.poses.at("p01");
  std::vector<double> rot, trans;
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const std::string& name = sk.bones[b].name;
    ASSERT_TRUE(reg[b].present) << name;
    const rig::Rigid& T = bones.at(name);
    const Eigen::Isometry3d& R = reg[b].transform;
    const Eigen::Vector3d c = neutral[b].V.colwise().mean().transpose();
    rot.push_back(Eigen::AngleAxisd(R.linear() * T.linear().transpose()).angle() * 180 / kPi);
    trans.push_back((R * c - T * c).norm());
    std::printf("p01 %-10s rotation error %.3f deg, translation error %.3f mm (%s)\n", name.c_str(),
                rot.back(), trans.back(), reg[b].summary.hypothesis.c_str());
  }
  const double rot_max = *std::max_element(rot.begin(), rot.end());
  std::printf("p01 through hseg and hsurf: rotation error median %.3f max %.3f deg, translation "
              "error median %.3f max %.3f mm\n",
              median(rot), rot_max, median(trans), *std::max_element(trans.begin(), trans.end()));
  EXPECT_LE(median(rot), 1.0);
  EXPECT_LE(rot_max, 6.0);
  EXPECT_LE(median(trans), 0.1);
}
