#include "hand/rig/compare_rigs.h"

#include <algorithm>
#include <cmath>

namespace hand::rig {
namespace {
double angle_deg(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v)) * 180 / M_PI;
}
}  // namespace

RigDifference compare_rigs(const Rig& fit, const Rig& ref) {
  RigDifference out;
  for (const auto& r : ref.joints) {
    if (r.dofs == 0) continue;
    const int k = fit.joint_index(r.name);
    if (k < 0) continue;
    const RigJoint& f = fit.joints[k];
    if (f.dofs != r.dofs) continue;
    double axis = angle_deg(f.axis_a, r.axis_a);
    if (r.dofs == 2) axis = std::max(axis, angle_deg(f.axis_b, r.axis_b));
    const Eigen::Vector3d d = f.center - r.center;
    const double centre = r.dofs == 1 ? (d - d.dot(r.axis_a) * r.axis_a).norm() : d.norm();
    out.max_axis_deg = std::max(out.max_axis_deg, axis);
    out.max_centre_mm = std::max(out.max_centre_mm, centre);
    out.joints.push_back({r.name, axis, centre});
  }
  return out;
}

}  // namespace hand::rig
