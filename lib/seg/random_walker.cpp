#include "hand/seg/random_walker.h"

#include <Eigen/CholmodSupport>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "hand/core/error.h"

namespace hand::seg {

Solver parse_solver(const std::string& name) {
  if (name == "cholmod") return Solver::Cholmod;
  if (name == "cg") return Solver::ConjugateGradient;
  throw Error("--solver", "unknown solver '" + name + "' (cholmod or cg)");
}

const char* solver_name(Solver s) { return s == Solver::Cholmod ? "cholmod" : "cg"; }

namespace {
// Below this an edge is as good as cut; the floor keeps every box connected, so that L_U is
// positive definite whenever the box holds a seed.
constexpr double kMinWeight = 1e-6;
}  // namespace

WalkerResult solve_random_walker(const WalkerProblem& P, const WalkerOptions& o) {
  auto t0 = std::chrono::steady_clock::now();
  const int nx = P.dims.x(), ny = P.dims.y(), nz = P.dims.z();
  const std::size_t n = static_cast<std::size_t>(nx) * ny * nz;
  if (n == 0 || !P.intensity || !P.seeds) throw Error("random walker: empty problem");
  if (P.classes < 2) throw Error("random walker: needs at least two classes");
  const int K = P.classes;

  std::vector<int> unknown(n, -1);
  int nu = 0, seeded = 0;
  for (std::size_t v = 0; v < n; ++v) {
    int s = P.seeds[v];
    if (s < -1 || s > K) throw Error("random walker: seed class " + std::to_string(s) + " out of range");
    if (s == 0)
      unknown[v] = nu++;
    else if (s > 0)
      ++seeded;
  }
  if (seeded == 0) throw Error("random walker: no seeds in the region");

  WalkerResult R;
  R.unknowns = nu;
  R.probability.assign(n * K, 0.f);
  for (std::size_t v = 0; v < n; ++v)
    if (P.seeds[v] > 0) R.probability[v * K + (P.seeds[v] - 1)] = 1.f;
  if (nu == 0) return R;

  // Systems for classes 0..K-2; the last class takes what is left (probabilities sum to 1).
  const int systems = K - 1;
  const double inv_h2[3] = {1 / (P.spacing.x() * P.spacing.x()), 1 / (P.spacing.y() * P.spacing.y()),
                            1 / (P.spacing.z() * P.spacing.z())};
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(static_cast<std::size_t>(nu) * 7);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(nu, systems);
  const std::ptrdiff_t stride[3] = {1, nx, static_cast<std::ptrdiff_t>(nx) * ny};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = static_cast<std::size_t>(i) + nx * (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k);
        const int row = unknown[v];
        if (row < 0) continue;
        double diag = 0;
        const int c[3] = {i, j, k}, lim[3] = {nx, ny, nz};
        for (int a = 0; a < 3; ++a)
          for (int d : {-1, 1}) {
            if (c[a] + d < 0 || c[a] + d >= lim[a]) continue;
            const std::size_t u = v + d * stride[a];
            if (P.seeds[u] < 0) continue;  // outside the domain: no edge (Neumann boundary)
            double g = P.intensity[v] - P.intensity[u];
            double w = std::max(kMinWeight, std::exp(-P.beta * g * g)) * inv_h2[a];
            diag += w;
            if (unknown[u] >= 0) {
              trip.emplace_back(row, unknown[u], -w);
            } else {
              int s = P.seeds[u] - 1;
              if (s < systems) B(row, s) += w;
            }
          }
        trip.emplace_back(row, row, diag);
      }
  Eigen::SparseMatrix<double> L(nu, nu);
  L.setFromTriplets(trip.begin(), trip.end());
  trip.clear();
  trip.shrink_to_fit();

  Eigen::MatrixXd X(nu, systems);
  if (o.solver == Solver::Cholmod) {
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> chol;
    chol.compute(L);
    if (chol.info() != Eigen::Success) throw Error("random walker: CHOLMOD factorisation failed");
    X = chol.solve(B);
    if (chol.info() != Eigen::Success) throw Error("random walker: CHOLMOD solve failed");
  } else {
    // Jacobi (diagonal) preconditioning: measured on the phantom's bones, incomplete Cholesky
    // saved few iterations (mc3: 172 against 163) at four times the cost of each, plus its
    // factorisation: the diagonal one is 4-5 times faster for the same labels.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                             Eigen::DiagonalPreconditioner<double>>
        cg;
    cg.setTolerance(o.tolerance);
    cg.setMaxIterations(o.max_iterations);
    cg.compute(L);
    if (cg.info() != Eigen::Success) throw Error("random walker: preconditioner failed");
    for (int s = 0; s < systems; ++s) {
      Eigen::VectorXd x0 = Eigen::VectorXd::Constant(nu, 1.0 / K);
      if (!o.initial.empty()) {
        if (o.initial.size() != n * K) throw Error("random walker: warm start of the wrong size");
        for (std::size_t v = 0; v < n; ++v)
          if (unknown[v] >= 0) x0[unknown[v]] = o.initial[v * K + s];
      }
      X.col(s) = cg.solveWithGuess(B.col(s), x0);
      R.iterations += static_cast<int>(cg.iterations());
      R.residual = std::max(R.residual, cg.error());
      if (cg.info() != Eigen::Success) R.converged = false;
    }
  }
  for (std::size_t v = 0; v < n; ++v) {
    int row = unknown[v];
    if (row < 0) continue;
    double rest = 1;
    for (int s = 0; s < systems; ++s) {
      double x = std::clamp(X(row, s), 0.0, 1.0);
      R.probability[v * K + s] = static_cast<float>(x);
      rest -= x;
    }
    R.probability[v * K + systems] = static_cast<float>(std::clamp(rest, 0.0, 1.0));
  }
  R.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return R;
}

}  // namespace hand::seg
