#pragma once
// The test oracle for hview's cameras: where a pinhole camera puts a world point, written
// independently of VTK and of lib/view.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "hand/view/camera.h"

namespace hand::test {

/// Pixel (x right, y down, continuous: pixel (i, j) covers [i, i+1) x [j, j+1)) of world point
/// `p` in a w x h picture through a perspective camera with vertical view angle.
inline Eigen::Vector2d project(const view::Camera& c, int w, int h, const Eigen::Vector3d& p) {
  const Eigen::Vector3d f = (c.focal_point - c.position).normalized();
  const Eigen::Vector3d up = (c.view_up - c.view_up.dot(f) * f).normalized();
  const Eigen::Vector3d right = f.cross(up);
  const Eigen::Vector3d d = p - c.position;
  const double focal = (h / 2.0) / std::tan(c.view_angle_deg * M_PI / 360.0);
  return {w / 2.0 + focal * d.dot(right) / d.dot(f), h / 2.0 - focal * d.dot(up) / d.dot(f)};
}

}  // namespace hand::test
