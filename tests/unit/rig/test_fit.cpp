// The joint-axis fit (eqs. 1-5): exact Jacobians of the cost functors, recovery of known
// axes, centres and residual polynomials from synthetic motions, with and without noise.
#include <ceres/autodiff_cost_function.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "fit_costs.h"
#include "hand/core/error.h"
#include "hand/rig/fit.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

using namespace hand;
using rig::Rigid;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = 180 / kPi;

double angle_deg(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kDeg;
}

// Distance from point p to the line through c along a.
double line_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& c, const Eigen::Vector3d& a) {
  const Eigen::Vector3d d = p - c;
  return (d - d.dot(a.normalized()) * a.normalized()).norm();
}

Eigen::Vector3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

// A joint of the given DOFs with a tilted axis (and b orthogonal), a centre 40 mm from the
// origin, and no residuals.
rig::RigJoint make_joint(int dofs, std::mt19937& rng) {
  rig::RigJoint j;
  j.name = dofs == 1 ? "pip" : "mp";
  j.parent = "a";
  j.child = "b";
  j.dofs = dofs;
  j.axis_a = random_unit(rng);
  const Eigen::Vector3d w = random_unit(rng);
  j.axis_b = (w - w.dot(j.axis_a) * j.axis_a).normalized();
  j.center = Eigen::Vector3d(31.5, -12.25, 20.0);
  j.range_deg.resize(dofs, 2);
  j.range_deg.row(0) << -20, 90;
  if (dofs == 2) j.range_deg.row(1) << -25, 25;
  j.sampled_deg.resize(0, 2);
  return j;
}

// Angles of 12 poses: p00 neutral, then a spread over the ranges.
Eigen::MatrixXd pose_angles(int dofs) {
  Eigen::MatrixXd q(12, dofs);
  for (int i = 0; i < 12; ++i) {
    q(i, 0) = i == 0 ? 0 : -15 + 100.0 * i / 11;
    if (dofs == 2) q(i, 1) = i == 0 ? 0 : 22 * std::sin(1.7 * i);
  }
  return q;
}

// Samples from a joint at the angles, with optional noise: rotation about a random axis by a
// normal angle (degrees) and translation per component (mm).
rig::JointSamples samples_of(const rig::RigJoint& j, const Eigen::MatrixXd& q, double rot_noise,
                             double trans_noise, std::mt19937& rng) {
  rig::JointSamples s;
  std::normal_distribution<double> n;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    Rigid M = j.motion(q.row(i).transpose());
    if (i > 0 && (rot_noise > 0 || trans_noise > 0)) {
      Rigid E = Rigid::Identity();
      E.linear() = rig::axis_rotation(random_unit(rng), rot_noise * n(rng));
      E.translation() = trans_noise * Eigen::Vector3d(n(rng), n(rng), n(rng));
      M = E * M;
    }
    s.poses.push_back("p" + std::string(i < 10 ? "0" : "") + std::to_string(i));
    s.motions.push_back(M);
  }
  s.neutral = 0;
  return s;
}

// Aligns the sign of a fitted axis (and its angle column) with the generating one.
void align(Eigen::Vector3d& fitted, const Eigen::Vector3d& truth, Eigen::MatrixXd& angles, int col) {
  if (fitted.dot(truth) < 0) {
    fitted = -fitted;
    angles.col(col) *= -1;
  }
}

}  // namespace

// d/dphi r(a, phi) = (-sin(phi/2)/2, cos(phi/2)/2 a); d/da r = sin(phi/2) on the vector part.
TEST(RigFitCost, OneAxisJacobianIsExact) {
  const Eigen::Quaterniond p(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  ceres::AutoDiffCostFunction<rig::detail::OneAxisCost, 4, 3, 1> cost(new rig::detail::OneAxisCost(p));
  const double a[3] = {0.48, -0.6, 0.64}, phi[1] = {1.1};
  const double* params[2] = {a, phi};
  double r[4], Ja[12], Jp[4];
  double* J[2] = {Ja, Jp};
  ASSERT_TRUE(cost.Evaluate(params, r, J));
  const double s = std::sin(phi[0] / 2), c = std::cos(phi[0] / 2);
  EXPECT_NEAR(r[0], c - p.w(), 1e-15);
  EXPECT_NEAR(Jp[0], -s / 2, 1e-15);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(Jp[1 + k], c / 2 * a[k], 1e-15);
    EXPECT_NEAR(Ja[k], 0, 1e-15);  // row 0 (w) does not depend on a
    for (int m = 0; m < 3; ++m) EXPECT_NEAR(Ja[(1 + k) * 3 + m], k == m ? s : 0, 1e-15);
  }
}

