#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "hand/core/error.h"
#include "hand/io/json.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "test_util.h"

using namespace hand;
using nlohmann::json;
using rig::Rigid;

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double d : v) x[i++] = d;
  return x;
}

Eigen::MatrixX2d box(std::initializer_list<std::pair<double, double>> rows) {
  Eigen::MatrixX2d b(static_cast<Eigen::Index>(rows.size()), 2);
  Eigen::Index i = 0;
  for (auto [lo, hi] : rows) b.row(i++) << lo, hi;
  return b;
}

double max_abs_diff(const Rigid& A, const Rigid& B) {
  return (A.matrix() - B.matrix()).cwiseAbs().maxCoeff();
}

Eigen::Vector3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

// Central finite-difference gradient of the polynomial's extension at q.
Eigen::VectorXd fd_gradient(const rig::Quadratic& f, const Eigen::VectorXd& q,
                            const Eigen::MatrixX2d& b, double h) {
  Eigen::VectorXd g(q.size());
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    Eigen::VectorXd p = q, m = q;
    p[i] += h;
    m[i] -= h;
    g[i] = (f.value(p, b) - f.value(m, b)) / (2 * h);
  }
  return g;
}

// A 1-DOF joint about a tilted axis through a non-trivial centre, with residuals.
rig::RigJoint one_dof_joint() {
  rig::RigJoint j;
  j.name = "j1";
  j.parent = "root";
  j.child = "a";
  j.dofs = 1;
  j.dof_names = {"j1_flex"};
  j.axis_a = Eigen::Vector3d(1, 2, -0.5).normalized();
  j.center = Eigen::Vector3d(10, -4, 7);
  j.range_deg = box({{-10, 90}});
  j.sampled_deg = box({{0, 80}});
  j.residual_translation[0].c = vec({0.1, 0.01, -2e-4});
  j.residual_translation[2].c = vec({-0.2, 0.003, 1e-4});
  j.residual_rotation[1].c = vec({0.5, -0.02, 3e-4});
  return j;
}

rig::RigJoint two_dof_joint() {
  rig::RigJoint j;
  j.name = "j2";
  j.parent = "a";
  j.child = "b";
  j.dofs = 2;
  j.dof_names = {"j2_flex", "j2_abd"};
  j.axis_a = Eigen::Vector3d(0.2, 1, 0.1).normalized();
  j.axis_b = j.axis_a.cross(Eigen::Vector3d::UnitX()).normalized();
  j.center = Eigen::Vector3d(30, 1, -2);
  j.range_deg = box({{-20, 90}, {-20, 20}});
  j.sampled_deg = box({{0, 70}, {-15, 15}});
  for (int k = 0; k < 3; ++k) {
    j.residual_translation[k].c = vec({0.1 * k, 0.01, -0.02, 1e-4, -2e-4, 3e-4 * k});
    j.residual_rotation[k].c = vec({-0.3, 0.02 * k, 0.01, -1e-4, 1e-4 * k, 2e-4});
  }
  return j;
}

rig::RigJoint zero_dof_joint() {
  rig::RigJoint j;
  j.name = "j3";
  j.parent = "b";
  j.child = "d";
  j.dofs = 0;
  j.offset = Rigid::Identity();
  j.offset.linear() = rig::axis_rotation(Eigen::Vector3d(0, 0.6, 0.8), 1.5);
  j.offset.translation() = Eigen::Vector3d(0.3, -0.1, 0.05);
  return j;
}

rig::Rig chain_rig() {
  rig::Rig r;
  r.joints = {one_dof_joint(), two_dof_joint(), zero_dof_joint()};
  return r;
}

