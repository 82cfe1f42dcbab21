// The rig fit (issue 6) on the phantom's ground truth: its truth rig, its 12 built-in poses
// and their root motions, composed by forward kinematics exactly as hphantom writes
// truth/transforms.json; bone geometry from the fixture subject's neutral truth meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "anatomy.h"
#include "hand/io/mesh_io.h"
#include "hand/rig/fit.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "poses.h"

using namespace hand;

namespace {

constexpr double kDeg = 180 / 3.14159265358979323846;

double angle_deg(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kDeg;
}

double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& a) {
  const Eigen::Vector3d d = p - c;
  return (d - d.dot(a.normalized()) * a.normalized()).norm();
}

struct Truth {
  rig::Skeleton sk;
  rig::Rig rig;
  std::vector<phantom::PoseSpec> poses;
  rig::BoneGeometry geometry;
};

const Truth& truth() {
  static const Truth t = [] {
    Truth t;
    t.sk = rig::default_skeleton();
    const phantom::Anatomy A = phantom::build_anatomy(t.sk);
    t.rig = phantom::build_truth_rig(A, 1);  // hphantom's default --seed
    t.poses = phantom::builtin_poses();
    std::vector<Eigen::MatrixXd> V;
    for (const auto& b : t.sk.bones)
      V.push_back(io::read_mesh(std::string(HAND_FIXTURE_SUBJECT) + "/truth/bones/p00/full/" + b.name + ".obj").V);
    t.geometry = rig::bone_geometry(V);
    return t;
  }();
  return t;
}

rig::PoseTransforms transforms_of(const rig::Rig& r) {
  const Truth& t = truth();
  return phantom::pose_transforms(t.sk, r, t.poses, 1);
}

rig::Rig without_residuals(rig::Rig r) {
  for (auto& j : r.joints)
    for (int k = 0; k < 3; ++k) j.residual_translation[k].c.resize(0), j.residual_rotation[k].c.resize(0);
  return r;
}

}  // namespace

// The target on truth transforms: axes within 0.05°, centres within 0.02 mm. The
// phantom's residuals (1-2°, 0.2-0.5 mm, eq. 2) are confounded with the axis and centre
// (a residual rotation that grows linearly with the angle is a tilt of the axis), so the
// truth is identifiable only without them; with them, see the next test. Signs and angle
// conventions must match the truth rig's, unaligned.
TEST(HrigFit, ResidualFreeTruthRigRecovered) {
  const Truth& t = truth();
  const rig::Rig exact = without_residuals(t.rig);
  rig::FitSummary s;
  const rig::Rig fit = rig::fit_rig(t.sk, transforms_of(exact), t.geometry, {}, &s);
  double worst_axis = 0, worst_centre = 0, worst_angle = 0;
  for (const auto& j : exact.joints) {
    if (j.dofs == 0) continue;
    const rig::RigJoint& f = fit.joints[fit.joint_index(j.name)];
    worst_axis = std::max(worst_axis, angle_deg(f.axis_a, j.axis_a));
    if (j.dofs == 2) worst_axis = std::max(worst_axis, angle_deg(f.axis_b, j.axis_b));
    const double c = j.dofs == 1 ? line_distance(f.center, j.center, j.axis_a) : (f.center - j.center).norm();
    worst_centre = std::max(worst_centre, c);
    EXPECT_LT(angle_deg(f.axis_a, j.axis_a), 0.05) << j.name;
    if (j.dofs == 2) {
      EXPECT_LT(angle_deg(f.axis_b, j.axis_b), 0.05) << j.name;
    }
    EXPECT_LT(c, 0.02) << j.name;
  }
  for (std::size_t p = 0; p < t.poses.size(); ++p)
    for (const auto& [dof, deg] : t.poses[p].angles) {
      const double got = s.angles.at(phantom::pose_name(static_cast<int>(p))).at(dof);
      worst_angle = std::max(worst_angle, std::abs(got - deg));
      EXPECT_NEAR(got, deg, 0.05) << phantom::pose_name(static_cast<int>(p)) << " " << dof;
    }
  std::printf("residual-free truth: worst axis %.2e deg, centre %.2e mm, angle %.2e deg; fit %.3f s\n",
              worst_axis, worst_centre, worst_angle, s.seconds);
}

