#pragma once
// Ceres cost functors of the joint-axis fit (eqs. 1, 4, 5). Private to lib/rig (and its
// Jacobian tests): they bring Ceres headers.
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hand::rig::detail {

/// r(axis, angle) = (cos(angle/2), sin(angle/2) axis), written into q[4] as (w, x, y, z).
template <typename T>
void axis_quaternion(const T* axis, const T& angle_rad, T* q) {
  using std::cos;
  using std::sin;
  const T s = sin(angle_rad * T(0.5));
  q[0] = cos(angle_rad * T(0.5));
  q[1] = s * axis[0];
  q[2] = s * axis[1];
  q[3] = s * axis[2];
}

/// Hamilton product c = a b (quaternions as w, x, y, z).
template <typename T>
void quaternion_product(const T* a, const T* b, T* c) {
  c[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  c[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  c[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  c[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

/// residual = q - p (4 values, w x y z).
template <typename T>
void difference(const T* q, const Eigen::Quaterniond& p, T* residual) {
  residual[0] = q[0] - T(p.w());
  residual[1] = q[1] - T(p.x());
  residual[2] = q[2] - T(p.y());
  residual[3] = q[3] - T(p.z());
}

/// 1 DOF, eq. (1): residual r(a, phi) - p (4 values); parameters a[3] (unit sphere), phi[1]
/// (radians). Sum of squares = sum_i 2 - 2 p_i . r_i.
struct OneAxisCost {
  explicit OneAxisCost(const Eigen::Quaterniond& p) : p_(p) {}
  template <typename T>
  bool operator()(const T* a, const T* phi, T* residual) const {
    T q[4];
    axis_quaternion(a, phi[0], q);
    difference(q, p_, residual);
    return true;
  }
  Eigen::Quaterniond p_;
};

/// 2 DOF, eqs. (4, 5): residual r(a, phi) r(b, theta) - p; parameters frame[4] (a unit
/// quaternion F, a = F e_x, b = F e_y) and angles[2] (phi, theta, radians).
struct TwoAxisCost {
  explicit TwoAxisCost(const Eigen::Quaterniond& p) : p_(p) {}
  template <typename T>
  bool operator()(const T* frame, const T* angles, T* residual) const {
    const T ex[3] = {T(1), T(0), T(0)}, ey[3] = {T(0), T(1), T(0)};
    T a[3], b[3], qa[4], qb[4], q[4];
    ceres::UnitQuaternionRotatePoint(frame, ex, a);
    ceres::UnitQuaternionRotatePoint(frame, ey, b);
    axis_quaternion(a, angles[0], qa);
    axis_quaternion(b, angles[1], qb);
    quaternion_product(qa, qb, q);
    difference(q, p_, residual);
    return true;
  }
  Eigen::Quaterniond p_;
};

}  // namespace hand::rig::detail