// At the identity frame (a = x, b = y): d/dphi [r(x, phi) r(y, theta)] = r'(x, phi) r(y, theta)
// and d/dtheta = r(x, phi) r'(y, theta), with r'(u, t) = (-sin(t/2)/2, cos(t/2)/2 u).
TEST(RigFitCost, TwoAxisAngleJacobianIsExact) {
  const Eigen::Quaterniond p = Eigen::Quaterniond::Identity();
  ceres::AutoDiffCostFunction<rig::detail::TwoAxisCost, 4, 4, 2> cost(new rig::detail::TwoAxisCost(p));
  const double frame[4] = {1, 0, 0, 0}, ang[2] = {0.7, -0.4};
  const double* params[2] = {frame, ang};
  double r[4], Jf[16], Jq[8];
  double* J[2] = {Jf, Jq};
  ASSERT_TRUE(cost.Evaluate(params, r, J));
  auto quat = [](const Eigen::Vector3d& u, double t) {
    return Eigen::Quaterniond(std::cos(t / 2), std::sin(t / 2) * u.x(), std::sin(t / 2) * u.y(),
                              std::sin(t / 2) * u.z());
  };
  auto dquat = [](const Eigen::Vector3d& u, double t) {
    return Eigen::Quaterniond(-std::sin(t / 2) / 2, std::cos(t / 2) / 2 * u.x(),
                              std::cos(t / 2) / 2 * u.y(), std::cos(t / 2) / 2 * u.z());
  };
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY();
  const Eigen::Quaterniond dphi = dquat(x, ang[0]) * quat(y, ang[1]);
  const Eigen::Quaterniond dtheta = quat(x, ang[0]) * dquat(y, ang[1]);
  const Eigen::Quaterniond value = quat(x, ang[0]) * quat(y, ang[1]);
  const double dp[4] = {dphi.w(), dphi.x(), dphi.y(), dphi.z()};
  const double dt[4] = {dtheta.w(), dtheta.x(), dtheta.y(), dtheta.z()};
  const double v[4] = {value.w() - 1, value.x(), value.y(), value.z()};
  for (int k = 0; k < 4; ++k) {
    EXPECT_NEAR(r[k], v[k], 1e-15);
    EXPECT_NEAR(Jq[k * 2 + 0], dp[k], 1e-15);
    EXPECT_NEAR(Jq[k * 2 + 1], dt[k], 1e-15);
  }
}

// The frame Jacobian against central differences of the same functor (no closed form needed).
TEST(RigFitCost, TwoAxisFrameJacobianMatchesFiniteDifferences) {
  const Eigen::Quaterniond p(Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.2, 1, -0.3).normalized()));
  rig::detail::TwoAxisCost f(p);
  ceres::AutoDiffCostFunction<rig::detail::TwoAxisCost, 4, 4, 2> cost(new rig::detail::TwoAxisCost(p));
  Eigen::Vector4d frame(0.9, 0.1, -0.3, 0.2);
  frame.normalize();
  const double ang[2] = {0.9, 0.25};
  const double* params[2] = {frame.data(), ang};
  double r[4], Jf[16], Jq[8];
  double* J[2] = {Jf, Jq};
  ASSERT_TRUE(cost.Evaluate(params, r, J));
  const double h = 1e-6;
  for (int m = 0; m < 4; ++m) {
    Eigen::Vector4d fp = frame, fm = frame;
    fp[m] += h;
    fm[m] -= h;
    double rp[4], rm[4];
    f(fp.data(), ang, rp);
    f(fm.data(), ang, rm);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(Jf[k * 4 + m], (rp[k] - rm[k]) / (2 * h), 1e-8);
  }
}

