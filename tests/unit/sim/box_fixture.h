#pragma once
// A tet-meshed box generated in code: nx by ny by nz cubes of side h, each split into the 6
// tets of the Kuhn (Freudenthal) triangulation, which is conforming across cubes.
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <utility>

namespace hand::test {

struct Box {
  Eigen::MatrixXd V;
  Eigen::MatrixXi T;
  int nx, ny, nz;
  int vertex(int i, int j, int k) const { return (k * (ny + 1) + j) * (nx + 1) + i; }
};

inline Box make_box(int nx, int ny, int nz, double h) {
  Box b{Eigen::MatrixXd((nx + 1) * (ny + 1) * (nz + 1), 3), Eigen::MatrixXi(6 * nx * ny * nz, 4),
        nx, ny, nz};
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) b.V.row(b.vertex(i, j, k)) << i * h, j * h, k * h;
  int t = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        std::array<int, 3> axes{0, 1, 2};
        do {  // a path 000 -> 111 along the axes in this order
          std::array<int, 3> c{i, j, k};
          std::array<int, 4> v;
          v[0] = b.vertex(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[static_cast<std::size_t>(axes[static_cast<std::size_t>(s)])];
            v[static_cast<std::size_t>(s) + 1] = b.vertex(c[0], c[1], c[2]);
          }
          Eigen::Matrix3d D;
          for (int s = 0; s < 3; ++s) D.col(s) = (b.V.row(v[s + 1]) - b.V.row(v[0])).transpose();
          if (D.determinant() < 0) std::swap(v[2], v[3]);
          b.T.row(t++) << v[0], v[1], v[2], v[3];
        } while (std::next_permutation(axes.begin(), axes.end()));
      }
  return b;
}

}  // namespace hand::test