// root -> a (j1, 1 DOF) -> b (j2, 2 DOF) -> d (j3, 0 DOF); c hangs off root without a joint.
rig::Skeleton chain_skeleton() {
  return rig::skeleton_from_json(json::parse(R"({
    "bones": [{"name": "root", "label": 2, "parent": null},
              {"name": "a", "label": 3, "parent": "root"},
              {"name": "b", "label": 4, "parent": "a"},
              {"name": "c", "label": 5, "parent": "root"},
              {"name": "d", "label": 6, "parent": "b"}],
    "joints": [{"name": "j1", "parent": "root", "child": "a", "dofs": 1,
                "dof_names": ["j1_flex"], "range_deg": [[-10, 90]]},
               {"name": "j2", "parent": "a", "child": "b", "dofs": 2,
                "dof_names": ["j2_flex", "j2_abd"], "range_deg": [[-20, 90], [-20, 20]]},
               {"name": "j3", "parent": "b", "child": "d", "dofs": 0}]})"),
                                 "chain");
}

std::string rig_error(const json& j) {
  try {
    rig::rig_from_json(j, "rig.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

}  // namespace

// ---------------------------------------------------------------------------------------
// 1. Quadratic

TEST(Quadratic, ExactInsideTheBox) {
  rig::Quadratic f1{vec({1.5, -0.25, 0.01})};
  const Eigen::MatrixX2d b1 = box({{-30, 60}});
  for (double q : {-30.0, -7.0, 0.0, 12.5, 60.0})
    EXPECT_NEAR(f1.value(vec({q}), b1), 1.5 - 0.25 * q + 0.01 * q * q, 1e-12) << q;

  rig::Quadratic f2{vec({0.5, 0.1, -0.2, 0.003, -0.004, 0.005})};
  const Eigen::MatrixX2d b2 = box({{-10, 90}, {-20, 20}});
  for (auto [q0, q1] : {std::pair{0.0, 0.0}, {45.0, -12.0}, {90.0, 20.0}, {-10.0, 5.0}}) {
    const double expect =
        0.5 + 0.1 * q0 - 0.2 * q1 + 0.003 * q0 * q0 - 0.004 * q0 * q1 + 0.005 * q1 * q1;
    EXPECT_NEAR(f2.value(vec({q0, q1}), b2), expect, 1e-12) << q0 << " " << q1;
  }
  EXPECT_EQ(rig::Quadratic{}.value(vec({123.0}), b1), 0.0);  // no coefficients: zero
}

TEST(Quadratic, WithoutABoxEvaluatesDirectly) {
  rig::Quadratic f{vec({1, 2, 3})};
  EXPECT_NEAR(f.value(vec({10.0}), Eigen::MatrixX2d(0, 2)), 1 + 20 + 300, 1e-12);
}

TEST(Quadratic, OneDofExtensionIsTangentAtTheEdges) {
  rig::Quadratic f{vec({1.5, -0.25, 0.01})};
  const Eigen::MatrixX2d b = box({{-30, 60}});
  auto exact = [&](double q) { return 1.5 - 0.25 * q + 0.01 * q * q; };
  auto slope = [&](double q) { return -0.25 + 0.02 * q; };
  for (double edge : {-30.0, 60.0}) {
    const double out = edge < 0 ? -1 : 1;  // direction leaving the box
    // Continuous: the value just outside tends to the edge value.
    EXPECT_NEAR(f.value(vec({edge + out * 1e-9}), b), exact(edge), 1e-8);
    // Linear outside with the edge's slope, checked far out and by finite differences.
    EXPECT_NEAR(f.value(vec({edge + out * 40}), b), exact(edge) + slope(edge) * out * 40, 1e-10);
    EXPECT_NEAR(fd_gradient(f, vec({edge + out * 5}), b, 1e-3)[0], slope(edge), 1e-8);
    // One-sided derivative from outside equals the inside one: C1 across the edge.
    const double h = 1e-5;
    const double outside = (f.value(vec({edge + out * h}), b) - f.value(vec({edge}), b)) / h;
    const double inside = (f.value(vec({edge}), b) - f.value(vec({edge - out * h}), b)) / h;
    EXPECT_NEAR(outside, inside, 1e-6);
  }
}

TEST(Quadratic, TwoDofExtensionIsTangentAtTheBox) {
  rig::Quadratic f{vec({0.5, 0.1, -0.2, 0.003, -0.004, 0.005})};
  const Eigen::MatrixX2d b = box({{-10, 90}, {-20, 20}});
  auto exact = [&](double q0, double q1) {
    return 0.5 + 0.1 * q0 - 0.2 * q1 + 0.003 * q0 * q0 - 0.004 * q0 * q1 + 0.005 * q1 * q1;
  };
  auto grad = [&](double q0, double q1) {
    return Eigen::Vector2d(0.1 + 0.006 * q0 - 0.004 * q1, -0.2 - 0.004 * q0 + 0.010 * q1);
  };
  // Beyond one side (q1 inside), beyond a corner, and beyond the other sides.
  const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> cases = {
      {{120, 5}, {90, 5}}, {{-40, -3}, {-10, -3}}, {{30, 50}, {30, 20}},
      {{30, -45}, {30, -20}}, {{110, 35}, {90, 20}}, {{-25, -30}, {-10, -20}}};
  for (const auto& [q, qc] : cases) {
    const Eigen::Vector2d g = grad(qc[0], qc[1]);
    EXPECT_NEAR(f.value(q, b), exact(qc[0], qc[1]) + g.dot(q - qc), 1e-10)
        << q.transpose();
    // Continuity at the nearest box point.
    const Eigen::Vector2d toward = qc + 1e-9 * (q - qc).normalized();
    EXPECT_NEAR(f.value(toward, b), exact(qc[0], qc[1]), 1e-8) << q.transpose();
    // Derivative along the way out equals the box point's gradient (finite differences on
    // a segment that stays in the same outside region).
    const Eigen::Vector2d dir = (q - qc).normalized();
    const Eigen::Vector2d mid = qc + 0.5 * (q - qc);
    const double h = 1e-3;
    const double along = (f.value(mid + h * dir, b) - f.value(mid - h * dir, b)) / (2 * h);
    EXPECT_NEAR(along, g.dot(dir), 1e-8) << q.transpose();
  }
  // Straight out of a side, the derivative across the side is the inside one.
  const Eigen::VectorXd fd = fd_gradient(f, vec({100, 5}), b, 1e-3);
  EXPECT_NEAR(fd[0], grad(90, 5)[0], 1e-8);
  // Along the side (q1 inside the box) the tangent plane moves with its foot point, so
  // d/dq1 picks up the mixed term: df/dq1(qc) + c4 (q0 - qc0).
  EXPECT_NEAR(fd[1], grad(90, 5)[1] - 0.004 * (100 - 90), 1e-8);
}

TEST(Quadratic, WrongSizesThrow) {
  rig::Quadratic f{vec({1, 2, 3})};
  EXPECT_THROW(f.value(vec({1, 2}), Eigen::MatrixX2d(0, 2)), Error);
  EXPECT_THROW(f.value(vec({1}), box({{0, 1}, {0, 1}})), Error);
}

// ---------------------------------------------------------------------------------------
// 2. Euler angles

TEST(Euler, MatchesTheDefinition) {
  const Eigen::Vector3d d(10, -20, 30);
  const Eigen::Matrix3d expect = rig::axis_rotation(Eigen::Vector3d::UnitZ(), 30) *
                                 rig::axis_rotation(Eigen::Vector3d::UnitY(), -20) *
                                 rig::axis_rotation(Eigen::Vector3d::UnitX(), 10);
  EXPECT_LT((rig::euler_xyz(d) - expect).cwiseAbs().maxCoeff(), 1e-15);
  // Right-handed, degrees: Rz(90) maps x to y.
  EXPECT_LT((rig::euler_xyz({0, 0, 90}) * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY())
                .norm(),
            1e-15);
}

TEST(Euler, RoundTripOnRandomAngles) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> outer(-179.9, 179.9), middle(-89.9, 89.9);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d d(outer(rng), middle(rng), outer(rng));
    const Eigen::Vector3d back = rig::to_euler_xyz(rig::euler_xyz(d));
    EXPECT_LT((back - d).cwiseAbs().maxCoeff(), 1e-9) << d.transpose() << " -> "
                                                      << back.transpose();
  }
}

