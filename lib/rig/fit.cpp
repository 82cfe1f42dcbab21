#include "hand/rig/fit.h"

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <ceres/sphere_manifold.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>

#include "fit_costs.h"
#include "hand/core/error.h"

namespace hand::rig {

namespace {

constexpr double kDeg = 180.0 / M_PI;
constexpr double kRad = M_PI / 180.0;

Eigen::Quaterniond positive_quaternion(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1;
  return q;
}

double rotation_angle_deg(const Eigen::Matrix3d& R) {
  return Eigen::AngleAxisd(R).angle() * kDeg;
}

// Rotation vector (axis times angle, radians) of a rotation, angle in [0, pi].
Eigen::Vector3d rotation_vector(const Eigen::Quaterniond& q) {
  const double s = q.vec().norm();
  if (s < 1e-15) return Eigen::Vector3d::Zero();
  return q.vec() / s * (2 * std::atan2(s, q.w()));
}

ceres::Solver::Options solver_options(int max_iterations) {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = max_iterations;
  o.function_tolerance = 1e-14;
  o.gradient_tolerance = 1e-14;
  o.parameter_tolerance = 1e-12;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  o.num_threads = 1;
  return o;
}

// The unit quaternion (Ceres order w, x, y, z) of the frame whose first two columns are a, b.
Eigen::Vector4d frame_of(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  Eigen::Matrix3d F;
  F.col(0) = a.normalized();
  F.col(1) = (b - b.dot(F.col(0)) * F.col(0)).normalized();
  F.col(2) = F.col(0).cross(F.col(1));
  const Eigen::Quaterniond q(F);
  return Eigen::Vector4d(q.w(), q.x(), q.y(), q.z()).normalized();
}

Eigen::Matrix3d frame_matrix(const Eigen::Vector4d& f) {
  return Eigen::Quaterniond(f[0], f[1], f[2], f[3]).normalized().toRotationMatrix();
}

struct Start {
  Eigen::Vector3d a, b;
};

// One Ceres solve of eq. (1) or (4) from a start; returns the final cost and fills the fit.
double solve_axes(const std::vector<Eigen::Quaterniond>& p, int dofs, int neutral,
                  const Start& start, int max_iterations, AxisFit& out) {
  const int n = static_cast<int>(p.size());
  ceres::Problem problem;
  Eigen::Vector3d a = start.a.normalized();
  Eigen::Vector4d frame = frame_of(start.a, start.b);
  const Eigen::Matrix3d F = frame_matrix(frame);
  const Eigen::Vector3d fa = F.col(0), fb = F.col(1);
  // Starting angles (radians), one block per pose that Ceres keeps a pointer to: exact for a
  // fixed axis in 1 DOF, the rotation vector's components along a and b in 2 DOF.
  std::vector<std::array<double, 2>> q(n);
  for (int i = 0; i < n; ++i) {
    if (dofs == 1) {
      q[i][0] = 2 * std::atan2(a.dot(p[i].vec()), p[i].w());
    } else {
      const Eigen::Vector3d v = rotation_vector(p[i]);
      q[i] = {v.dot(fa), v.dot(fb)};
    }
  }
  for (int i = 0; i < n; ++i) {
    if (dofs == 1) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<detail::OneAxisCost, 4, 3, 1>(new detail::OneAxisCost(p[i])),
          nullptr, a.data(), q[i].data());
    } else {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<detail::TwoAxisCost, 4, 4, 2>(new detail::TwoAxisCost(p[i])),
          nullptr, frame.data(), q[i].data());
    }
    if (i == neutral) {
      q[i] = {0, 0};
      problem.SetParameterBlockConstant(q[i].data());
    }
  }
  if (dofs == 1)
    problem.SetManifold(a.data(), new ceres::SphereManifold<3>());
  else
    problem.SetManifold(frame.data(), new ceres::QuaternionManifold());
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options(max_iterations), &problem, &summary);
  out.iterations = static_cast<int>(summary.iterations.size());
  if (dofs == 1) {
    out.axis_a = a.normalized();
  } else {
    const Eigen::Matrix3d R = frame_matrix(frame);
    out.axis_a = R.col(0);
    out.axis_b = R.col(1);
  }
  out.angles_deg.resize(n, dofs);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < dofs; ++d) out.angles_deg(i, d) = q[i][d] * kDeg;
  return 2 * summary.final_cost;  // Ceres reports half the sum of squares
}

