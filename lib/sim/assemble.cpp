#include <Eigen/LU>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "hand/core/error.h"
#include "hand/sim/assemble.h"

namespace hand::sim {
namespace {

// The 78 local (row, col) entries of a tet's 12 by 12 Hessian that land in the global upper
// triangle: the upper half of each vertex's 3 by 3 diagonal block, all of each block (a, b),
// a < b (the global entry is (min, max) of the two indices).
using LocalEntries = std::array<std::pair<int, int>, 78>;
const LocalEntries& local_entries() {
  static const LocalEntries e = [] {
    LocalEntries l{};
    int n = 0;
    for (int a = 0; a < 4; ++a)
      for (int b = a; b < 4; ++b)
        for (int i = 0; i < 3; ++i)
          for (int j = (a == b ? i : 0); j < 3; ++j)
            l[static_cast<std::size_t>(n++)] = {3 * a + i, 3 * b + j};
    return l;
  }();
  return e;
}

std::pair<int, int> global_entry(const Eigen::MatrixXi& T, Eigen::Index t, int p, int q) {
  const int r = 3 * T(t, p / 3) + p % 3, c = 3 * T(t, q / 3) + q % 3;
  return r <= c ? std::make_pair(r, c) : std::make_pair(c, r);
}

Eigen::Matrix<double, 3, 4> tet_positions(const Eigen::MatrixXd& X, const Eigen::MatrixXi& T,
                                          Eigen::Index t) {
  Eigen::Matrix<double, 3, 4> x;
  for (int k = 0; k < 4; ++k) x.col(k) = X.row(T(t, k)).transpose();
  return x;
}

void check_positions(const Eigen::MatrixXd& X, int nv) {
  if (X.rows() != nv || X.cols() != 3)
    throw Error("elastic model: positions are " + std::to_string(X.rows()) + " by " +
                std::to_string(X.cols()) + ", the mesh has " + std::to_string(nv) + " vertices");
}

// Runs f(t) over every tet: the colours in order, the chunks of a colour in parallel, the tets
// of a chunk in order.
template <class PerTet>
void for_each_tet_colored(const std::vector<int>& order, const std::vector<int>& chunk_start,
                          const std::vector<int>& color_start, PerTet&& f) {
  for (std::size_t c = 0; c + 1 < color_start.size(); ++c)
    tbb::parallel_for(tbb::blocked_range<int>(color_start[c], color_start[c + 1], 1),
                      [&](const tbb::blocked_range<int>& r) {
                        for (int k = r.begin(); k < r.end(); ++k)
                          for (int i = chunk_start[static_cast<std::size_t>(k)];
                               i < chunk_start[static_cast<std::size_t>(k) + 1]; ++i)
                            f(order[static_cast<std::size_t>(i)]);
                      });
}

// Tets in Morton order of their centroids (21 bits per axis over the bounding box): chunks of
// consecutive tets in this order are compact, so a chunk's Hessian entries stay in cache.
std::vector<int> spatial_order(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T) {
  const auto nt = static_cast<std::size_t>(T.rows());
  std::vector<std::pair<std::uint64_t, int>> key(nt);
  const Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  const Eigen::RowVector3d scale = ((1 << 21) - 1) / (hi - lo).cwiseMax(1e-300).array();
  auto spread = [](std::uint64_t v) {  // bit i -> bit 3 i
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  for (std::size_t t = 0; t < nt; ++t) {
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 4; ++k) c += V.row(T(static_cast<Eigen::Index>(t), k));
    const Eigen::RowVector3d q = ((0.25 * c - lo).array() * scale.array()).round();
    const auto code = [&](int a) { return spread(static_cast<std::uint64_t>(q(a))) << a; };
    key[t] = {code(0) | code(1) | code(2), static_cast<int>(t)};
  }
  std::sort(key.begin(), key.end());
  std::vector<int> order(nt);
  for (std::size_t i = 0; i < nt; ++i) order[i] = key[i].second;
  return order;
}

Eigen::VectorXd cell_column(const TetMesh& m, const std::string& name) {
  const Field& f = m.cell_data.at(name);
  if (f.values.rows() != m.T.rows() || f.values.cols() != 1)
    throw Error("tet mesh: cell field " + name + " is " + std::to_string(f.values.rows()) +
                " by " + std::to_string(f.values.cols()) + ", expected " +
                std::to_string(m.T.rows()) + " by 1");
  return f.values.col(0);
}

std::pair<Eigen::VectorXd, Eigen::VectorXd> materials_of(const TetMesh& m) {
  if (m.cell_data.count("E_Pa") && m.cell_data.count("nu"))
    return {cell_column(m, "E_Pa"), cell_column(m, "nu")};
  if (!m.cell_data.count("material") || m.materials.empty())
    throw Error("tet mesh: no cell fields E_Pa and nu and no material table");
  const Eigen::VectorXd id = cell_column(m, "material");
  Eigen::VectorXd E(m.T.rows()), nu(m.T.rows());
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    const auto k = static_cast<long>(id(t));
    if (k < 0 || k >= static_cast<long>(m.materials.size()))
      throw Error("tet mesh: tet " + std::to_string(t) + " has material " + std::to_string(k) +
                  " of " + std::to_string(m.materials.size()));
    E(t) = m.materials[static_cast<std::size_t>(k)].youngs_pa;
    nu(t) = m.materials[static_cast<std::size_t>(k)].poisson;
  }
  return {E, nu};
}

}  // namespace