TEST(RigFit, OneAxisRecoveredExactly) {
  std::mt19937 rng(3);
  const rig::RigJoint truth = make_joint(1, rng);
  const Eigen::MatrixXd q = pose_angles(1);
  const rig::JointSamples s = samples_of(truth, q, 0, 0, rng);
  rig::AxisFit fit = rig::fit_axes(s, 1);
  align(fit.axis_a, truth.axis_a, fit.angles_deg, 0);
  EXPECT_LT(angle_deg(fit.axis_a, truth.axis_a), 1e-6);
  EXPECT_LT((fit.angles_deg - q).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(fit.cost, 1e-20);
  const Eigen::Vector3d C = rig::fit_center(s, 1, fit.axis_a, Eigen::Vector3d(10, 0, 5));
  EXPECT_LT(line_distance(C, truth.center, truth.axis_a), 1e-6);
  // The along-axis component comes from the reference: C is the line point nearest it.
  EXPECT_NEAR((C - Eigen::Vector3d(10, 0, 5)).dot(truth.axis_a), 0, 1e-6);
}

TEST(RigFit, TwoAxesRecoveredExactly) {
  std::mt19937 rng(5);
  const rig::RigJoint truth = make_joint(2, rng);
  const Eigen::MatrixXd q = pose_angles(2);
  const rig::JointSamples s = samples_of(truth, q, 0, 0, rng);
  rig::AxisFit fit = rig::fit_axes(s, 2);
  align(fit.axis_a, truth.axis_a, fit.angles_deg, 0);
  align(fit.axis_b, truth.axis_b, fit.angles_deg, 1);
  EXPECT_LT(angle_deg(fit.axis_a, truth.axis_a), 1e-6);
  EXPECT_LT(angle_deg(fit.axis_b, truth.axis_b), 1e-6);
  EXPECT_NEAR(fit.axis_a.dot(fit.axis_b), 0, 1e-12);
  EXPECT_LT((fit.angles_deg - q).cwiseAbs().maxCoeff(), 1e-6);
  const Eigen::Vector3d C = rig::fit_center(s, 2, fit.axis_a, Eigen::Vector3d::Zero());
  EXPECT_LT((C - truth.center).norm(), 1e-6);
}

// 0.1° rotation and 0.05 mm translation noise per pose (hreg's level on clean meshes). An
// axis is determined to about sigma / (angle spread sqrt(n)): 1 DOF (105° of flexion) within
// 0.1° (STYLE.md's example tolerance) and 0.1 mm; the 2-DOF abduction spans only ±22°, which
// leaves both axes within 0.25° and the centre within 0.15 mm (measured up to 0.14°, 0.11 mm).
TEST(RigFit, AxesAndCentreRecoveredUnderNoise) {
  for (int dofs : {1, 2}) {
    for (unsigned seed = 1; seed <= 5; ++seed) {
      std::mt19937 rng(seed * 11 + dofs);
      const rig::RigJoint truth = make_joint(dofs, rng);
      const rig::JointSamples s = samples_of(truth, pose_angles(dofs), 0.1, 0.05, rng);
      rig::AxisFit fit = rig::fit_axes(s, dofs);
      align(fit.axis_a, truth.axis_a, fit.angles_deg, 0);
      const double axis_tol = dofs == 1 ? 0.1 : 0.25, centre_tol = dofs == 1 ? 0.1 : 0.15;
      EXPECT_LT(angle_deg(fit.axis_a, truth.axis_a), axis_tol) << dofs << " DOF, seed " << seed;
      if (dofs == 2) {
        align(fit.axis_b, truth.axis_b, fit.angles_deg, 1);
        EXPECT_LT(angle_deg(fit.axis_b, truth.axis_b), axis_tol) << "seed " << seed;
      }
      const Eigen::Vector3d C = rig::fit_center(s, dofs, fit.axis_a, truth.center);
      const double err = dofs == 1 ? line_distance(C, truth.center, truth.axis_a) : (C - truth.center).norm();
      EXPECT_LT(err, centre_tol) << dofs << " DOF, seed " << seed;
    }
  }
}

// Quadratic residuals (eq. 2) are in the model class: fit_residuals at the true axes, centre
// and angles recovers their coefficients.
TEST(RigFit, QuadraticResidualsRecovered) {
  for (int dofs : {1, 2}) {
    std::mt19937 rng(17 + dofs);
    rig::RigJoint truth = make_joint(dofs, rng);
    const int n = dofs == 1 ? 3 : 6;
    std::uniform_real_distribution<double> u(-1, 1);
    for (int k = 0; k < 3; ++k) {
      truth.residual_translation[k].c = Eigen::VectorXd(n);
      truth.residual_rotation[k].c = Eigen::VectorXd(n);
      for (int m = 0; m < n; ++m) {
        const double scale = m == 0 ? 0.05 : m <= dofs ? 3e-3 : 3e-5;
        truth.residual_translation[k].c[m] = scale * u(rng);
        truth.residual_rotation[k].c[m] = 4 * scale * u(rng);
      }
    }
    const Eigen::MatrixXd q = pose_angles(dofs);
    const rig::JointSamples s = samples_of(truth, q, 0, 0, rng);
    rig::RigJoint fitted = truth;
    for (int k = 0; k < 3; ++k) fitted.residual_translation[k].c.resize(0), fitted.residual_rotation[k].c.resize(0);
    rig::fit_residuals(s, q, fitted);
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT((fitted.residual_translation[k].c - truth.residual_translation[k].c).cwiseAbs().maxCoeff(), 1e-9);
      EXPECT_LT((fitted.residual_rotation[k].c - truth.residual_rotation[k].c).cwiseAbs().maxCoeff(), 1e-9);
    }
    for (int d = 0; d < dofs; ++d) {
      EXPECT_DOUBLE_EQ(fitted.sampled_deg(d, 0), q.col(d).minCoeff());
      EXPECT_DOUBLE_EQ(fitted.sampled_deg(d, 1), q.col(d).maxCoeff());
    }
    const rig::JointErrors e = rig::joint_errors(fitted, s, q);
    EXPECT_LT(e.fm_rot_deg, 1e-9);
    EXPECT_LT(e.fm_trans_mm, 1e-9);
    EXPECT_GT(e.pm_rot_deg, 0.05);  // the partial model misses the residual rotation
  }
}