// Total distance of angles (one column, degrees) outside [lo, hi].
double range_violation(const Eigen::VectorXd& angles, double lo, double hi) {
  double v = 0;
  for (Eigen::Index i = 0; i < angles.size(); ++i)
    v += std::max(0.0, lo - angles[i]) + std::max(0.0, angles[i] - hi);
  return v;
}

// The sign (+1 or -1) of an angle column that fits the DOF's range best: the smaller range
// violation; on a tie the sign that puts the mean angle on the side of the range's midpoint.
double range_sign(const Eigen::VectorXd& angles, const Dof& dof) {
  const double plus = range_violation(angles, dof.min_deg, dof.max_deg);
  const double minus = range_violation(-angles, dof.min_deg, dof.max_deg);
  if (std::abs(plus - minus) > 1e-9 * (1 + plus + minus)) return plus < minus ? 1 : -1;
  const double mid = dof.min_deg + dof.max_deg, mean = angles.size() ? angles.mean() : 0;
  return mid * mean < 0 ? -1 : 1;
}

// Axis signs. Flipping an axis flips its angle column exactly: R(-a, -phi) = R(a, phi).
// a: the range rule. b: b . (d x a) > 0 when the child's direction d is known, else the range
// rule.
void orient_a(const Joint& joint, Eigen::Vector3d& a, Eigen::MatrixXd& angles) {
  if (range_sign(angles.col(0), joint.dofs[0]) > 0) return;
  a = -a;
  angles.col(0) *= -1;
}

void orient_b(const Joint& joint, const Eigen::Vector3d* d, const Eigen::Vector3d& a,
              Eigen::Vector3d& b, Eigen::MatrixXd& angles) {
  const double s = d ? (b.dot(d->cross(a)) < 0 ? -1 : 1) : range_sign(angles.col(1), joint.dofs[1]);
  if (s > 0) return;
  b = -b;
  angles.col(1) *= -1;
}

int coefficient_count(int dofs) { return dofs == 1 ? 3 : 6; }

// Design-matrix row of the residual polynomials at q (scaled angles u = q / scale).
Eigen::RowVectorXd monomials(const Eigen::VectorXd& u, int terms) {
  Eigen::RowVectorXd m = Eigen::RowVectorXd::Zero(u.size() == 1 ? 3 : 6);
  m[0] = 1;
  if (u.size() == 1) {
    if (terms > 1) m[1] = u[0];
    if (terms > 2) m[2] = u[0] * u[0];
  } else {
    if (terms > 1) m[1] = u[0], m[2] = u[1];
    if (terms > 3) m[3] = u[0] * u[0], m[4] = u[0] * u[1], m[5] = u[1] * u[1];
  }
  return m;
}

// Least squares with a ridge on the non-constant coefficients, its weight chosen from a grid by
// the leave-one-out prediction error (PRESS, from the hat matrix: e_i / (1 - h_ii)). A full
// 2-DOF quadratic has 6 coefficients for about 12 poses that barely sample the abduction
// range; unpenalised it fits the poses and extrapolates wildly. Exact data keeps weight 0.
Eigen::VectorXd ridge_fit(const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
  const Eigen::Index n = X.rows(), p = X.cols();
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(p, p);
  P(0, 0) = 0;
  const Eigen::MatrixXd XtX = X.transpose() * X;
  const Eigen::VectorXd Xty = X.transpose() * y;
  Eigen::VectorXd best;
  double best_press = std::numeric_limits<double>::infinity();
  for (double w : {0.0, 1e-4, 1e-3, 1e-2, 1e-1, 1.0}) {
    const Eigen::MatrixXd A = XtX + w * static_cast<double>(n) * P;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
    svd.setThreshold(1e-12);
    const Eigen::VectorXd c = svd.solve(Xty);
    const Eigen::MatrixXd Ainv_Xt = svd.solve(X.transpose());
    double press = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double h = X.row(i).dot(Ainv_Xt.col(i));
      const double e = y[i] - X.row(i).dot(c);
      press += 1 - h > 1e-9 ? (e / (1 - h)) * (e / (1 - h)) : (std::abs(e) < 1e-12 ? 0.0 : 1e300);
    }
    if (best.size() == 0 || press < best_press * (1 - 1e-9)) {
      best_press = press;
      best = c;
    }
  }
  return best;
}

void check_samples(const JointSamples& s, const std::string& what) {
  if (s.poses.size() != s.motions.size())
    throw Error(what, "pose names and motions disagree in number");
}