ElasticModel::ElasticModel(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                           const Eigen::VectorXd& E, const Eigen::VectorXd& nu,
                           double volume_weight)
    : num_vertices_(static_cast<int>(V.rows())), T_(T), rest_(precompute_rest(V, T, E, nu)) {
  for (TetRest& r : rest_) r.volume_weight = volume_weight;
  build_schedule(V);
  build_pattern();
}

ElasticModel::ElasticModel(const TetMesh& mesh, double volume_weight)
    : ElasticModel(mesh.V, mesh.T, materials_of(mesh).first, materials_of(mesh).second,
                   volume_weight) {}

void ElasticModel::build_schedule(const Eigen::MatrixXd& V) {
  // Chunks of consecutive tets in Morton order, at most 256 and about #T / 512 tets each (a
  // size that depends on the mesh only, not on the thread count), greedily coloured in that
  // order: a chunk gets the smallest colour that no chunk sharing one of its vertices has.
  const std::vector<int> order = spatial_order(V, T_);
  const int nt = static_cast<int>(T_.rows());
  const int size = std::clamp(nt / 512, 1, 256);
  const int nchunks = (nt + size - 1) / size;
  std::vector<std::vector<int>> vertex_colors(static_cast<std::size_t>(num_vertices_));
  std::vector<int> chunk_color(static_cast<std::size_t>(nchunks)), stamp;
  int ncolors = 0;
  for (int k = 0; k < nchunks; ++k) {
    const int begin = k * size, end = std::min(nt, begin + size);
    for (int i = begin; i < end; ++i)
      for (int v = 0; v < 4; ++v)
        for (int c : vertex_colors[static_cast<std::size_t>(T_(order[i], v))]) {
          if (c >= static_cast<int>(stamp.size()))
            stamp.resize(static_cast<std::size_t>(c) + 1, -1);
          stamp[static_cast<std::size_t>(c)] = k;
        }
    int c = 0;
    while (c < static_cast<int>(stamp.size()) && stamp[static_cast<std::size_t>(c)] == k) ++c;
    chunk_color[static_cast<std::size_t>(k)] = c;
    ncolors = std::max(ncolors, c + 1);
    for (int i = begin; i < end; ++i)
      for (int v = 0; v < 4; ++v) {
        std::vector<int>& vc = vertex_colors[static_cast<std::size_t>(T_(order[i], v))];
        if (vc.empty() || vc.back() != c) vc.push_back(c);
      }
  }
  // Chunks sorted by colour (stable: Morton order within a colour), tets laid out chunk by chunk.
  color_start_.assign(static_cast<std::size_t>(ncolors) + 1, 0);
  for (int c : chunk_color) ++color_start_[static_cast<std::size_t>(c) + 1];
  for (int c = 0; c < ncolors; ++c) color_start_[c + 1] += color_start_[c];
  std::vector<int> chunks(static_cast<std::size_t>(nchunks));
  std::vector<int> next(color_start_.begin(), color_start_.end() - 1);
  for (int k = 0; k < nchunks; ++k) chunks[static_cast<std::size_t>(next[chunk_color[k]]++)] = k;
  tet_order_.clear();
  tet_order_.reserve(static_cast<std::size_t>(nt));
  chunk_start_.assign(1, 0);
  for (int k : chunks) {
    for (int i = k * size; i < std::min(nt, (k + 1) * size); ++i) tet_order_.push_back(order[i]);
    chunk_start_.push_back(static_cast<int>(tet_order_.size()));
  }
}

