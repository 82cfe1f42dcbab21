#pragma once
// Shared by tests and benchmarks: a mesh whose vertices are slid along its surface, so that
// registering onto it meets no exact vertex correspondence (as with meshes made separately).
#include <random>

#include "hand/io/mesh_io.h"
#include "hand/reg/icp.h"

namespace hand::test {

/// Every vertex moved within its tangent plane by up to `fraction` of the mean edge length
/// (deterministic for a seed); the surface changes only to second order.
inline TriMesh jittered(TriMesh m, double fraction, unsigned seed) {
  const reg::IcpTarget t(m.V, m.F);
  double edge = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) edge += (m.V.row(m.F(f, 0)) - m.V.row(m.F(f, 1))).norm();
  edge /= static_cast<double>(std::max<Eigen::Index>(1, m.F.rows()));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const Eigen::Vector3d n = t.normals().row(i).transpose();
    Eigen::Vector3d d(u(rng), u(rng), u(rng));
    d -= d.dot(n) * n;
    if (d.norm() > 1) d.normalize();
    m.V.row(i) += fraction * edge * d.transpose();
  }
  return m;
}

}  // namespace hand::test