Rigid mean_motion(const std::vector<Rigid>& motions) {
  Eigen::Vector4d qsum = Eigen::Vector4d::Zero();
  Eigen::Vector3d tsum = Eigen::Vector3d::Zero();
  const Eigen::Quaterniond q0(motions.front().linear());
  for (const auto& M : motions) {
    Eigen::Quaterniond q(M.linear());
    if (q.coeffs().dot(q0.coeffs()) < 0) q.coeffs() *= -1;
    qsum += q.coeffs();
    tsum += M.translation();
  }
  Rigid out = Rigid::Identity();
  out.linear() = Eigen::Quaterniond(qsum.normalized()).toRotationMatrix();
  out.translation() = tsum / static_cast<double>(motions.size());
  return out;
}

JointSamples without(const JointSamples& s, std::size_t k) {
  JointSamples r;
  for (std::size_t i = 0; i < s.poses.size(); ++i) {
    if (i == k) continue;
    if (static_cast<int>(i) == s.neutral) r.neutral = static_cast<int>(r.poses.size());
    r.poses.push_back(s.poses[i]);
    r.motions.push_back(s.motions[i]);
  }
  return r;
}

int minimum_poses(int dofs) { return dofs == 0 ? 1 : dofs == 1 ? 3 : 4; }

void set_ranges(const Eigen::MatrixXd& angles, const FitOptions& o, RigJoint& r) {
  if (!o.ranges_from_data) return;
  for (int d = 0; d < r.dofs; ++d) {
    const double lo = angles.col(d).minCoeff(), hi = angles.col(d).maxCoeff();
    r.range_deg.row(d) << lo - o.range_margin_deg, hi + o.range_margin_deg;
    if (r.range_deg(d, 1) <= r.range_deg(d, 0)) r.range_deg.row(d) << lo - 1, hi + 1;
  }
}

// Which fitted axis is the first DOF. With small abduction angles the two orders
// Rot(a, phi) Rot(b, theta) and Rot(b, theta) Rot(a, phi) differ only at second order, so
// measurement noise can make the swapped order fit a little better (seen through hseg and
// hreg at MP II and IV: the flexion axis fitted as b). When the skeleton's ranges say
// clearly which DOF moves more (widths 1.5 times apart) and the fitted angle spreads say the
// opposite, the order swapped back is fitted too and kept unless its RMS rotation misfit is
// above both sqrt(3) times the other's and kOrderToleranceDeg (a clearly worse fit means the
// data really move that way). Measured through the pipeline: MP IV's swapped-back order fits
// to 1.0° RMS against 0.8°, both within hreg's noise.
constexpr double kOrderToleranceDeg = 1.0;

AxisFit dof_order(const Joint& j, const JointSamples& s, const AxisFitOptions& o, const AxisFit& fit) {
  auto width = [&](int d) { return j.dofs[d].max_deg - j.dofs[d].min_deg; };
  auto spread = [](const AxisFit& f, int d) { return f.angles_deg.col(d).maxCoeff() - f.angles_deg.col(d).minCoeff(); };
  const double w0 = width(0), w1 = width(1);
  const bool first_wider = w0 > 1.5 * w1, second_wider = w1 > 1.5 * w0;
  auto mismatched = [&](const AxisFit& f) {
    return (first_wider && spread(f, 0) < spread(f, 1)) || (second_wider && spread(f, 1) < spread(f, 0));
  };
  if (!mismatched(fit)) return fit;
  AxisFit alt = fit_axes(s, 2, o, fit.axis_b, fit.axis_a);
  alt.starts += fit.starts;
  // RMS rotation misfit of a fit: |r - p| is about half the angle between them.
  auto rms_deg = [&](const AxisFit& f) { return 2 * std::sqrt(f.cost / static_cast<double>(s.motions.size())) * kDeg; };
  return !mismatched(alt) && rms_deg(alt) <= std::max(std::sqrt(3.0) * rms_deg(fit), kOrderToleranceDeg) ? alt : fit;
}