void ElasticModel::build_pattern() {
  const int n = 3 * num_vertices_;
  const LocalEntries& local = local_entries();
  std::vector<Eigen::Triplet<double, int>> trip;
  trip.reserve(static_cast<std::size_t>(T_.rows()) * 78 + static_cast<std::size_t>(n));
  for (int d = 0; d < n; ++d) trip.emplace_back(d, d, 0.0);
  for (Eigen::Index t = 0; t < T_.rows(); ++t)
    for (const auto& [p, q] : local) {
      const auto [r, c] = global_entry(T_, t, p, q);
      trip.emplace_back(r, c, 0.0);
    }
  pattern_.resize(n, n);
  pattern_.setFromTriplets(trip.begin(), trip.end());
  pattern_.makeCompressed();

  const int* outer = pattern_.outerIndexPtr();
  const int* inner = pattern_.innerIndexPtr();
  auto position = [&](int r, int c) {
    const int* it = std::lower_bound(inner + outer[c], inner + outer[c + 1], r);
    return static_cast<int>(it - inner);
  };
  diagonal_.resize(static_cast<std::size_t>(n));
  for (int d = 0; d < n; ++d) diagonal_[static_cast<std::size_t>(d)] = position(d, d);
  positions_.resize(static_cast<std::size_t>(T_.rows()) * 78);
  tbb::parallel_for(Eigen::Index(0), T_.rows(), [&](Eigen::Index t) {
    for (std::size_t e = 0; e < 78; ++e) {
      const auto [r, c] = global_entry(T_, t, local[e].first, local[e].second);
      positions_[static_cast<std::size_t>(t) * 78 + e] = position(r, c);
    }
  });
}

double ElasticModel::energy(const Eigen::MatrixXd& X) const {
  check_positions(X, num_vertices_);
  std::vector<double> e(rest_.size());
  tbb::parallel_for(Eigen::Index(0), T_.rows(), [&](Eigen::Index t) {
    const auto i = static_cast<std::size_t>(t);
    e[i] = tet_energy(tet_positions(X, T_, t), rest_[i]);
  });
  double sum = 0;
  for (double v : e) sum += v;  // in tet order: deterministic
  return sum;
}

double ElasticModel::energy_gradient(const Eigen::MatrixXd& X, Eigen::VectorXd& g) const {
  check_positions(X, num_vertices_);
  g.setZero(3 * num_vertices_);
  std::vector<double> e(rest_.size());
  for_each_tet_colored(tet_order_, chunk_start_, color_start_, [&](int t) {
    Eigen::Matrix<double, 12, 1> gt;
    e[static_cast<std::size_t>(t)] =
        tet_energy_gradient(tet_positions(X, T_, t), rest_[static_cast<std::size_t>(t)], gt);
    for (int k = 0; k < 4; ++k) g.segment<3>(3 * T_(t, k)) += gt.segment<3>(3 * k);
  });
  double sum = 0;
  for (double v : e) sum += v;
  return sum;
}

double ElasticModel::energy_gradient_hessian(const Eigen::MatrixXd& X, Eigen::VectorXd& g,
                                             Eigen::SparseMatrix<double>& H,
                                             bool project) const {
  check_positions(X, num_vertices_);
  if (H.rows() != pattern_.rows() || H.nonZeros() != pattern_.nonZeros() ||
      !H.isCompressed())
    H = pattern_;
  std::fill(H.valuePtr(), H.valuePtr() + H.nonZeros(), 0.0);
  double* values = H.valuePtr();
  g.setZero(3 * num_vertices_);
  std::vector<double> e(rest_.size());
  const LocalEntries& local = local_entries();
  for_each_tet_colored(tet_order_, chunk_start_, color_start_, [&](int t) {
    Eigen::Matrix<double, 12, 1> gt;
    Eigen::Matrix<double, 12, 12> Ht;
    const auto& r = rest_[static_cast<std::size_t>(t)];
    const Eigen::Matrix<double, 3, 4> x = tet_positions(X, T_, t);
    e[static_cast<std::size_t>(t)] = project ? tet_energy_gradient_psd_hessian(x, r, gt, Ht)
                                             : tet_energy_gradient_hessian(x, r, gt, Ht);
    for (int k = 0; k < 4; ++k) g.segment<3>(3 * T_(t, k)) += gt.segment<3>(3 * k);
    const int* pos = positions_.data() + static_cast<std::size_t>(t) * 78;
    for (std::size_t k = 0; k < 78; ++k) values[pos[k]] += Ht(local[k].first, local[k].second);
  });
  double sum = 0;
  for (double v : e) sum += v;
  return sum;
}

double ElasticModel::min_jacobian(const Eigen::MatrixXd& X) const {
  check_positions(X, num_vertices_);
  return tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, T_.rows()), std::numeric_limits<double>::infinity(),
      [&](const tbb::blocked_range<Eigen::Index>& r, double m) {
        for (Eigen::Index t = r.begin(); t < r.end(); ++t)
          m = std::min(m, deformation_gradient(tet_positions(X, T_, t),
                                               rest_[static_cast<std::size_t>(t)].Dm_inv)
                              .determinant());
        return m;
      },
      [](double a, double b) { return std::min(a, b); });
}

}  // namespace hand::sim
