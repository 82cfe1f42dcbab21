#include "hand/sim/embed.h"

#include <tbb/parallel_for.h>

#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <vector>

#include "hand/core/error.h"
#include "hand/mesh/mesh_query.h"

namespace hand::sim {
namespace {

Eigen::Vector4d barycentric_in(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T, int t,
                               const Eigen::Vector3d& p) {
  const Eigen::Vector3d x0 = V.row(T(t, 0));
  Eigen::Matrix3d D;
  for (int k = 0; k < 3; ++k) D.col(k) = V.row(T(t, k + 1)).transpose() - x0;
  const Eigen::Vector3d b = D.inverse() * (p - x0);
  return {1 - b.sum(), b.x(), b.y(), b.z()};
}

// Tets binned by bounding box into a uniform grid of cells about one mean edge long.
class TetGrid {
 public:
  TetGrid(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T) {
    lo_ = V.colwise().minCoeff().transpose();
    const Eigen::Vector3d hi = V.colwise().maxCoeff().transpose();
    double edge = 0;
    for (int t = 0; t < T.rows(); ++t) edge += (V.row(T(t, 0)) - V.row(T(t, 1))).norm();
    cell_ = std::max(edge / T.rows(), 1e-6 * std::max(1.0, (hi - lo_).norm()));
    for (int k = 0; k < 3; ++k) n_[k] = std::max(1, static_cast<int>(std::ceil((hi[k] - lo_[k]) / cell_)) + 1);
    std::vector<std::pair<long, int>> entries;
    for (int t = 0; t < T.rows(); ++t) {
      Eigen::Vector3d a = V.row(T(t, 0)).transpose(), b = a;
      for (int k = 1; k < 4; ++k) {
        a = a.cwiseMin(V.row(T(t, k)).transpose());
        b = b.cwiseMax(V.row(T(t, k)).transpose());
      }
      const Eigen::Array3i i0 = index(a), i1 = index(b);
      for (int x = i0[0]; x <= i1[0]; ++x)
        for (int y = i0[1]; y <= i1[1]; ++y)
          for (int z = i0[2]; z <= i1[2]; ++z) entries.push_back({key(x, y, z), t});
    }
    std::sort(entries.begin(), entries.end());
    start_.reserve(entries.size() / 4);
    for (std::size_t i = 0; i < entries.size(); ++i) {
      if (i == 0 || entries[i].first != entries[i - 1].first) start_.push_back({entries[i].first, static_cast<int>(i)});
      tets_.push_back(entries[i].second);
    }
  }
  // The tets whose boxes overlap p's cell.
  std::pair<const int*, const int*> candidates(const Eigen::Vector3d& p) const {
    const Eigen::Array3i i = index(p);
    if ((i < 0).any() || (i >= n_).any()) return {nullptr, nullptr};
    const long k = key(i[0], i[1], i[2]);
    auto it = std::lower_bound(start_.begin(), start_.end(), std::make_pair(k, -1));
    if (it == start_.end() || it->first != k) return {nullptr, nullptr};
    const int end = std::next(it) == start_.end() ? static_cast<int>(tets_.size()) : std::next(it)->second;
    return {tets_.data() + it->second, tets_.data() + end};
  }