// One joint with DOFs fitted to its samples: axes, signs, centre, residuals.
RigJoint fit_joint(const Skeleton& sk, const Joint& j, const JointSamples& s,
                   const BoneGeometry& g, const FitOptions& o, AxisFit* fit_out) {
  RigJoint r = rig_joint_of(sk, j);
  AxisFit fit = fit_axes(s, r.dofs, o.axes);
  if (r.dofs == 2) fit = dof_order(j, s, o.axes, fit);
  const bool have_child = j.child < static_cast<int>(g.have.size()) && g.have[j.child];
  const bool have_parent = j.parent < static_cast<int>(g.have.size()) && g.have[j.parent];
  const Eigen::Vector3d reference = have_child    ? g.centroid[j.child]
                                    : have_parent ? g.centroid[j.parent]
                                                  : Eigen::Vector3d::Zero();
  // a first (the centre of a 1-DOF joint depends on its line only), then the centre, then b.
  Eigen::MatrixXd angles = fit.angles_deg;
  r.axis_a = fit.axis_a;
  orient_a(j, r.axis_a, angles);
  r.center = fit_center(s, r.dofs, r.axis_a, reference);
  if (r.dofs == 2) {
    r.axis_b = fit.axis_b;
    const Eigen::Vector3d d = (reference - r.center).normalized();
    const bool use_d = have_child && (reference - r.center).norm() > 1e-6;
    orient_b(j, use_d ? &d : nullptr, r.axis_a, r.axis_b, angles);
  }
  fit.axis_a = r.axis_a;
  fit.axis_b = r.axis_b;
  fit.angles_deg = angles;
  fit_residuals(s, angles, r);
  set_ranges(angles, o, r);
  if (fit_out) *fit_out = fit;
  return r;
}

JointErrors mean_errors(const std::vector<JointErrors>& all) {
  JointErrors m;
  int n = 0;
  for (const auto& e : all) {
    if (e.poses == 0) continue;
    m.fm_rot_deg += e.fm_rot_deg;
    m.pm_rot_deg += e.pm_rot_deg;
    m.fm_trans_mm += e.fm_trans_mm;
    m.pm_trans_mm += e.pm_trans_mm;
    m.fm_rot_max_deg = std::max(m.fm_rot_max_deg, e.fm_rot_max_deg);
    m.fm_trans_max_mm = std::max(m.fm_trans_max_mm, e.fm_trans_max_mm);
    m.poses += e.poses;
    ++n;
  }
  if (n) {
    m.fm_rot_deg /= n;
    m.pm_rot_deg /= n;
    m.fm_trans_mm /= n;
    m.pm_trans_mm /= n;
  }
  return m;
}

// Leave-one-pose-out errors of a joint: each non-neutral pose predicted by a rig fitted to
// the others, at the angles joint_angles finds for it.
JointErrors leave_one_out(const Skeleton& sk, const Joint& j, const JointSamples& s,
                          const BoneGeometry& g, const FitOptions& o) {
  const int dofs = static_cast<int>(j.dofs.size());
  if (static_cast<int>(s.poses.size()) - 1 < minimum_poses(dofs)) return {};
  std::vector<JointErrors> each;  // one pose each, so their mean is the mean over poses
  for (std::size_t k = 0; k < s.poses.size(); ++k) {
    if (static_cast<int>(k) == s.neutral) continue;
    const JointSamples rest = without(s, k);
    const RigJoint r = fit_joint(sk, j, rest, g, o, nullptr);
    JointSamples one;
    one.poses = {s.poses[k]};
    one.motions = {s.motions[k]};
    Eigen::MatrixXd q(1, dofs);
    q.row(0) = joint_angles(r, s.motions[k].linear()).transpose();
    each.push_back(joint_errors(r, one, q));
  }
  return mean_errors(each);
}