TEST(Euler, GimbalLockKeepsTheRotation) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> outer(-179.0, 179.0);
  for (double b : {90.0, -90.0, 90 - 1e-7, -90 + 1e-7, 90 - 1e-4, 89.999999999999}) {
    for (int i = 0; i < 50; ++i) {
      const Eigen::Matrix3d R = rig::euler_xyz({outer(rng), b, outer(rng)});
      const Eigen::Vector3d e = rig::to_euler_xyz(R);
      EXPECT_LT((rig::euler_xyz(e) - R).cwiseAbs().maxCoeff(), 1e-12) << b;
      EXPECT_NEAR(e.y(), b, 1e-6);
      EXPECT_GT(e.x(), -180.0);
      EXPECT_LE(e.x(), 180.0);
    }
  }
  // Exactly locked: the outer angles combine; the last one is put to 0.
  const Eigen::Vector3d e = rig::to_euler_xyz(rig::euler_xyz({30, 90, 0}));
  EXPECT_NEAR(e.y(), 90, 1e-9);
  EXPECT_NEAR(e.z(), 0, 1e-9);
  EXPECT_NEAR(e.x(), 30, 1e-9);
}

// ---------------------------------------------------------------------------------------
// 3. Joint motion

TEST(RigJoint, OneDofRotatesAboutTheCentre) {
  rig::RigJoint j = one_dof_joint();
  const Eigen::Vector3d a = j.axis_a, C = j.center;
  const Eigen::Vector3d X = C + Eigen::Vector3d(3, -7, 5);
  for (double q : {-10.0, 5.0, 37.0, 90.0, 150.0}) {
    const Rigid M = j.motion(vec({q}), false);
    EXPECT_LT((M * C - C).norm(), 1e-12) << q;  // the centre stays put
    const Eigen::Vector3d u = (X - C) - a.dot(X - C) * a;
    const Eigen::Vector3d v = (M * X - C) - a.dot(M * X - C) * a;
    const double signed_angle = std::atan2(a.dot(u.cross(v)), u.dot(v)) * 180 / kPi;
    EXPECT_NEAR(signed_angle, q, 1e-10);
    EXPECT_NEAR(a.dot(M * X - C), a.dot(X - C), 1e-12);  // no slide along the axis
    EXPECT_LT((j.rotation(vec({q})) - rig::axis_rotation(a, q)).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(RigJoint, ResidualsAreAppliedAfterTheRotation) {
  rig::RigJoint j = one_dof_joint();
  const Eigen::VectorXd q = vec({40});
  Eigen::Vector3d xres, euler;
  for (int k = 0; k < 3; ++k) {
    xres[k] = j.residual_translation[k].value(q, j.sampled_deg);
    euler[k] = j.residual_rotation[k].value(q, j.sampled_deg);
  }
  const Eigen::Matrix3d R = rig::euler_xyz(euler) * rig::axis_rotation(j.axis_a, 40);
  const Eigen::Vector3d X(-3, 8, 1);
  EXPECT_LT((j.motion(q) * X - (R * (X - j.center) + j.center + xres)).norm(), 1e-12);
}

TEST(RigJoint, IdentityAtZeroWhenResidualsVanishThere) {
  rig::RigJoint j1 = one_dof_joint();
  rig::RigJoint j2 = two_dof_joint();
  for (int k = 0; k < 3; ++k) {
    for (rig::RigJoint* j : {&j1, &j2}) {
      if (j->residual_translation[k].c.size()) j->residual_translation[k].c[0] = 0;
      if (j->residual_rotation[k].c.size()) j->residual_rotation[k].c[0] = 0;
    }
  }
  EXPECT_LT(max_abs_diff(j1.motion(vec({0})), Rigid::Identity()), 1e-14);
  EXPECT_LT(max_abs_diff(j2.motion(vec({0, 0})), Rigid::Identity()), 1e-14);
  // and the residuals do something elsewhere
  EXPECT_GT(max_abs_diff(j2.motion(vec({30, 10})), j2.motion(vec({30, 10}), false)), 1e-4);
}

TEST(RigJoint, ZeroDofIsTheOffset) {
  rig::RigJoint j = zero_dof_joint();
  EXPECT_EQ(max_abs_diff(j.motion(Eigen::VectorXd()), j.offset), 0.0);
}

TEST(RigJoint, WrongAngleCountNamesTheJoint) {
  rig::RigJoint j = two_dof_joint();
  try {
    j.motion(vec({1}));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "joint 'j2'")) << e.what();
  }
  EXPECT_THROW(j.rotation(vec({1, 2, 3})), Error);
}

// ---------------------------------------------------------------------------------------
// 4. 2-DOF composition

TEST(RigJoint, TwoDofIsAboutAThenAboutTheRotatedB) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> angle(-120, 120);
  for (int i = 0; i < 200; ++i) {
    rig::RigJoint j = two_dof_joint();
    j.axis_a = random_unit(rng);
    j.axis_b = j.axis_a.cross(random_unit(rng)).normalized();
    const double q0 = angle(rng), q1 = angle(rng);
    const Eigen::Vector3d b_rotated = rig::axis_rotation(j.axis_a, q0) * j.axis_b;
    const Eigen::Matrix3d expect =
        rig::axis_rotation(b_rotated, q1) * rig::axis_rotation(j.axis_a, q0);
    EXPECT_LT((j.rotation(vec({q0, q1})) - expect).cwiseAbs().maxCoeff(), 1e-13);
  }
}

