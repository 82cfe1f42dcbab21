#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "hand/core/error.h"
#include "hand/rig/ik.h"
#include "hand_fixture.h"
#include "test_util.h"

using namespace hand;

namespace {

// Random angles inside the middle 80% of every DOF's range.
rig::Angles random_angles(const rig::Rig& r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.1, 0.9);
  rig::Angles a;
  for (const auto& j : r.joints)
    for (int d = 0; d < j.dofs; ++d)
      a[j.dof_names[d]] = j.range_deg(d, 0) + u(rng) * (j.range_deg(d, 1) - j.range_deg(d, 0));
  return a;
}

// Two points on every bone moved by a joint with DOFs, off the joint's centre, with their
// world positions at `truth`: the full pose is determined by them.
std::vector<rig::IkTarget> fk_targets(const test::TestHand& h, const rig::Angles& truth) {
  const auto W = rig::forward_kinematics(h.skeleton, h.rig, truth);
  std::vector<rig::IkTarget> targets;
  for (const auto& j : h.rig.joints) {
    if (j.dofs == 0) continue;
    const int b = h.skeleton.bone_index(j.child);
    for (const Eigen::Vector3d& off : {Eigen::Vector3d(4, 14, 3), Eigen::Vector3d(-6, 9, -4)}) {
      const Eigen::Vector3d p = j.center + off;
      targets.push_back(rig::point_target(j.child, p, W[b] * p));
    }
  }
  return targets;
}

double max_angle_error(const rig::Angles& a, const rig::Angles& b) {
  double e = 0;
  for (const auto& [name, v] : b) e = std::max(e, std::abs(a.at(name) - v));
  return e;
}

const rig::FingertipPad& pad_of(const std::vector<rig::FingertipPad>& pads, const std::string& n) {
  for (const auto& p : pads)
    if (p.bone == n) return p;
  throw Error("no pad " + n);
}

}  // namespace

TEST(Ik, ReachesTargetsGeneratedByFkWithinHalfAMillimetre) {
  const test::TestHand h = test::make_test_hand();
  double worst = 0, ms = 0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    rig::Angles out;
    const rig::IkSummary s =
        rig::inverse_kinematics(h.skeleton, h.rig, fk_targets(h, random_angles(h.rig, seed)), {},
                                rig::IkOptions{}, out);
    worst = std::max(worst, s.max_position_error_mm);
    ms += 1e3 * s.seconds / 5;
    EXPECT_TRUE(s.all_reached) << "seed " << seed << ": " << s.message;
  }
  std::cout << "[ IK ] FK targets: worst position error " << worst << " mm, " << ms
            << " ms per solve (23 DOF, 34 point targets)\n";
  EXPECT_LT(worst, 0.5);
}

TEST(Ik, RecoversTheGeneratingAngles) {
  const test::TestHand h = test::make_test_hand();
  // The regulariser pulls towards the start (0) by about lambda^2 |q - q0| / |J|^2; with a
  // weak one the solution is the generating pose.
  rig::IkOptions o;
  o.regularization = 1e-4;
  double worst = 0;
  for (unsigned seed = 11; seed <= 15; ++seed) {
    const rig::Angles truth = random_angles(h.rig, seed);
    rig::Angles out;
    rig::inverse_kinematics(h.skeleton, h.rig, fk_targets(h, truth), {}, o, out);
    worst = std::max(worst, max_angle_error(out, truth));
  }
  std::cout << "[ IK ] worst angle error " << worst << " deg\n";
  EXPECT_LT(worst, 0.01);
}

TEST(Ik, DefaultRegularisationBiasesTheAnglesLittle) {
  const test::TestHand h = test::make_test_hand();
  const rig::Angles truth = random_angles(h.rig, 12);
  rig::Angles out;
  rig::inverse_kinematics(h.skeleton, h.rig, fk_targets(h, truth), {}, rig::IkOptions{}, out);
  const double e = max_angle_error(out, truth);
  std::cout << "[ IK ] default regularisation: worst angle error " << e << " deg\n";
  EXPECT_LT(e, 1.0);
}

TEST(Ik, PartialModelRecoversAnglesOfAPartialRig) {
  const test::TestHand h = test::make_test_hand(false);
  const rig::Angles truth = random_angles(h.rig, 21);
  rig::IkOptions o;
  o.with_residuals = false;
  rig::Angles out;
  const rig::IkSummary s =
      rig::inverse_kinematics(h.skeleton, h.rig, fk_targets(h, truth), {}, o, out);
  EXPECT_LT(s.max_position_error_mm, 0.5);
  EXPECT_LT(max_angle_error(out, truth), 1.0);
}

