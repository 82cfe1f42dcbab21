#include <Eigen/LU>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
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

// Runs f(t) over every tet, the colours in order, the tets of a colour in parallel.
template <class PerTet>
void for_each_tet_colored(const std::vector<int>& order, const std::vector<int>& start,
                          PerTet&& f) {
  for (std::size_t c = 0; c + 1 < start.size(); ++c)
    tbb::parallel_for(tbb::blocked_range<int>(start[c], start[c + 1], 64),
                      [&](const tbb::blocked_range<int>& r) {
                        for (int i = r.begin(); i < r.end(); ++i)
                          f(order[static_cast<std::size_t>(i)]);
                      });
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
                           const Eigen::VectorXd& E, const Eigen::VectorXd& nu)
    : num_vertices_(static_cast<int>(V.rows())), T_(T), rest_(precompute_rest(V, T, E, nu)) {
  build_schedule();
  build_pattern();
}

ElasticModel::ElasticModel(const TetMesh& mesh)
    : ElasticModel(mesh.V, mesh.T, materials_of(mesh).first, materials_of(mesh).second) {}

void ElasticModel::build_schedule() {
  // Greedy colouring in tet order: the smallest colour none of the tet's vertices has yet.
  const auto nt = static_cast<int>(T_.rows());
  std::vector<std::vector<int>> vertex_colors(static_cast<std::size_t>(num_vertices_));
  std::vector<int> color(static_cast<std::size_t>(nt)), stamp;
  int ncolors = 0;
  for (int t = 0; t < nt; ++t) {
    for (int k = 0; k < 4; ++k)
      for (int c : vertex_colors[static_cast<std::size_t>(T_(t, k))]) {
        if (c >= static_cast<int>(stamp.size())) stamp.resize(static_cast<std::size_t>(c) + 1, -1);
        stamp[static_cast<std::size_t>(c)] = t;
      }
    int c = 0;
    while (c < static_cast<int>(stamp.size()) && stamp[static_cast<std::size_t>(c)] == t) ++c;
    color[static_cast<std::size_t>(t)] = c;
    ncolors = std::max(ncolors, c + 1);
    for (int k = 0; k < 4; ++k) vertex_colors[static_cast<std::size_t>(T_(t, k))].push_back(c);
  }
  color_start_.assign(static_cast<std::size_t>(ncolors) + 1, 0);
  for (int c : color) ++color_start_[static_cast<std::size_t>(c) + 1];
  for (int c = 0; c < ncolors; ++c) color_start_[c + 1] += color_start_[c];
  color_order_.resize(static_cast<std::size_t>(nt));
  std::vector<int> next(color_start_.begin(), color_start_.end() - 1);
  for (int t = 0; t < nt; ++t) color_order_[static_cast<std::size_t>(next[color[t]]++)] = t;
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
  for_each_tet_colored(color_order_, color_start_, [&](int t) {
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
  for_each_tet_colored(color_order_, color_start_, [&](int t) {
    Eigen::Matrix<double, 12, 1> gt;
    Eigen::Matrix<double, 12, 12> Ht;
    e[static_cast<std::size_t>(t)] = tet_energy_gradient_hessian(
        tet_positions(X, T_, t), rest_[static_cast<std::size_t>(t)], gt, Ht);
    if (project) project_psd(Ht);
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