// ---------------------------------------------------------------------------------------
// 5. Forward kinematics

TEST(ForwardKinematics, ChainComposesJointMotions) {
  const rig::Skeleton s = chain_skeleton();
  const rig::Rig r = chain_rig();
  Rigid root = Rigid::Identity();
  root.linear() = rig::axis_rotation(Eigen::Vector3d(1, 1, 1).normalized(), 25);
  root.translation() = Eigen::Vector3d(5, -6, 7);
  const rig::Angles angles = {{"j1_flex", 35}, {"j2_flex", 95}, {"j2_abd", -8}, {"other", 4}};

  const std::vector<Rigid> W = rig::forward_kinematics(s, r, angles, root);
  ASSERT_EQ(W.size(), 5u);
  const Rigid Ma = r.joints[0].motion(vec({35}));
  const Rigid Mb = r.joints[1].motion(vec({95, -8}));
  const Rigid Md = r.joints[2].offset;
  EXPECT_LT(max_abs_diff(W[s.bone_index("root")], root), 1e-15);
  EXPECT_LT(max_abs_diff(W[s.bone_index("c")], root), 1e-15);  // jointless: follows root
  EXPECT_LT(max_abs_diff(W[s.bone_index("a")], root * Ma), 1e-12);
  EXPECT_LT(max_abs_diff(W[s.bone_index("b")], root * Ma * Mb), 1e-12);
  EXPECT_LT(max_abs_diff(W[s.bone_index("d")], root * Ma * Mb * Md), 1e-12);

  // Without residuals, and with missing angles taken as 0.
  const std::vector<Rigid> P = rig::forward_kinematics(s, r, {{"j2_abd", 12}}, root, false);
  EXPECT_LT(max_abs_diff(P[s.bone_index("b")], root * r.joints[0].motion(vec({0}), false) *
                                                   r.joints[1].motion(vec({0, 12}), false)),
            1e-12);
}

