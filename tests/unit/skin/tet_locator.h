#pragma once
// Points located in a tet mesh by a uniform grid of the tets' bounding boxes: enough for the
// skinning tests and benchmark (hsim's embedding in lib/sim is the tools' one).
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <vector>

namespace hand::test {

/// Barycentric coordinates of p in tet t (sum 1; all >= 0 inside).
inline Eigen::Vector4d tet_barycentric(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T, int t,
                                       const Eigen::Vector3d& p) {
  Eigen::Matrix3d D;
  for (int k = 0; k < 3; ++k) D.col(k) = (V.row(T(t, k + 1)) - V.row(T(t, 0))).transpose();
  const Eigen::Vector3d l = D.lu().solve(p - V.row(T(t, 0)).transpose());
  return Eigen::Vector4d(1 - l.sum(), l[0], l[1], l[2]);
}

/// Per point, among the tets whose bounding boxes grown by `margin` overlap the point's grid
/// cell, the one whose smallest barycentric coordinate is largest (the containing tet, else a
/// near one), and the coordinates; tet -1 (coordinates 0) where there is none.
/// @param[in]  V  #V by 3, T #T by 4: the tet mesh
/// @param[in]  P  #P by 3 points
/// @param[out] tet         #P tet index
/// @param[out] barycentric #P by 4
inline void locate_in_tets(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                           const Eigen::MatrixXd& P, double margin, Eigen::VectorXi& tet,
                           Eigen::MatrixX4d& barycentric) {
  const Eigen::RowVector3d lo = V.colwise().minCoeff().array() - margin;
  const Eigen::RowVector3d hi = V.colwise().maxCoeff().array() + margin;
  const double cell = std::cbrt((hi - lo).prod() / std::max<double>(1, T.rows()) * 4);
  const Eigen::Array3i n = (((hi - lo) / cell).array().ceil().cast<int>()).max(1).transpose();
  const auto cell_of = [&](const Eigen::RowVector3d& x) {
    return (((x - lo) / cell).array().floor().cast<int>().max(0).min(n.transpose() - 1)).eval();
  };
  std::vector<std::vector<int>> grid(n.prod());
  for (int t = 0; t < T.rows(); ++t) {
    Eigen::RowVector3d a = V.row(T(t, 0)), b = a;
    for (int k = 1; k < 4; ++k) {
      a = a.cwiseMin(V.row(T(t, k)));
      b = b.cwiseMax(V.row(T(t, k)));
    }
    const auto ca = cell_of(a.array() - margin), cb = cell_of(b.array() + margin);
    for (int z = ca[2]; z <= cb[2]; ++z)
      for (int y = ca[1]; y <= cb[1]; ++y)
        for (int x = ca[0]; x <= cb[0]; ++x) grid[(z * n[1] + y) * n[0] + x].push_back(t);
  }
  tet = Eigen::VectorXi::Constant(P.rows(), -1);
  barycentric = Eigen::MatrixX4d::Zero(P.rows(), 4);
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const auto c = cell_of(P.row(i));
    double best = -INFINITY;
    for (int t : grid[(c[2] * n[1] + c[1]) * n[0] + c[0]]) {
      const Eigen::Vector4d l = tet_barycentric(V, T, t, P.row(i).transpose());
      if (l.minCoeff() > best) {
        best = l.minCoeff();
        tet[i] = t;
        barycentric.row(i) = l.transpose();
      }
    }
  }
}

}  // namespace hand::test