TEST(Ik, UnreachableTargetsKeepEveryAngleInsideItsLimits) {
  const test::TestHand h = test::make_test_hand();
  // Every fingertip pulled 300 mm backwards and dorsally: far outside the hand's reach.
  std::vector<rig::IkTarget> targets;
  for (const auto& [bone, V] : h.distal_vertices) {
    const Eigen::Vector3d tip = V.colwise().mean().transpose();
    targets.push_back(rig::point_target(bone, tip, tip + Eigen::Vector3d(40, -300, 200)));
    targets.push_back(rig::direction_target(bone, Eigen::Vector3d::UnitY(),
                                            Eigen::Vector3d(0, -1, 1).normalized()));
  }
  rig::Angles out;
  const rig::IkSummary s =
      rig::inverse_kinematics(h.skeleton, h.rig, targets, {}, rig::IkOptions{}, out);
  EXPECT_FALSE(s.all_reached);
  int at_limit = 0;
  for (const auto& j : h.rig.joints)
    for (int d = 0; d < j.dofs; ++d) {
      const double q = out.at(j.dof_names[d]);
      EXPECT_GE(q, j.range_deg(d, 0)) << j.dof_names[d];
      EXPECT_LE(q, j.range_deg(d, 1)) << j.dof_names[d];
      at_limit += q == j.range_deg(d, 0) || q == j.range_deg(d, 1);
    }
  EXPECT_GT(at_limit, 0) << "the targets pull some DOF against its limit";
}

TEST(Ik, StartOutsideTheLimitsIsClampedIn) {
  const test::TestHand h = test::make_test_hand();
  rig::Angles start{{"pip2_flex", 500.0}, {"mp3_abd", -90.0}};
  rig::Angles out;
  rig::inverse_kinematics(h.skeleton, h.rig, {}, start, rig::IkOptions{}, out);
  EXPECT_DOUBLE_EQ(out.at("pip2_flex"), 110.0);
  EXPECT_DOUBLE_EQ(out.at("mp3_abd"), -20.0);
}

TEST(Ik, DirectionTargetTurnsTheBoneWithinATenthOfADegree) {
  const test::TestHand h = test::make_test_hand();
  const rig::Angles truth{{"mp2_flex", 35.0}, {"mp2_abd", -8.0}};
  const auto W = rig::forward_kinematics(h.skeleton, h.rig, truth);
  const Eigen::Vector3d u(0.1, 1, -0.05);
  const Eigen::Vector3d goal = W[h.skeleton.bone_index("prox2")].linear() * u.normalized();
  rig::Angles out;
  const rig::IkSummary s = rig::inverse_kinematics(
      h.skeleton, h.rig, {rig::direction_target("prox2", u, goal)}, {}, rig::IkOptions{}, out);
  EXPECT_LT(s.max_direction_error_deg, 0.1);
  EXPECT_TRUE(s.targets[0].reached);
}

TEST(Ik, FixedDofsKeepTheirStartValue) {
  const test::TestHand h = test::make_test_hand();
  const rig::Angles truth = random_angles(h.rig, 31);
  rig::IkOptions o;
  o.fixed = {"mp2_flex", "dip5_flex"};
  const rig::Angles start{{"mp2_flex", 12.5}, {"dip5_flex", -3.0}};
  rig::Angles out;
  rig::inverse_kinematics(h.skeleton, h.rig, fk_targets(h, truth), start, o, out);
  EXPECT_EQ(out.at("mp2_flex"), 12.5);
  EXPECT_EQ(out.at("dip5_flex"), -3.0);
}

TEST(Ik, BadTargetsThrow) {
  const test::TestHand h = test::make_test_hand();
  rig::Angles out;
  auto solve = [&](const rig::IkTarget& t) {
    rig::inverse_kinematics(h.skeleton, h.rig, {t}, {}, rig::IkOptions{}, out);
  };
  test::expect_error(
      [&] { solve(rig::point_target("dist9", Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero())); },
      {"target 0", "unknown bone 'dist9'"});
  test::expect_error([&] {
    solve(rig::direction_target("dist2", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY()));
  }, {"direction", "zero"});
  test::expect_error([&] {
    solve(rig::point_target("dist2", Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), -1));
  }, {"weights"});
  rig::IkOptions o;
  o.fixed = {"nope_flex"};
  test::expect_error([&] { rig::inverse_kinematics(h.skeleton, h.rig, {}, {}, o, out); },
                     {"unknown fixed DOF 'nope_flex'"});
}

TEST(FingertipPads, NormalIsPalmarAndThePointOnThePalmarSurface) {
  const test::TestHand h = test::make_test_hand();
  const auto pads = rig::fingertip_pads(h.skeleton, h.rig, h.distal_vertices);
  ASSERT_EQ(pads.size(), 5u);
  const rig::FingertipPad& p = pad_of(pads, "dist3");
  // The fixture's palmar side is -z; its axes are tilted 3 degrees off the bone frame.
  EXPECT_GT(p.normal.dot(-Eigen::Vector3d::UnitZ()), std::cos(4 * M_PI / 180));
  EXPECT_GT(p.long_axis.dot(Eigen::Vector3d::UnitY()), std::cos(0.5 * M_PI / 180));
  // At 75% of the tube the palmar half-thickness is rz * taper = 1.9 * 0.82 = 1.55 mm below
  // the axis, which lies in the bone's mid-plane (z = 1 for ray 3).
  EXPECT_NEAR(p.point.z(), 1.0 - 1.55, 0.1);
  EXPECT_NEAR(p.length_mm, 19.0, 0.01);
}