// The chain rig has residuals and an offset that are not zero at angles 0: forward_kinematics
// moves its bones there, neutral_kinematics does not, and elsewhere it is FK(q) FK(0)^-1.
// zero_pose_offset finds the bone moved most at 0 and by how much.
TEST(ForwardKinematics, NeutralKinematicsIsTheIdentityAtTheZeroPose) {
  const rig::Skeleton s = chain_skeleton();
  const rig::Rig r = chain_rig();
  const std::vector<Rigid> zero = rig::forward_kinematics(s, r, {});
  const int d = s.bone_index("d");
  ASSERT_GT(max_abs_diff(zero[d], Rigid::Identity()), 1e-3);
  for (const Rigid& M : rig::neutral_kinematics(s, r, {})) EXPECT_LT(max_abs_diff(M, Rigid::Identity()), 1e-12);
  const rig::Angles angles = {{"j1_flex", 35}, {"j2_flex", 95}, {"j2_abd", -8}};
  const std::vector<Rigid> W = rig::forward_kinematics(s, r, angles), N = rig::neutral_kinematics(s, r, angles);
  for (std::size_t b = 0; b < W.size(); ++b) EXPECT_LT(max_abs_diff(N[b], W[b] * zero[b].inverse()), 1e-12);

  std::vector<Eigen::MatrixXd> points(W.size(), Eigen::MatrixXd(1, 3));
  double worst = 0;
  int expected = -1;
  for (std::size_t b = 0; b < W.size(); ++b) {
    points[b] << 1.0 * b, 2, -1;
    const Eigen::Vector3d p = points[b].row(0).transpose();
    if ((zero[b] * p - p).norm() > worst) worst = (zero[b] * p - p).norm(), expected = static_cast<int>(b);
  }
  int bone = -2;
  EXPECT_NEAR(rig::zero_pose_offset(zero, points, bone), worst, 1e-12);
  EXPECT_EQ(bone, expected);
  EXPECT_LT(rig::zero_pose_offset(rig::neutral_kinematics(s, r, {}), points, bone), 1e-12);
}

