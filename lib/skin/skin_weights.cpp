#include "hand/skin/skin_weights.h"

#include <tbb/parallel_for.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "hand/core/error.h"
#include "hand/sim/cholmod_solver.h"
#include "weight_rows.h"

namespace hand::skin {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Per vertex the bone it is constrained to, or -1.
std::vector<int> constrained_bones(int num_vertices, const std::vector<BoneConstraint>& constraints,
                                   int num_bones) {
  std::vector<int> bone_of(num_vertices, -1);
  for (std::size_t k = 0; k < constraints.size(); ++k) {
    const BoneConstraint& c = constraints[k];
    const std::string what = "skin weights: constraint " + std::to_string(k);
    if (c.vertex < 0 || c.vertex >= num_vertices)
      throw Error(what + ": vertex " + std::to_string(c.vertex) + " outside the tet mesh's " +
                  std::to_string(num_vertices) + " vertices");
    if (c.bone < 0 || c.bone >= num_bones)
      throw Error(what + ": bone " + std::to_string(c.bone) + " outside the " +
                  std::to_string(num_bones) + " bones");
    int& b = bone_of[c.vertex];
    if (b >= 0)
      throw Error(what + ": vertex " + std::to_string(c.vertex) + " is constrained twice");
    b = c.bone;
  }
  return bone_of;
}

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

// Per vertex: whether L's graph connects it to a constrained vertex (a vertex with no
// nonzero diagonal is in no tet that counts).
std::vector<char> reached_vertices(const Eigen::SparseMatrix<double>& L,
                                   const std::vector<int>& bone_of) {
  const int n = static_cast<int>(L.rows());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<char> in_tet(n, 0);
  for (int j = 0; j < n; ++j)
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, j); it; ++it) {
      if (it.row() == j)
        in_tet[j] = it.value() > 0;
      else
        parent[find_root(parent, static_cast<int>(it.row()))] = find_root(parent, j);
    }
  std::vector<char> root_reached(n, 0);
  for (int i = 0; i < n; ++i)
    if (bone_of[i] >= 0) root_reached[find_root(parent, i)] = 1;
  std::vector<char> reached(n, 0);
  for (int i = 0; i < n; ++i) reached[i] = in_tet[i] && root_reached[find_root(parent, i)];
  return reached;
}

// The Dirichlet problem's system: the upper triangle of L_ff and, per bone, the right-hand
// side -L_fc 1_b (1_b: the indicator of the vertices constrained to bone b).
void split_system(const Eigen::SparseMatrix<double>& L, const std::vector<int>& free_index,
                  const std::vector<int>& bone_of, int num_free, int num_bones,
                  Eigen::SparseMatrix<double>& A, Eigen::MatrixXd& B) {
  std::vector<Eigen::Triplet<double>> upper;
  upper.reserve(static_cast<std::size_t>(L.nonZeros() / 2 + L.rows()));
  B.setZero(num_free, num_bones);
  for (int j = 0; j < L.outerSize(); ++j) {
    const int fj = free_index[j], bj = bone_of[j];
    for (Eigen::SparseMatrix<double>::InnerIterator it(L, j); it; ++it) {
      const int fi = free_index[it.row()];
      if (fi < 0) continue;
      if (fj >= 0 && fi <= fj) upper.emplace_back(fi, fj, it.value());
      if (bj >= 0) B(fi, bj) -= it.value();
    }
  }
  A.resize(num_free, num_free);
  A.setFromTriplets(upper.begin(), upper.end());
  A.makeCompressed();
}

// X = L_ff^-1 B, column b only for bones with constraints (the others stay 0).
Eigen::MatrixXd solve_bones(const Eigen::SparseMatrix<double>& A, const Eigen::MatrixXd& B,
                            const std::vector<char>& solved, WeightSummary& s) {
  Eigen::MatrixXd X = Eigen::MatrixXd::Zero(B.rows(), B.cols());
  if (A.rows() == 0) return X;
  auto t0 = Clock::now();
  sim::CholmodSolver solver;
  solver.analyze(A);
  if (!solver.factorize(A))
    throw QualityError(
        "skin weights: the Laplacian of the free vertices is not positive definite (" +
        solver.message() + ")");
  s.factorize_seconds = since(t0);
  t0 = Clock::now();
  Eigen::VectorXd x;
  for (Eigen::Index b = 0; b < B.cols(); ++b) {
    if (!solved[b]) continue;
    solver.solve(B.col(b), x);
    X.col(b) = x;
  }
  s.solve_seconds = since(t0);
  return X;
}