void record_angles(const JointFitReport& rep, const RigJoint& r, FitSummary& summary) {
  for (std::size_t i = 0; i < rep.poses.size(); ++i)
    for (int d = 0; d < r.dofs; ++d) summary.angles[rep.poses[i]][r.dof_names[d]] = rep.axes.angles_deg(i, d);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

// ---------------------------------------------------------------------------------------

namespace {
AxisFit fit_axes_from(const JointSamples& s, int dofs, const AxisFitOptions& o, const Start* given);
}  // namespace

AxisFit fit_axes(const JointSamples& s, int dofs, const AxisFitOptions& o) {
  return fit_axes_from(s, dofs, o, nullptr);
}

AxisFit fit_axes(const JointSamples& s, int dofs, const AxisFitOptions& o, const Eigen::Vector3d& a,
                 const Eigen::Vector3d& b) {
  const Start start{a, dofs == 2 ? b : a.unitOrthogonal()};
  return fit_axes_from(s, dofs, o, &start);
}

namespace {

AxisFit fit_axes_from(const JointSamples& s, int dofs, const AxisFitOptions& o, const Start* given) {
  check_samples(s, "joint samples");
  if (dofs != 1 && dofs != 2)
    throw Error("joint-axis fit", std::to_string(dofs) + " DOFs; the axis fit needs 1 or 2");
  if (s.motions.size() < 2)
    throw Error("joint-axis fit", "needs at least 2 poses, got " + std::to_string(s.motions.size()));
  std::vector<Eigen::Quaterniond> p;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& M : s.motions) {
    p.push_back(positive_quaternion(M.linear()));
    const Eigen::Vector3d v = rotation_vector(p.back());
    scatter += v * v.transpose();
  }
  // Data-driven starts: the principal directions of the rotation vectors (the dominant one
  // is the flexion axis of most joints; both orders for 2 DOF), then seeded random frames.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(scatter);
  const Eigen::Vector3d e1 = es.eigenvectors().col(2), e2 = es.eigenvectors().col(1),
                        e3 = es.eigenvectors().col(0);
  std::vector<Start> starts;
  if (given) {
    starts.push_back(*given);
  } else if (dofs == 1) {
    starts = {{e1, e2}, {e2, e3}, {e3, e1}};
  } else {
    starts = {{e1, e2}, {e2, e1}, {e1, e3}, {e3, e1}};
  }
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> N(0, 1);
  for (int k = 0; k < (given ? 0 : o.random_starts); ++k) {
    const Eigen::Vector3d u(N(rng), N(rng), N(rng)), w(N(rng), N(rng), N(rng));
    starts.push_back({u.normalized(), w - w.dot(u.normalized()) * u.normalized()});
  }
  AxisFit best;
  double best_cost = std::numeric_limits<double>::infinity();
  for (const auto& st : starts) {
    if (st.a.norm() < 1e-12 || st.b.norm() < 1e-12) continue;
    AxisFit f;
    const double c = solve_axes(p, dofs, s.neutral, st, o.max_iterations, f);
    if (std::isfinite(c) && c < best_cost - 1e-15) {
      best_cost = c;
      best = f;
    }
  }
  best.cost = best_cost;
  best.starts = static_cast<int>(starts.size());
  return best;
}

}  // namespace

Eigen::VectorXd joint_angles(const RigJoint& joint, const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond p = positive_quaternion(R);
  Eigen::VectorXd q(joint.dofs);
  if (joint.dofs == 0) return q;
  if (joint.dofs == 1) {
    // max_phi p . r(a, phi) = w cos(phi/2) + (a . v) sin(phi/2): tan(phi/2) = a . v / w.
    q[0] = 2 * std::atan2(joint.axis_a.normalized().dot(p.vec()), p.w()) * kDeg;
    return q;
  }
  Eigen::Vector4d frame = frame_of(joint.axis_a, joint.axis_b);
  const Eigen::Matrix3d F = frame_matrix(frame);
  const Eigen::Vector3d v = rotation_vector(p);
  double ang[2] = {v.dot(F.col(0)), v.dot(F.col(1))};
  ceres::Problem problem;
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<detail::TwoAxisCost, 4, 4, 2>(new detail::TwoAxisCost(p)),
      nullptr, frame.data(), ang);
  problem.SetParameterBlockConstant(frame.data());
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options(100), &problem, &summary);
  q << ang[0] * kDeg, ang[1] * kDeg;
  return q;
}

Eigen::Vector3d fit_center(const JointSamples& s, int dofs, const Eigen::Vector3d& axis_a,
                           const Eigen::Vector3d& reference) {
  check_samples(s, "centre fit");
  // Normal equations of eq. (3) about the reference: C = reference + y,
  //   min_y sum_i |x_i + (R_i - I) reference + (R_i - I) y|^2.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const auto& M : s.motions) {
    const Eigen::Matrix3d D = M.linear() - Eigen::Matrix3d::Identity();
    const Eigen::Vector3d e = M.translation() + D * reference;
    A += D.transpose() * D;
    rhs -= D.transpose() * e;
  }
  if (dofs == 1) {
    // Solve in the plane normal to the axis through the reference.
    const Eigen::Vector3d a = axis_a.normalized();
    Eigen::Matrix<double, 3, 2> U;
    U.col(0) = a.unitOrthogonal();
    U.col(1) = a.cross(U.col(0));
    const Eigen::Matrix2d A2 = U.transpose() * A * U;
    const Eigen::Vector2d r2 = U.transpose() * rhs;
    Eigen::JacobiSVD<Eigen::Matrix2d> svd(A2, Eigen::ComputeFullU | Eigen::ComputeFullV);
    svd.setThreshold(1e-9);
    return reference + U * svd.solve(r2);
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(A);
  const double top = es.eigenvalues().maxCoeff();
  Eigen::Vector3d y = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    const double l = es.eigenvalues()[k];
    if (top <= 0 || l < 1e-6 * top) continue;
    const Eigen::Vector3d u = es.eigenvectors().col(k);
    y += u * (u.dot(rhs) / l);
  }
  return reference + y;
}