TEST(ForwardKinematics, MissingRigJointThrows) {
  const rig::Skeleton s = chain_skeleton();
  rig::Rig r = chain_rig();
  r.joints.erase(r.joints.begin() + 1);
  try {
    rig::forward_kinematics(s, r, {});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "rig has no joint 'j2'")) << e.what();
  }
}

TEST(ForwardKinematics, RigThatDisagreesWithTheSkeletonThrows) {
  const rig::Skeleton s = chain_skeleton();
  rig::Rig r = chain_rig();
  r.joints[0].child = "b";
  EXPECT_THROW(rig::forward_kinematics(s, r, {}), Error);
  r = chain_rig();
  r.joints[2].dofs = 1;
  EXPECT_THROW(rig::forward_kinematics(s, r, {}), Error);
}

// ---------------------------------------------------------------------------------------
// 6. rig.json

TEST(RigJson, RoundTripKeepsTheMotion) {
  rig::Rig r = chain_rig();
  r.model = "partial";
  test::TempDir dir;
  rig::save_rig(dir / "rig.json", r);
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));

  const json raw = io::read_json(dir / "rig.json");
  EXPECT_EQ(raw["format"], "mrihand-rig");
  EXPECT_EQ(raw["version"], 1);
  EXPECT_EQ(raw["joints"][1]["axes"].size(), 2u);
  EXPECT_EQ(raw["joints"][0]["axes"].size(), 1u);
  EXPECT_EQ(raw["joints"][2]["axes"].size(), 0u);
  EXPECT_TRUE(raw["joints"][2].contains("offset"));
  EXPECT_FALSE(raw["joints"][1].contains("offset"));
  EXPECT_EQ(raw["joints"][1]["residual"]["rotation_euler_deg"][2].size(), 6u);

  const rig::Rig back = rig::load_rig(dir / "rig.json");
  EXPECT_EQ(back.model, "partial");
  ASSERT_EQ(back.joints.size(), 3u);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(-60, 130);  // inside and outside the boxes
  for (std::size_t k = 0; k < r.joints.size(); ++k) {
    const rig::RigJoint &a = r.joints[k], &b = back.joints[k];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.parent, b.parent);
    EXPECT_EQ(a.child, b.child);
    EXPECT_EQ(a.dof_names, b.dof_names);
    for (int i = 0; i < 50; ++i) {
      Eigen::VectorXd q(a.dofs);
      for (int d = 0; d < a.dofs; ++d) q[d] = angle(rng);
      EXPECT_LT(max_abs_diff(a.motion(q), b.motion(q)), 1e-12) << a.name;
    }
  }
  EXPECT_EQ(back.joints[0].range_deg, r.joints[0].range_deg);
  EXPECT_EQ(back.joints[1].sampled_deg, r.joints[1].sampled_deg);
}