// Per vertex: the raw weights (constrained: its bone's 1; free: the solution), the range and
// sum of the free vertices' in the summary, then finish_row.
std::vector<WeightRow> weight_rows(const Eigen::MatrixXd& X, const std::vector<int>& free_index,
                                   const std::vector<int>& bone_of, const std::vector<char>& solved,
                                   const WeightOptions& options, WeightSummary& s) {
  const std::size_t n = bone_of.size();
  std::vector<WeightRow> rows(n);
  constexpr double inf = std::numeric_limits<double>::infinity();
  std::vector<double> lo(n, inf), hi(n, -inf), sum_error(n, 0.0), dropped(n, 0.0);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
    if (bone_of[i] >= 0) {
      rows[i] = {{bone_of[i], 1.0}};
      return;
    }
    const int f = free_index[i];
    if (f < 0) return;
    double sum = 0;
    for (Eigen::Index b = 0; b < X.cols(); ++b) {
      if (!solved[b]) continue;
      const double w = X(f, b);
      lo[i] = std::min(lo[i], w);
      hi[i] = std::max(hi[i], w);
      sum += w;
      rows[i].emplace_back(static_cast<int>(b), w);
    }
    sum_error[i] = std::abs(sum - 1);
    dropped[i] = finish_row(rows[i], options);
  });
  s.min_raw = s.free ? *std::min_element(lo.begin(), lo.end()) : 0.0;
  s.max_raw = s.free ? *std::max_element(hi.begin(), hi.end()) : 0.0;
  s.negative_vertices =
      static_cast<int>(std::count_if(lo.begin(), lo.end(), [](double w) { return w < 0; }));
  s.max_sum_error = *std::max_element(sum_error.begin(), sum_error.end());
  s.max_dropped = *std::max_element(dropped.begin(), dropped.end());
  return rows;
}

}  // namespace

Eigen::SparseMatrix<double> tet_laplacian(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                          int* degenerate) {
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(static_cast<std::size_t>(16 * T.rows()));
  int skipped = 0;
  for (Eigen::Index t = 0; t < T.rows(); ++t) {
    Eigen::Matrix3d D;
    double longest = 0;
    for (int k = 0; k < 3; ++k) D.col(k) = (V.row(T(t, k + 1)) - V.row(T(t, 0))).transpose();
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        longest = std::max(longest, (V.row(T(t, a)) - V.row(T(t, b))).norm());
    const double det = D.determinant();
    if (!(std::abs(det) > 1e-12 * longest * longest * longest)) {
      ++skipped;
      continue;
    }
    // Rows 1-3: the gradients of the barycentric coordinates of corners 1-3; row 0 completes
    // the partition of unity.
    Eigen::Matrix<double, 4, 3> G;
    G.bottomRows<3>() = D.inverse();
    G.row(0) = -G.bottomRows<3>().colwise().sum();
    const Eigen::Matrix4d K = (std::abs(det) / 6.0) * G * G.transpose();
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) entries.emplace_back(T(t, a), T(t, b), K(a, b));
  }
  Eigen::SparseMatrix<double> L(V.rows(), V.rows());
  L.setFromTriplets(entries.begin(), entries.end());
  if (degenerate) *degenerate = skipped;
  return L;
}

SkinWeights harmonic_bone_weights(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                  const std::vector<BoneConstraint>& constraints, int num_bones,
                                  const WeightOptions& options, WeightSummary* summary) {
  const auto t0 = Clock::now();
  if (T.size() && (T.cols() != 4 || T.minCoeff() < 0 || T.maxCoeff() >= V.rows()))
    throw Error("skin weights: tets must be #T by 4 indices of the " + std::to_string(V.rows()) +
                " vertices");
  WeightSummary s;
  s.vertices = static_cast<int>(V.rows());
  const std::vector<int> bone_of = constrained_bones(s.vertices, constraints, num_bones);
  const Eigen::SparseMatrix<double> L = tet_laplacian(V, T, &s.degenerate_tets);
  const std::vector<char> reached = reached_vertices(L, bone_of);
  std::vector<int> free_index(bone_of.size(), -1);
  std::vector<char> solved(static_cast<std::size_t>(std::max(num_bones, 0)), 0);
  for (std::size_t i = 0; i < bone_of.size(); ++i) {
    if (bone_of[i] >= 0)
      solved[bone_of[i]] = 1;
    else if (reached[i])
      free_index[i] = s.free++;
    else
      ++s.unreached;
  }
  s.constrained = static_cast<int>(constraints.size());
  s.bones_solved = static_cast<int>(std::count(solved.begin(), solved.end(), 1));
  Eigen::SparseMatrix<double> A;
  Eigen::MatrixXd B;
  split_system(L, free_index, bone_of, s.free, num_bones, A, B);
  s.assemble_seconds = since(t0);
  const Eigen::MatrixXd X = solve_bones(A, B, solved, s);
  SkinWeights out;
  out.W = to_matrix(weight_rows(X, free_index, bone_of, solved, options, s), num_bones);
  s.seconds = since(t0);
  if (summary) *summary = s;
  return out;
}

}  // namespace hand::skin