void fit_residuals(const JointSamples& s, const Eigen::MatrixXd& angles_deg, RigJoint& r) {
  check_samples(s, "joint '" + r.name + "' residual fit");
  const int n = static_cast<int>(s.motions.size());
  const int dofs = r.dofs;
  if (angles_deg.rows() != n || angles_deg.cols() != dofs)
    throw Error("joint '" + r.name + "'", "residual fit: angles and samples disagree in size");
  // Samples of the six residual components at the fitted angles.
  Eigen::MatrixXd Y(n, 6);
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd q = angles_deg.row(i).transpose();
    const Eigen::Matrix3d R = s.motions[i].linear();
    const Eigen::Vector3d xres = s.motions[i].translation() + (R - Eigen::Matrix3d::Identity()) * r.center;
    const Eigen::Vector3d eres = to_euler_xyz(R * r.rotation(q).transpose());
    Y.row(i) << xres.transpose(), eres.transpose();
  }
  // Scaled angles keep the normal equations conditioned; fewer distinct samples than
  // coefficients lower the degree (quadratic -> linear -> constant).
  Eigen::VectorXd scale(dofs);
  for (int d = 0; d < dofs; ++d) scale[d] = std::max(1.0, angles_deg.col(d).cwiseAbs().maxCoeff());
  std::set<std::vector<long>> distinct;
  for (int i = 0; i < n; ++i) {
    std::vector<long> key;
    for (int d = 0; d < dofs; ++d) key.push_back(std::lround(angles_deg(i, d) * 1e3));
    distinct.insert(key);
  }
  const int m = static_cast<int>(distinct.size());
  const int full = coefficient_count(dofs);
  int terms = full;
  if (m < full) terms = dofs == 1 ? std::max(1, m) : (m >= 3 ? 3 : 1);
  Eigen::MatrixXd X(n, full);
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd u = angles_deg.row(i).transpose().cwiseQuotient(scale);
    X.row(i) = monomials(u, terms);
  }
  Eigen::MatrixXd Cs(full, 6);  // in scaled angles
  for (int k = 0; k < 6; ++k) Cs.col(k) = ridge_fit(X, Y.col(k));
  // Back to degrees: u = q / s.
  Eigen::VectorXd unscale(full);
  if (dofs == 1) {
    unscale << 1, 1 / scale[0], 1 / (scale[0] * scale[0]);
  } else {
    unscale << 1, 1 / scale[0], 1 / scale[1], 1 / (scale[0] * scale[0]), 1 / (scale[0] * scale[1]),
        1 / (scale[1] * scale[1]);
  }
  for (int k = 0; k < 3; ++k) {
    r.residual_translation[k].c = Cs.col(k).cwiseProduct(unscale);
    r.residual_rotation[k].c = Cs.col(3 + k).cwiseProduct(unscale);
  }
  r.sampled_deg.resize(dofs, 2);
  for (int d = 0; d < dofs; ++d)
    r.sampled_deg.row(d) << angles_deg.col(d).minCoeff(), angles_deg.col(d).maxCoeff();
}

JointErrors joint_errors(const RigJoint& r, const JointSamples& s, const Eigen::MatrixXd& angles_deg) {
  check_samples(s, "joint '" + r.name + "' errors");
  JointErrors e;
  const int n = static_cast<int>(s.motions.size());
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd q = angles_deg.row(i).transpose();
    const Rigid full = r.motion(q, true), part = r.motion(q, false);
    const Rigid& M = s.motions[i];
    const double fr = rotation_angle_deg(full.linear().transpose() * M.linear());
    const double pr = rotation_angle_deg(part.linear().transpose() * M.linear());
    const double ft = (full * r.center - M * r.center).norm();
    const double pt = (part * r.center - M * r.center).norm();
    e.fm_rot_deg += fr;
    e.pm_rot_deg += pr;
    e.fm_trans_mm += ft;
    e.pm_trans_mm += pt;
    e.fm_rot_max_deg = std::max(e.fm_rot_max_deg, fr);
    e.fm_trans_max_mm = std::max(e.fm_trans_max_mm, ft);
  }
  if (n) {
    e.fm_rot_deg /= n;
    e.pm_rot_deg /= n;
    e.fm_trans_mm /= n;
    e.pm_trans_mm /= n;
  }
  e.poses = n;
  return e;
}