TEST(RigJson, NearUnitAxisIsNormalised) {
  json j = rig::rig_to_json(chain_rig());
  j["joints"][0]["axes"][0] = {0, 0, 1.0005};
  const rig::Rig r = rig::rig_from_json(j, "rig.json");
  EXPECT_NEAR(r.joints[0].axis_a.norm(), 1.0, 1e-15);
}

TEST(RigJson, RejectsBadJoints) {
  const json good = rig::rig_to_json(chain_rig());
  ASSERT_EQ(rig_error(good), "");

  json j = good;
  j["joints"][0]["axes"][0] = {0, 0, 1.1};
  std::string e = rig_error(j);
  EXPECT_TRUE(contains(e, "rig.json: joint 'j1'") && contains(e, "unit")) << e;

  j = good;
  j["joints"][1]["axes"][1] = j["joints"][1]["axes"][0];  // parallel axes
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j2'") && contains(e, "orthogonal")) << e;

  j = good;
  j["joints"][1]["residual"]["translation_mm"][1] = {1, 2, 3};  // 2 DOF needs 6
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j2'") && contains(e, "coefficients")) << e;

  j = good;
  j["joints"][0]["center"][1] = std::nan("");
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j1'") && contains(e, "finite")) << e;

  j = good;
  j["joints"][1]["dofs"] = 3;
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j2'") && contains(e, "0, 1 or 2")) << e;

  j = good;
  j["joints"][0]["range_deg"][0] = {90, -10};
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j1'") && contains(e, "below max")) << e;

  j = good;
  j["joints"][2]["offset"]["rotation"] = {1, 0.1, 0, 0};
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j3'") && contains(e, "unit")) << e;

  j = good;
  j["joints"][0].erase("center");
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j1'") && contains(e, "missing 'center'")) << e;

  j = good;
  j["joints"][2].erase("offset");
  e = rig_error(j);
  EXPECT_TRUE(contains(e, "joint 'j3'") && contains(e, "missing 'offset'")) << e;

  j = good;
  j["joints"][1]["name"] = "j1";
  EXPECT_TRUE(contains(rig_error(j), "duplicate joint name"));

  j = good;
  j["format"] = "something-else";
  EXPECT_TRUE(contains(rig_error(j), "format"));
}

TEST(RigJson, SaveRefusesWhatLoadWouldReject) {
  rig::Rig r = chain_rig();
  r.joints[0].axis_a = Eigen::Vector3d(0, 0, 2);
  test::TempDir dir;
  EXPECT_THROW(rig::save_rig(dir / "rig.json", r), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "rig.json"));
}

// ---------------------------------------------------------------------------------------
// 7. transforms.json

