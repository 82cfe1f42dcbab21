#pragma once
// Private to lib/tet: per-face geometry of triangle meshes.
#include <Eigen/Geometry>

#include "hand/io/mesh_io.h"

namespace hand::tet::detail {

inline Eigen::Vector3d face_centroid(const TriMesh& m, Eigen::Index f) {
  return (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))).transpose() / 3.0;
}

inline Eigen::Vector3d face_normal(const TriMesh& m, Eigen::Index f) {
  const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return (b - a).cross(c - a).normalized();
}

inline double face_area(const TriMesh& m, Eigen::Index f) {
  const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return 0.5 * (b - a).cross(c - a).norm();
}

}  // namespace hand::tet::detail