 private:
  Eigen::Array3i index(const Eigen::Vector3d& p) const {
    Eigen::Array3i i;
    for (int k = 0; k < 3; ++k) i[k] = static_cast<int>(std::floor((p[k] - lo_[k]) / cell_));
    return i;
  }
  long key(int x, int y, int z) const { return (static_cast<long>(z) * n_[1] + y) * n_[0] + x; }
  Eigen::Vector3d lo_;
  double cell_ = 1;
  Eigen::Array3i n_;
  std::vector<std::pair<long, int>> start_;  // (cell key, first index into tets_)
  std::vector<int> tets_;
};

}  // namespace

Eigen::MatrixXi boundary_faces(const Eigen::MatrixXi& T, Eigen::VectorXi* owner) {
  // Faces opposite corner k, ordered so that their normal points away from corner k.
  static const int face[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  std::map<std::array<int, 3>, std::pair<int, int>> count;  // sorted corners -> (uses, tet*4+k)
  for (int t = 0; t < T.rows(); ++t)
    for (int k = 0; k < 4; ++k) {
      std::array<int, 3> s = {T(t, face[k][0]), T(t, face[k][1]), T(t, face[k][2])};
      std::sort(s.begin(), s.end());
      auto& c = count[s];
      ++c.first;
      c.second = 4 * t + k;
    }
  std::vector<int> found;
  for (const auto& [s, c] : count)
    if (c.first == 1) found.push_back(c.second);
  std::sort(found.begin(), found.end());
  Eigen::MatrixXi F(static_cast<Eigen::Index>(found.size()), 3);
  if (owner) owner->resize(F.rows());
  for (std::size_t i = 0; i < found.size(); ++i) {
    const int t = found[i] / 4, k = found[i] % 4;
    for (int c = 0; c < 3; ++c) F(static_cast<Eigen::Index>(i), c) = T(t, face[k][c]);
    if (owner) (*owner)[static_cast<Eigen::Index>(i)] = t;
  }
  return F;
}

Embedding embed_points(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T, const Eigen::MatrixXd& P) {
  if (T.rows() == 0 || V.rows() == 0) throw Error("embedding: the tet mesh is empty");
  if (!P.allFinite()) throw Error("embedding: non-finite point");
  const TetGrid grid(V, T);
  Embedding e;
  e.tet = Eigen::VectorXi::Constant(P.rows(), -1);
  e.barycentric.resize(P.rows(), 4);
  tbb::parallel_for(Eigen::Index(0), P.rows(), [&](Eigen::Index i) {
    const Eigen::Vector3d p = P.row(i).transpose();
    auto [begin, end] = grid.candidates(p);
    double best = -std::numeric_limits<double>::infinity();
    for (const int* t = begin; t != end; ++t) {
      const Eigen::Vector4d b = barycentric_in(V, T, *t, p);
      if (b.minCoeff() > best) {
        best = b.minCoeff();
        e.tet[i] = *t;
        e.barycentric.row(i) = b.transpose();
      }
      if (best >= 0) break;
    }
    if (best < -1e-9) e.tet[i] = -1;
  });
  std::vector<Eigen::Index> out;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (e.tet[i] < 0) out.push_back(i);
  e.outside = static_cast<int>(out.size());
  if (out.empty()) return e;
  Eigen::VectorXi owner;
  const Eigen::MatrixXi F = boundary_faces(T, &owner);
  const mesh::MeshQuery query(V, F, "tet mesh boundary");
  std::vector<double> distance(out.size());
  tbb::parallel_for(std::size_t(0), out.size(), [&](std::size_t j) {
    const Eigen::Index i = out[j];
    const mesh::ClosestPoint c = query.closest(P.row(i).transpose());
    const int t = owner[c.face];
    e.tet[i] = t;
    e.barycentric.row(i) = barycentric_in(V, T, t, P.row(i).transpose()).transpose();
    distance[j] = c.distance;
  });
  e.max_outside_mm = *std::max_element(distance.begin(), distance.end());
  return e;
}

Eigen::MatrixXd deform_embedded(const Embedding& e, const Eigen::MatrixXi& T, const Eigen::MatrixXd& X) {
  Eigen::MatrixXd P(e.tet.size(), 3);
  tbb::parallel_for(Eigen::Index(0), P.rows(), [&](Eigen::Index i) {
    Eigen::RowVector3d p = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 4; ++k) p += e.barycentric(i, k) * X.row(T(e.tet[i], k));
    P.row(i) = p;
  });
  return P;
}

}  // namespace hand::sim