BoneGeometry bone_geometry(const std::vector<Eigen::MatrixXd>& vertices) {
  BoneGeometry g;
  g.vertices = vertices;
  for (const auto& V : vertices) {
    g.have.push_back(V.rows() > 0);
    g.centroid.push_back(V.rows() > 0 ? Eigen::Vector3d(V.colwise().mean().transpose())
                                      : Eigen::Vector3d::Zero());
  }
  return g;
}

JointSamples joint_samples(const Skeleton& sk, const Joint& j, const PoseTransforms& t,
                           const std::string& neutral_pose, std::vector<std::string>* skipped) {
  JointSamples s;
  const std::string& pn = sk.bones[j.parent].name;
  const std::string& cn = sk.bones[j.child].name;
  for (const auto& [pose, bones] : t.poses) {
    const auto ip = bones.find(pn), ic = bones.find(cn);
    if (ip == bones.end() || ic == bones.end()) continue;
    bool failed = false;
    const auto fp = t.figures.find(pose);
    if (fp != t.figures.end()) {
      for (const std::string& b : {pn, cn}) {
        const auto fb = fp->second.find(b);
        if (fb != fp->second.end() && fb->second.is_object() && fb->second.value("failed", false)) {
          failed = true;
          if (skipped) skipped->push_back(pose + "/" + b + " (flagged failed): joint " + j.name);
        }
      }
    }
    if (failed) continue;
    if (pose == neutral_pose) s.neutral = static_cast<int>(s.poses.size());
    s.poses.push_back(pose);
    s.motions.push_back(ip->second.inverse() * ic->second);
  }
  return s;
}

namespace {

// The loop fit_rig and naive_rig share: samples per joint, the pose-count check, 0-DOF
// offsets, and the errors and angles of every joint with DOFs. `fit_one(joint, samples, rep)`
// returns the rig joint and fills rep.axes (its axes and per-pose angles).
template <class FitOne>
Rig fit_joints(const Skeleton& sk, const PoseTransforms& t, const FitOptions& o, const std::string& model,
               FitSummary* summary, FitOne&& fit_one) {
  const auto t0 = std::chrono::steady_clock::now();
  Rig rig;
  rig.model = model;
  FitSummary local;
  FitSummary& S = summary ? *summary : local;
  S = FitSummary{};
  std::vector<JointErrors> errs, loos;
  for (const auto& j : sk.joints) {
    const JointSamples s = joint_samples(sk, j, t, o.neutral_pose, &S.warnings);
    const int dofs = static_cast<int>(j.dofs.size());
    if (static_cast<int>(s.poses.size()) < minimum_poses(dofs))
      throw Error("joint '" + j.name + "'",
                  "needs " + std::to_string(minimum_poses(dofs)) + " poses with both " +
                      sk.bones[j.parent].name + " and " + sk.bones[j.child].name + ", found " +
                      std::to_string(s.poses.size()));
    if (dofs == 0) {
      RigJoint r = rig_joint_of(sk, j);
      r.offset = mean_motion(s.motions);
      rig.joints.push_back(r);
      continue;
    }
    JointFitReport rep;
    rep.joint = j.name;
    rep.dofs = dofs;
    rep.poses = s.poses;
    const RigJoint r = fit_one(j, s, rep);
    rep.errors = joint_errors(r, s, rep.axes.angles_deg);
    errs.push_back(rep.errors);
    loos.push_back(rep.loo);
    record_angles(rep, r, S);
    S.joints.push_back(rep);
    rig.joints.push_back(r);
  }
  S.average = mean_errors(errs);
  S.loo_average = mean_errors(loos);
  S.seconds = seconds_since(t0);
  return rig;
}

}  // namespace

Rig fit_rig(const Skeleton& sk, const PoseTransforms& t, const BoneGeometry& g,
            const FitOptions& o, FitSummary* summary) {
  return fit_joints(sk, t, o, "full", summary, [&](const Joint& j, const JointSamples& s, JointFitReport& rep) {
    const RigJoint r = fit_joint(sk, j, s, g, o, &rep.axes);
    if (o.leave_one_out) rep.loo = leave_one_out(sk, j, s, g, o);
    return r;
  });
}