TEST(RigFit, JointAnglesInvertTheRotation) {
  std::mt19937 rng(23);
  for (int dofs : {1, 2}) {
    const rig::RigJoint j = make_joint(dofs, rng);
    const Eigen::MatrixXd q = pose_angles(dofs);
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      const Eigen::VectorXd got = rig::joint_angles(j, j.rotation(q.row(i).transpose()));
      EXPECT_LT((got - q.row(i).transpose()).cwiseAbs().maxCoeff(), 1e-7) << dofs << " DOF, pose " << i;
    }
  }
}

TEST(RigFit, TooFewPosesIsAnError) {
  std::mt19937 rng(1);
  const rig::RigJoint j = make_joint(1, rng);
  rig::JointSamples s = samples_of(j, pose_angles(1).topRows(1), 0, 0, rng);
  EXPECT_THROW(rig::fit_axes(s, 1), Error);
  EXPECT_THROW(rig::fit_axes(samples_of(j, pose_angles(1), 0, 0, rng), 3), Error);
}

// Small abduction makes the two orders of a 2-DOF joint nearly equivalent; data generated in
// the other order (abduction first, here within ±3°) fit that order exactly, with the axes'
// roles swapped. fit_rig keeps the skeleton's meaning (the first DOF, with the much wider
// range, is flexion) because that order still fits within 1° RMS.
TEST(RigFit, TwoDofOrderFollowsTheSkeletonsRanges) {
  const rig::Skeleton sk = rig::skeleton_from_json(nlohmann::json::parse(R"({
    "name": "two", "bones": [{"name": "mc", "label": 2, "parent": null}, {"name": "prox", "label": 3, "parent": "mc"}],
    "joints": [{"name": "mp", "parent": "mc", "child": "prox", "dofs": 2, "dof_names": ["mp_flex", "mp_abd"],
                "range_deg": [[-20, 90], [-20, 20]]}]})"), "test");
  const Eigen::Vector3d flex = Eigen::Vector3d(1, 0.1, 0).normalized(), abd = Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d centre(2, 30, 1);
  rig::PoseTransforms T;
  for (int i = 0; i < 12; ++i) {
    const double phi = i == 0 ? 0 : -15 + 100.0 * i / 11, theta = i == 0 ? 0 : 3 * std::sin(1.7 * i);
    rig::Rigid M = rig::Rigid::Identity();
    M.linear() = rig::axis_rotation(abd, theta) * rig::axis_rotation(flex, phi);  // abduction first
    M.translation() = centre - M.linear() * centre;
    const std::string pose = "p" + std::string(i < 10 ? "0" : "") + std::to_string(i);
    T.poses[pose]["mc"] = rig::Rigid::Identity();
    T.poses[pose]["prox"] = M;
  }
  // The child's centroid along its long axis (y), dorsal (z) up, so b points along d x a.
  const rig::BoneGeometry g = rig::bone_geometry({Eigen::MatrixXd::Zero(1, 3), (Eigen::MatrixXd(1, 3) << 2, 45, 1).finished()});
  rig::FitSummary s;
  const rig::FitOptions options;
  const rig::Rig r = rig::fit_rig(sk, T, g, options, &s);
  const rig::RigJoint& j = r.joints[0];
  // a within 3° (measured 2.6°: the other order's data bend it); b, sampled by ±3° only, is
  // left loose by such data (measured 34° off) and not checked.
  EXPECT_LT(std::min(angle_deg(j.axis_a, flex), angle_deg(j.axis_a, -flex)), 3.0);
  EXPECT_GT(s.angles.at("p11").at("mp_flex"), 80);  // flexion recovered as the first DOF
}
