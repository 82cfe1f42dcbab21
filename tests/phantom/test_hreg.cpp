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
#include "hand/reg/image_refine.h"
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
// rotation error median <= 0.3°, max <= 1°, translation median <= 0.1 mm.
// Surface ICP alone (the paper's method) measured: median 0.62°, max 4.9° (carpals: trapezoid,
// pisiform, lunate), translation median 0.03 mm: segmentation noise at 0.5 mm (mean surface
// distance 0.08 mm) on the smallest bones. Refined on the scans (refine_pose): median 0.07°,
// max 0.93° (trapezoid), translation median 0.010 mm.
TEST(PhantomHreg, RegistersTheSegmentedFistAt05mm) {
  const std::string subject = HAND_FIXTURE_SUBJECT05;
  const rig::Skeleton sk = rig::load_skeleton(subject + "/skeleton.json");
  const rig::PoseTransforms truth = rig::load_transforms(subject + "/truth/transforms.json");
  std::vector<int> ids;
  for (const auto& b : sk.bones) ids.push_back(b.label);
  struct Scan {
    Volume mri, labels;
    std::vector<TriMesh> meshes;
  };
  auto scan = [&](const std::string& pose) {
    Scan s;
    s.mri = io::read_volume(subject + "/mri/" + pose + ".nii.gz");
    const Volume seeds = io::read_volume(subject + "/seeds/" + pose + ".nii.gz");
    s.labels = seg::segment_bones(s.mri, seeds, sk, seg::SegmentOptions{});
    s.meshes = seg::label_surfaces(s.labels, ids);
    return s;
  };
  const Scan neutral = scan("p00"), fist = scan("p01");
  std::vector<reg::BoneRegistration> reg = reg::register_pose(sk, neutral.meshes, fist.meshes);
  const std::vector<reg::BoneRegistration> surface = reg;
  reg::refine_pose(reg::image_templates(neutral.mri, neutral.labels, ids), fist.mri, reg);
  const auto& bones = truth.poses.at("p01");
  struct Errors {
    std::vector<double> rot, trans;
    void add(const Eigen::Isometry3d& R, const rig::Rigid& T, const Eigen::Vector3d& c) {
      rot.push_back(Eigen::AngleAxisd(R.linear() * T.linear().transpose()).angle() * 180 / kPi);
      trans.push_back((R * c - T * c).norm());
    }
    double max_rot() const { return *std::max_element(rot.begin(), rot.end()); }
    void print(const char* what) const {
      std::printf("p01 %s: rotation error median %.3f max %.3f deg, translation error median %.3f max "
                  "%.3f mm\n",
                  what, median(rot), max_rot(), median(trans), *std::max_element(trans.begin(), trans.end()));
    }
  } icp, refined;
  int accepted = 0;
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const std::string& name = sk.bones[b].name;
    ASSERT_TRUE(reg[b].present) << name;
    const Eigen::Vector3d c = neutral.meshes[b].V.colwise().mean().transpose();
    icp.add(surface[b].transform, bones.at(name), c);
    refined.add(reg[b].transform, bones.at(name), c);
    accepted += reg[b].image.accepted;
    std::printf("p01 %-10s surface ICP %.3f deg / %.3f mm (%s); refined on the scans %.3f deg / %.3f mm "
                "(%d voxels, residual %.3f -> %.3f)%s%s\n",
                name.c_str(), icp.rot.back(), icp.trans.back(), surface[b].summary.hypothesis.c_str(),
                refined.rot.back(), refined.trans.back(), reg[b].image.samples, reg[b].image.residual_initial,
                reg[b].image.residual_final, reg[b].image.message.empty() ? "" : " ", reg[b].image.message.c_str());
  }
  icp.print("surface ICP");
  refined.print("refined on the scans");
  // Surface ICP alone: what it reached before the refinement (guards the start it gets).
  EXPECT_LE(median(icp.rot), 1.0);
  EXPECT_LE(icp.max_rot(), 6.0);
  // Refined: the targets.
  EXPECT_GE(accepted, 25);
  EXPECT_LE(median(refined.rot), 0.3);
  EXPECT_LE(refined.max_rot(), 1.0);
  EXPECT_LE(median(refined.trans), 0.1);
}