Rig naive_rig(const Skeleton& sk, const PoseTransforms& t, const BoneGeometry& g,
              const FitOptions& o, FitSummary* summary) {
  return fit_joints(sk, t, o, "naive", summary, [&](const Joint& j, const JointSamples& s, JointFitReport& rep) {
    RigJoint r = rig_joint_of(sk, j);
    const int dofs = r.dofs;
    for (int b : {j.parent, j.child})
      if (b >= static_cast<int>(g.vertices.size()) || g.vertices[b].rows() < 4)
        throw Error("joint '" + j.name + "'", "the naive rig needs the neutral mesh of " + sk.bones[b].name);
    const Eigen::MatrixXd& P = g.vertices[j.parent];
    const Eigen::MatrixXd& Cv = g.vertices[j.child];
    const Eigen::Vector3d pc = g.centroid[j.parent], cc = g.centroid[j.child];
    // Pivot: the centre of the parent's end that faces the child.
    const Eigen::Vector3d u = (cc - pc).normalized();
    const Eigen::VectorXd proj = (P.rowwise() - pc.transpose()) * u;
    const double hi = proj.maxCoeff(), lo = proj.minCoeff(), cut = hi - 0.15 * (hi - lo);
    Eigen::Vector3d head = Eigen::Vector3d::Zero();
    int count = 0;
    for (Eigen::Index i = 0; i < P.rows(); ++i)
      if (proj[i] >= cut) head += P.row(i).transpose(), ++count;
    r.center = head / std::max(1, count);
    // Axes: the child's principal directions (middle: flexion, smallest: abduction).
    const Eigen::MatrixXd Q = Cv.rowwise() - cc.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Q.transpose() * Q);
    r.axis_a = es.eigenvectors().col(1);
    r.axis_b = es.eigenvectors().col(0);
    Eigen::MatrixXd angles(s.poses.size(), dofs);
    for (std::size_t i = 0; i < s.poses.size(); ++i)
      angles.row(i) = joint_angles(r, s.motions[i].linear()).transpose();
    const Eigen::Vector3d d = (cc - r.center).normalized();
    orient_a(j, r.axis_a, angles);
    if (dofs == 2) orient_b(j, &d, r.axis_a, r.axis_b, angles);
    r.sampled_deg.resize(dofs, 2);
    for (int k = 0; k < dofs; ++k) r.sampled_deg.row(k) << angles.col(k).minCoeff(), angles.col(k).maxCoeff();
    set_ranges(angles, o, r);
    rep.axes.axis_a = r.axis_a;
    rep.axes.axis_b = r.axis_b;
    rep.axes.angles_deg = angles;
    return r;
  });
}

// ---------------------------------------------------------------------------------------
// Reports

namespace {

const JointErrors& pick(const JointFitReport& r, bool loo) { return loo ? r.loo : r.errors; }

std::string fmt(const char* f, double a, double b, double c, double d) {
  char buf[128];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

}  // namespace

std::string report_csv(const FitSummary& s, bool loo) {
  std::string out = "joint,FMR,PMR,FMx,PMx\n";
  for (const auto& j : s.joints) {
    const JointErrors& e = pick(j, loo);
    if (e.poses == 0) continue;
    out += j.joint + fmt(",%.4f,%.4f,%.4f,%.4f\n", e.fm_rot_deg, e.pm_rot_deg, e.fm_trans_mm, e.pm_trans_mm);
  }
  const JointErrors& a = loo ? s.loo_average : s.average;
  out += "average" + fmt(",%.4f,%.4f,%.4f,%.4f\n", a.fm_rot_deg, a.pm_rot_deg, a.fm_trans_mm, a.pm_trans_mm);
  return out;
}

std::string report_table(const FitSummary& s, bool loo) {
  std::string out = loo ? "leave-one-pose-out prediction errors (each pose from a fit to the others)\n"
                        : "rig errors over the fitted poses (Table 1 of Wang et al. 2019)\n";
  out += "joint      FMR(deg)  PMR(deg)  FMx(mm)  PMx(mm)\n";
  for (const auto& j : s.joints) {
    const JointErrors& e = pick(j, loo);
    if (e.poses == 0) continue;
    char name[16];
    std::snprintf(name, sizeof name, "%-9s", j.joint.c_str());
    out += name + fmt("  %8.3f  %8.3f  %7.3f  %7.3f\n", e.fm_rot_deg, e.pm_rot_deg, e.fm_trans_mm, e.pm_trans_mm);
  }
  const JointErrors& a = loo ? s.loo_average : s.average;
  out += "average  " + fmt("  %8.3f  %8.3f  %7.3f  %7.3f\n", a.fm_rot_deg, a.pm_rot_deg, a.fm_trans_mm, a.pm_trans_mm);
  return out;
}

}  // namespace hand::rig