TEST(FingertipPads, MissingMeshThrows) {
  const test::TestHand h = test::make_test_hand();
  auto V = h.distal_vertices;
  V.erase("dist4");
  test::expect_error([&] { rig::fingertip_pads(h.skeleton, h.rig, V); }, {"dist4", "mesh"});
}

TEST(Ik, ReachablePairTargetClosesTheGapAndOpposesTheNormals) {
  const test::TestHand h = test::make_test_hand();
  const auto pads = rig::fingertip_pads(h.skeleton, h.rig, h.distal_vertices);
  const auto& t = pad_of(pads, "dist1");
  // A pose where the thumb pad touches a point of the index's distal phalanx head-on: the
  // index's neutral point and normal that the thumb pad meets there.
  const rig::Angles truth{{"cmc1_flex", 30}, {"cmc1_abd", 5}, {"mp1_flex", 15},
                          {"dip1_flex", 10}, {"mp2_flex", 55}, {"pip2_flex", 45},
                          {"dip2_flex", 20}};
  const auto W = rig::forward_kinematics(h.skeleton, h.rig, truth);
  const rig::Rigid& A = W[h.skeleton.bone_index("dist1")];
  const rig::Rigid& B = W[h.skeleton.bone_index("dist2")];
  const Eigen::Vector3d pb = B.inverse() * (A * t.point);
  const Eigen::Vector3d nb = -(B.linear().transpose() * (A.linear() * t.normal));
  rig::Angles out;
  const rig::IkSummary s = rig::inverse_kinematics(
      h.skeleton, h.rig, {rig::pair_target("dist1", t.point, t.normal, "dist2", pb, nb)}, {},
      rig::IkOptions{}, out);
  std::cout << "[ IK ] reachable pair: gap " << s.targets[0].position_error_mm << " mm, normals "
            << s.targets[0].direction_error_deg << " deg from anti-parallel, " << 1e3 * s.seconds
            << " ms\n";
  EXPECT_LT(s.targets[0].position_error_mm, 0.5);
  EXPECT_LT(s.targets[0].direction_error_deg, 1.0);
}

TEST(Opposition, FramesAreWithinLimitsAndEased) {
  const test::TestHand h = test::make_test_hand();
  const auto pads = rig::fingertip_pads(h.skeleton, h.rig, h.distal_vertices);
  rig::OppositionOptions o;
  o.fps = 25;
  o.duration_s = 4;
  std::vector<rig::Angles> frames;
  const rig::OppositionSummary s = rig::opposition_sequence(h.skeleton, h.rig, pads, o, frames);
  ASSERT_EQ(frames.size(), 101u);
  EXPECT_EQ(s.frames, 101);
  for (const auto& k : s.keyframes)
    std::cout << "[ IK ] opposition " << k.finger << " at " << k.time_s << " s: gap " << k.gap_mm
              << " mm, normals " << k.normal_angle_deg << " deg, " << 1e3 * k.ik.seconds
              << " ms\n";
  double largest_step = 0;
  for (std::size_t f = 0; f < frames.size(); ++f)
    for (const auto& j : h.rig.joints)
      for (int d = 0; d < j.dofs; ++d) {
        const double q = frames[f].at(j.dof_names[d]);
        EXPECT_GE(q, j.range_deg(d, 0));
        EXPECT_LE(q, j.range_deg(d, 1));
        if (f > 0)
          largest_step = std::max(largest_step, std::abs(q - frames[f - 1].at(j.dof_names[d])));
      }
  // Rest at both ends; with 8 segments of 0.5 s the eased motion starts and stops at rest.
  for (const auto& [n, q] : frames.front()) EXPECT_EQ(q, 0.0) << n;
  for (const auto& [n, q] : frames.back()) EXPECT_NEAR(q, 0.0, 1e-12) << n;
  std::cout << "[ IK ] opposition: largest step between frames " << largest_step << " deg\n";
  EXPECT_LT(largest_step, 20.0);
}

TEST(Opposition, EveryContactClosesTheGap) {
  const test::TestHand h = test::make_test_hand();
  const auto pads = rig::fingertip_pads(h.skeleton, h.rig, h.distal_vertices);
  rig::OppositionOptions o;
  o.duration_s = 2;
  std::vector<rig::Angles> frames;
  const rig::OppositionSummary s = rig::opposition_sequence(h.skeleton, h.rig, pads, o, frames);
  ASSERT_EQ(s.keyframes.size(), 4u);
  // The fixture's thumb (like hphantom's) is pronated so that its nail faces radially; CMC I
  // and MP I (2 DOFs each) and IP then turn its pad to within 13-33° of facing each finger
  // pad (measured). With the nail 43° from dorsal they were 53-89° apart: the pads touched
  // edge on.
  double sum = 0;
  for (const auto& k : s.keyframes) {
    EXPECT_LT(k.gap_mm, 0.5) << k.finger;
    EXPECT_LT(k.normal_angle_deg, 40.0) << k.finger;
    sum += k.normal_angle_deg;
  }
  EXPECT_LT(sum / 4, 30.0);
}
