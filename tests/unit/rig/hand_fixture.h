#pragma once
// A whole-hand rig on the default skeleton, built in code for the IK and retarget tests:
// bone frames after hphantom's anatomy (right hand, palm down: x ulnar, y distal, z dorsal),
// flexion about -x and abduction about +z of the child's frame, both tilted a few degrees,
// centres inside the parent's head, optional quadratic residuals (0.3 mm, 2 degrees at the
// range ends), and point clouds of the distal bones for the fingertip pads.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <string>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::test {

struct TestHand {
  rig::Skeleton skeleton;
  rig::Rig rig;
  std::map<std::string, Eigen::MatrixXd> distal_vertices;  ///< dist1..dist5, neutral world
};

namespace hand_fixture_detail {

constexpr double kPi = 3.14159265358979323846;
inline double rad(double deg) { return deg * kPi / 180.0; }

// Neutral frame of a long bone: origin at its base, columns x = y × z, y long axis, z dorsal.
inline Eigen::Isometry3d frame(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                               const Eigen::Vector3d& up) {
  const Eigen::Vector3d y = dir.normalized();
  const Eigen::Vector3d z = (up - up.dot(y) * y).normalized();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = y.cross(z);
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = origin;
  return T;
}

}  // namespace hand_fixture_detail

/// @param residuals  quadratic residuals in every joint with DOFs (else a partial model)
inline TestHand make_test_hand(bool residuals = true) {
  using namespace hand_fixture_detail;
  TestHand h;
  h.skeleton = rig::default_skeleton();
  const rig::Skeleton& S = h.skeleton;
  const double gap = 1.8;
  std::map<std::string, double> length = {
      {"mc1", 46}, {"prox1", 31}, {"dist1", 23}, {"mc2", 68}, {"prox2", 40}, {"mid2", 23},
      {"dist2", 17}, {"mc3", 65}, {"prox3", 45}, {"mid3", 27}, {"dist3", 19}, {"mc4", 58},
      {"prox4", 42}, {"mid4", 26}, {"dist4", 18}, {"mc5", 53}, {"prox5", 33}, {"mid5", 18},
      {"dist5", 16}};
  std::map<std::string, Eigen::Isometry3d> F;
  struct Ray {
    int finger;
    Eigen::Vector3d base;
    double fan_deg;
  };
  for (const Ray& r : {Ray{2, {-14.5, 0, 0}, -5}, Ray{3, {-5, 0, 1}, 0},
                       Ray{4, {4.5, -2.2, 0}, 5}, Ray{5, {13.5, -2.2, -1.5}, 11}}) {
    const Eigen::Vector3d dir(std::sin(rad(r.fan_deg)), std::cos(rad(r.fan_deg)), 0);
    Eigen::Vector3d origin = r.base;
    const std::string f = std::to_string(r.finger);
    for (const std::string& n : {"mc" + f, "prox" + f, "mid" + f, "dist" + f}) {
      F[n] = frame(origin, dir, Eigen::Vector3d::UnitZ());
      origin += (length[n] + gap) * dir;
    }
  }
  const Eigen::Vector3d tdir(-std::sin(rad(40)) * std::cos(rad(12)),
                             std::cos(rad(40)) * std::cos(rad(12)), -std::sin(rad(12)));
  Eigen::Vector3d torigin(-25, -8, -8);
  for (const char* n : {"mc1", "prox1", "dist1"}) {
    F[n] = frame(torigin, tdir, Eigen::Vector3d(-1, 0, 0));  // nail radial, as hphantom's
    torigin += (length[n] + gap) * tdir.normalized();
  }

  // A fixed small tilt of every joint's axes off the bone frame.
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(rad(3), Eigen::Vector3d(0.3, -0.5, 0.8).normalized()).toRotationMatrix();
  h.rig.model = residuals ? "full" : "partial";
  for (const rig::Joint& j : S.joints) {
    rig::RigJoint r = rig::rig_joint_of(S, j);
    r.sampled_deg = r.range_deg;
    if (r.dofs > 0) {
      const Eigen::Isometry3d& C = F.at(r.child);
      r.axis_a = tilt * -C.linear().col(0);
      r.axis_b = tilt * C.linear().col(2);
      const bool cmc = r.name.rfind("cmc", 0) == 0;
      const Eigen::Vector3d back = cmc ? Eigen::Vector3d(C.linear().col(1))
                                       : Eigen::Vector3d(F.at(r.parent).linear().col(1));
      r.center = C.translation() - (gap + (cmc ? 3.5 : 4.0)) * back;
      const int n = r.dofs == 1 ? 3 : 6;
      for (int k = 0; k < 3; ++k) {
        r.residual_translation[k].c = Eigen::VectorXd::Zero(n);
        r.residual_rotation[k].c = Eigen::VectorXd::Zero(n);
        if (!residuals) continue;
        const double s = k == 0 ? 1.0 : k == 1 ? -0.6 : 0.4;
        r.residual_translation[k].c[1] = 0.0015 * s;
        r.residual_translation[k].c[n == 3 ? 2 : 3] = 1.5e-5 * s;
        r.residual_rotation[k].c[1] = 0.008 * s;
        r.residual_rotation[k].c[n == 3 ? 2 : 3] = 8e-5 * s;
        if (n == 6) {
          r.residual_translation[k].c[2] = -0.002 * s;
          r.residual_rotation[k].c[5] = 1e-4 * s;
        }
      }
    }
    h.rig.joints.push_back(r);
  }

  // Distal bones: a tapering elliptic tube along the long axis, rounded at both ends.
  for (int f = 1; f <= 5; ++f) {
    const std::string n = "dist" + std::to_string(f);
    const double L = length[n], rx = f == 1 ? 3.2 : 2.6, rz = f == 1 ? 2.2 : 1.9;
    const int rings = 40, around = 24;
    Eigen::MatrixXd V(rings * around, 3);
    for (int i = 0; i < rings; ++i) {
      const double t = i / double(rings - 1), y = t * L;
      const double taper = std::sqrt(std::max(0.0, 1 - std::pow(2 * t - 1, 8))) * (1.1 - 0.35 * t);
      for (int k = 0; k < around; ++k) {
        const double a = 2 * kPi * k / around;
        const Eigen::Vector3d p(rx * taper * std::cos(a), y, rz * taper * std::sin(a));
        V.row(i * around + k) = (F.at(n) * p).transpose();
      }
    }
    h.distal_vertices[n] = V;
  }
  return h;
}

}  // namespace hand::test