TEST(Transforms, RoundTripKeepsFigures) {
  rig::PoseTransforms t;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> angle(-180, 180), offset(-50, 50);
  for (const char* pose : {"p00", "p01", "p07"})
    for (const char* bone : {"capitate", "mc2", "prox2"}) {
      Rigid T = Rigid::Identity();
      T.linear() = rig::axis_rotation(random_unit(rng), angle(rng));
      T.translation() = Eigen::Vector3d(offset(rng), offset(rng), offset(rng));
      t.poses[pose][bone] = T;
    }
  t.figures["p01"]["mc2"] = {{"icp_rms_mm", 0.123456789012345}, {"iterations", 17}};
  t.figures["p07"]["capitate"] = {{"note", "refit"}};

  test::TempDir dir;
  rig::save_transforms(dir / "transforms.json", t);
  const json raw = io::read_json(dir / "transforms.json");
  for (const auto& [pose, bones] : raw["poses"].items())
    for (const auto& [bone, e] : bones.items()) EXPECT_GE(e["rotation"][0].get<double>(), 0.0);

  const rig::PoseTransforms back = rig::load_transforms(dir / "transforms.json");
  ASSERT_EQ(back.poses.size(), 3u);
  for (const auto& [pose, bones] : t.poses)
    for (const auto& [bone, T] : bones)
      EXPECT_LT(max_abs_diff(back.poses.at(pose).at(bone), T), 1e-12) << pose << " " << bone;
  ASSERT_EQ(back.figures.size(), 2u);
  EXPECT_EQ(back.figures.at("p01").at("mc2"), t.figures["p01"]["mc2"]);
  EXPECT_EQ(back.figures.at("p07").at("capitate")["note"], "refit");
  EXPECT_EQ(back.figures.at("p01").count("capitate"), 0u);
}

TEST(Transforms, MapsNeutralPointsAsRXPlusT) {
  test::TempDir dir;
  {
    std::ofstream f(dir / "t.json");
    // 90 degrees about z, then shift: (1, 0, 0) -> (0, 1, 0) + (10, 20, 30)
    f << R"({"poses": {"p01": {"mc2": {"rotation": [0.70710678118654752, 0, 0, 0.70710678118654752],
                                          "translation": [10, 20, 30]}}}})";
  }
  const Rigid T = rig::load_transforms(dir / "t.json").poses.at("p01").at("mc2");
  EXPECT_LT((T * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(10, 21, 30)).norm(), 1e-12);
}

TEST(Transforms, RejectsNonUnitQuaternion) {
  test::TempDir dir;
  {
    std::ofstream f(dir / "t.json");
    f << R"({"poses": {"p03": {"prox2": {"rotation": [1, 0.1, 0, 0], "translation": [0, 0, 0]}}}})";
  }
  try {
    rig::load_transforms(dir / "t.json");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_TRUE(contains(m, "pose 'p03'") && contains(m, "bone 'prox2'") && contains(m, "unit"))
        << m;
  }
  {
    std::ofstream f(dir / "near.json");  // 1e-4 off: normalised, accepted
    f << R"({"poses": {"p03": {"prox2": {"rotation": [1.0001, 0, 0, 0], "translation": [0, 0, 0]}}}})";
  }
  const Rigid T = rig::load_transforms(dir / "near.json").poses.at("p03").at("prox2");
  EXPECT_LT(max_abs_diff(T, Rigid::Identity()), 1e-15);
}

TEST(Transforms, RejectsMissingAndNonFiniteValues) {
  test::TempDir dir;
  {
    std::ofstream f(dir / "t.json");
    f << R"({"poses": {"p03": {"prox2": {"rotation": [1, 0, 0, 0]}}}})";
  }
  EXPECT_THROW(rig::load_transforms(dir / "t.json"), Error);
  rig::PoseTransforms t;
  Rigid T = Rigid::Identity();
  T.translation().x() = std::nan("");
  t.poses["p01"]["mc2"] = T;
  EXPECT_THROW(rig::save_transforms(dir / "nan.json", t), Error);
}