// With the truth residuals: the full model (eq. 2) must explain the poses far better than the
// partial one (the paper's Table 1 ordering), and posing the fitted rig at the fitted angles
// must reproduce every bone's truth transform within the full model's error.
TEST(HrigFit, FullModelBeatsPartialOnTruthTransforms) {
  const Truth& t = truth();
  const rig::PoseTransforms T = transforms_of(t.rig);
  rig::FitSummary s;
  const rig::Rig fit = rig::fit_rig(t.sk, T, t.geometry, {}, &s);
  std::printf("%s%s", rig::report_table(s).c_str(), rig::report_table(s, true).c_str());
  double worst_axis = 0, worst_centre = 0;
  for (const auto& j : t.rig.joints) {
    if (j.dofs == 0) continue;
    const rig::RigJoint& f = fit.joints[fit.joint_index(j.name)];
    const double a = std::max(angle_deg(f.axis_a, j.axis_a), j.dofs == 2 ? angle_deg(f.axis_b, j.axis_b) : 0.0);
    worst_axis = std::max(worst_axis, a);
    const double c = j.dofs == 1 ? line_distance(f.center, j.center, j.axis_a) : (f.center - j.center).norm();
    worst_centre = std::max(worst_centre, c);
    std::printf("  %-5s axis %.3f deg, centre %.3f mm off the truth\n", j.name.c_str(), a, c);
  }
  std::printf("with residuals: worst axis %.3f deg, centre %.3f mm off the truth rig\n", worst_axis, worst_centre);
  // The truth residuals reach 1.2-1.8° and 0.25-0.45 mm at the range ends, but their part
  // linear in the angle is a tilt of the axis and a shift of the centre: the fit absorbs it
  // (measured: axes 0.5-2.4° and centres 0.08-0.46 mm off the truth, the most where the range
  // is small: cmc4 spans 20°). What is left for the residual functions (eq. 2) is the curved
  // part: measured PM 0.062° / 0.060 mm against FM 0.017° / 0.002 mm (FM max 0.29°, mp1).
  EXPECT_GT(s.average.pm_rot_deg, 0.03);
  EXPECT_LT(s.average.fm_rot_deg, 0.5 * s.average.pm_rot_deg);
  EXPECT_LT(s.average.fm_trans_mm, 0.25 * s.average.pm_trans_mm);
  EXPECT_LT(s.average.fm_rot_max_deg, 0.3);
  EXPECT_LT(s.average.fm_trans_max_mm, 0.1);
  // No sign flip or swapped axes (those are 90-180° off), only the absorbed residual. This
  // needs the poses to vary each 2-DOF joint's angles independently: with cmc1's flexion and
  // abduction on one diagonal its axes were 7.3° off.
  EXPECT_LT(worst_axis, 5.0);
  EXPECT_LT(worst_centre, 1.0);

  // Posing round trip through forward kinematics, root from the data.
  double rot = 0, trans = 0;
  for (std::size_t p = 0; p < t.poses.size(); ++p) {
    const std::string pose = phantom::pose_name(static_cast<int>(p));
    const auto& truthT = T.poses.at(pose);
    const rig::Rigid root = truthT.at(t.sk.bones[t.sk.root()].name);
    const auto got = rig::forward_kinematics(t.sk, fit, s.angles.at(pose), root);
    for (std::size_t b = 0; b < t.sk.bones.size(); ++b) {
      const rig::Rigid& want = truthT.at(t.sk.bones[b].name);
      rot = std::max(rot, Eigen::AngleAxisd(got[b].linear().transpose() * want.linear()).angle() * kDeg);
      // Displacement error at the bone's neutral centroid.
      const Eigen::Vector3d c = t.geometry.centroid[b];
      trans = std::max(trans, (got[b] * c - want * c).norm());
    }
  }
  std::printf("posing round trip: max rotation %.3f deg, max centroid displacement %.3f mm\n", rot, trans);
  // Errors accumulate down a finger (up to 4 joints): 4 times the per-joint bound.
  EXPECT_LT(rot, 4 * 0.3);
  EXPECT_LT(trans, 1.0);
  // An unseen pose is predicted better with the residual functions than without (measured
  // 0.050° / 0.006 mm against 0.094° / 0.069 mm): the ridge of fit_residuals keeps the
  // quadratics from extrapolating wildly.
  EXPECT_LT(s.loo_average.fm_rot_deg, s.loo_average.pm_rot_deg);
  EXPECT_LT(s.loo_average.fm_trans_mm, 0.5 * s.loo_average.pm_trans_mm);
}

// The paper's baseline: pivots at the parent's head centre and axes from the child's
// principal directions miss the true joints by millimetres and degrees.
TEST(HrigFit, NaiveRigIsWorseThanTheFittedRig) {
  const Truth& t = truth();
  const rig::PoseTransforms T = transforms_of(t.rig);
  rig::FitSummary fs, ns;
  rig::fit_rig(t.sk, T, t.geometry, {}, &fs);
  const rig::Rig naive = rig::naive_rig(t.sk, T, t.geometry, {}, &ns);
  EXPECT_EQ(naive.model, "naive");
  std::printf("naive: %s", rig::report_table(ns).c_str());
  EXPECT_GT(ns.average.fm_rot_deg, 2 * fs.average.fm_rot_deg);
  EXPECT_GT(ns.average.fm_trans_mm, 2 * fs.average.fm_trans_mm);
}
