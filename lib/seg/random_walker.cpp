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

double edge_weight(const WalkerProblem& P, std::size_t v, std::size_t u, double inv_h2) {
  const double g = P.intensity[v] - P.intensity[u];
  return std::max(kMinWeight, std::exp(-P.beta * g * g)) * inv_h2;
}

constexpr std::size_t kNoVoxel = static_cast<std::size_t>(-1);

// Visits every free voxel (its row in the system) and its six neighbour slots, in raster
// order: edge(row, slot, u, w) with u the neighbour and w the edge weight, or u = kNoVoxel and
// w = 0 when the slot lies beyond the box or outside the domain (no edge: Neumann boundary).
template <class Edge>
void for_each_edge(const WalkerProblem& P, const std::vector<int>& unknown, const double inv_h2[3], Edge&& edge) {
  const int nx = P.dims.x(), ny = P.dims.y(), nz = P.dims.z();
  const std::ptrdiff_t stride[3] = {1, nx, static_cast<std::ptrdiff_t>(nx) * ny};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = static_cast<std::size_t>(i) + nx * (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k);
        const int row = unknown[v];
        if (row < 0) continue;
        const int c[3] = {i, j, k}, lim[3] = {nx, ny, nz};
        int slot = 0;
        for (int a = 0; a < 3; ++a)
          for (int d : {-1, 1}) {
            const bool inside = c[a] + d >= 0 && c[a] + d < lim[a];
            const std::size_t u = inside ? v + d * stride[a] : kNoVoxel;
            if (u == kNoVoxel || P.seeds[u] < 0)
              edge(row, slot++, kNoVoxel, 0.0);
            else
              edge(row, slot++, u, edge_weight(P, v, u, inv_h2[a]));
          }
      }
}

// The system L_U x = b in ELLPACK form over the free voxels only (numbered in raster order, so
// neighbours stay close in memory): per free voxel its 6 neighbours' free indices (a neighbour
// that is seeded, outside the domain or beyond the box points at a slot past the end that
// holds 0) and edge weights, and the inverse diagonal. No assembly, no row pointers, and in
// floats (T = float) half the memory traffic of a double CSR matrix-vector product, which is
// what CG's time is; dot products accumulate in double. Float CG reaches relative residuals
// down to about 1e-6; tighter tolerances use T = double.
template <typename T>
class StencilSystem {
 public:
  StencilSystem(const WalkerProblem& P, const std::vector<int>& unknown, int nu, const double inv_h2[3])
      : nu_(nu), nb_(static_cast<std::size_t>(nu) * 6), w_(static_cast<std::size_t>(nu) * 6, T(0)),
        diag_inv_(static_cast<std::size_t>(nu) + 1, T(0)) {
    std::vector<double> diag(static_cast<std::size_t>(nu), 0.0);
    const int systems = P.classes - 1;
    std::vector<double> seeded(static_cast<std::size_t>(nu) * systems, 0.0);
    for_each_edge(P, unknown, inv_h2, [&](int row, int slot, std::size_t u, double w) {
      const std::size_t q = static_cast<std::size_t>(row) * 6 + slot;
      diag[row] += w;
      const bool free = u != kNoVoxel && unknown[u] >= 0;
      nb_[q] = free ? unknown[u] : nu;
      w_[q] = free ? static_cast<T>(w) : T(0);
      if (u != kNoVoxel && !free && P.seeds[u] - 1 < systems) seeded[static_cast<std::size_t>(row) * systems + P.seeds[u] - 1] += w;
    });
    for (int i = 0; i < nu; ++i) {
      diag_inv_[i] = static_cast<T>(1 / diag[i]);
      diag_[i] = static_cast<T>(diag[i]);
    }
    rhs_.assign(systems, padded());
    for (int i = 0; i < nu; ++i)
      for (int c = 0; c < systems; ++c) rhs_[c][i] = static_cast<T>(seeded[static_cast<std::size_t>(i) * systems + c]);
  }

  std::vector<T> padded() const { return std::vector<T>(static_cast<std::size_t>(nu_) + 1, T(0)); }
  const std::vector<T>& diag_inv() const { return diag_inv_; }

  // b_i = sum of the weights from free voxel i to seeds of class c + 1 (c < classes - 1).
  const std::vector<T>& rhs(int c) const { return rhs_[c]; }

  // y = L_U x (x[nu] must be 0).
  void apply(const std::vector<T>& x, std::vector<T>& y) const {
    const T* X = x.data();
    const int* nb = nb_.data();
    const T* w = w_.data();
    for (int i = 0; i < nu_; ++i, nb += 6, w += 6)
      y[i] = diag_[i] * X[i] - (w[0] * X[nb[0]] + w[1] * X[nb[1]] + w[2] * X[nb[2]] + w[3] * X[nb[3]] +
                                w[4] * X[nb[4]] + w[5] * X[nb[5]]);
    y[nu_] = T(0);
  }

 private:
  int nu_;
  std::vector<int> nb_;
  std::vector<T> w_, diag_inv_;
  std::vector<std::vector<T>> rhs_;
  std::vector<T> diag_ = std::vector<T>(static_cast<std::size_t>(nu_) + 1, T(0));
};

template <typename T>
double dot(const std::vector<T>& a, const std::vector<T>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += static_cast<double>(a[i]) * b[i];
  return s;
}

// Preconditioned CG on L_U x = b from x (in place); returns iterations, sets the relative
// residual |b - L x| / |b| (Eigen's definition, so tolerances mean the same as before).
template <typename T>
int stencil_cg(const StencilSystem<T>& L, const std::vector<T>& b, std::vector<T>& x,
               double tolerance, int max_iterations, double& residual) {
  const double bnorm2 = dot(b, b);
  if (bnorm2 == 0) {
    std::fill(x.begin(), x.end(), T(0));
    residual = 0;
    return 0;
  }
  const std::vector<T>& Minv = L.diag_inv();
  std::vector<T> r = L.padded(), z = L.padded(), p = L.padded(), q = L.padded();
  L.apply(x, q);
  for (std::size_t i = 0; i < r.size(); ++i) r[i] = b[i] - q[i];
  double rr = dot(r, r);
  const double threshold = tolerance * tolerance * bnorm2;
  if (rr <= threshold) {
    residual = std::sqrt(rr / bnorm2);
    return 0;
  }
  for (std::size_t i = 0; i < z.size(); ++i) z[i] = Minv[i] * r[i];
  p = z;
  double rz = dot(r, z);
  int it = 0;
  while (it < max_iterations) {
    L.apply(p, q);
    const double alpha = rz / dot(p, q);
    const T a = static_cast<T>(alpha);
    for (std::size_t i = 0; i < x.size(); ++i) {
      x[i] += a * p[i];
      r[i] -= a * q[i];
    }
    ++it;
    rr = dot(r, r);
    if (rr <= threshold) break;
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = Minv[i] * r[i];
    const double rz_new = dot(r, z);
    const T beta = static_cast<T>(rz_new / rz);
    rz = rz_new;
    for (std::size_t i = 0; i < p.size(); ++i) p[i] = z[i] + beta * p[i];
  }
  residual = std::sqrt(rr / bnorm2);
  return it;
}

// Every system of the problem by stencil_cg, written into X (#unknowns by systems).
template <typename T>
void solve_stencil(const WalkerProblem& P, const WalkerOptions& o, const std::vector<int>& unknown, int nu,
                   const double inv_h2[3], int systems, Eigen::MatrixXd& X, WalkerResult& R) {
  const int K = P.classes;
  const StencilSystem<T> L(P, unknown, nu, inv_h2);
  const std::size_t n = unknown.size();
  std::vector<T> x;
  for (int s = 0; s < systems; ++s) {
    const std::vector<T>& b = L.rhs(s);
    x = L.padded();
    for (std::size_t v = 0; v < n; ++v)
      if (unknown[v] >= 0) x[unknown[v]] = o.initial.empty() ? T(1) / T(K) : static_cast<T>(o.initial[v * K + s]);
    double residual = 0;
    R.iterations += stencil_cg(L, b, x, o.tolerance, o.max_iterations, residual);
    R.residual = std::max(R.residual, residual);
    if (residual > o.tolerance) R.converged = false;
    for (int i = 0; i < nu; ++i) X(i, s) = x[i];
  }
}

}  // namespace

namespace {

// The problem on 2x2x2 blocks: a block is outside when none of its voxels is in the domain,
// else its intensity is the mean over its domain voxels and it is a seed of the class most of
// its seeded voxels have (free when it has none). Its solution, copied to every voxel of each
// block, is a start from which fine CG has mostly high-frequency error left to remove.
std::vector<float> coarse_start(const WalkerProblem& P, const WalkerOptions& o) {
  const int K = P.classes;
  const Eigen::Vector3i d = P.dims, c((d.array() + 1) / 2);
  const std::size_t nc = static_cast<std::size_t>(c.x()) * c.y() * c.z();
  std::vector<float> g(nc, 0.f);
  std::vector<int> seeds(nc, -1), count(nc, 0);
  std::vector<int> votes(nc * (K + 1), 0);
  auto block = [&](int i, int j, int k) {
    return static_cast<std::size_t>(i / 2) + c.x() * (static_cast<std::size_t>(j / 2) + static_cast<std::size_t>(c.y()) * (k / 2));
  };
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        const std::size_t v = static_cast<std::size_t>(i) + d.x() * (static_cast<std::size_t>(j) + static_cast<std::size_t>(d.y()) * k);
        if (P.seeds[v] < 0) continue;
        const std::size_t b = block(i, j, k);
        g[b] += P.intensity[v];
        ++count[b];
        ++votes[b * (K + 1) + P.seeds[v]];
      }
  for (std::size_t b = 0; b < nc; ++b) {
    if (count[b] == 0) continue;
    g[b] /= static_cast<float>(count[b]);
    int best = 0;
    for (int l = 1; l <= K; ++l)
      if (votes[b * (K + 1) + l] > (best ? votes[b * (K + 1) + best] : 0)) best = l;
    seeds[b] = best;
  }
  WalkerProblem C = P;
  C.dims = c;
  C.spacing = 2 * P.spacing;
  C.intensity = g.data();
  C.seeds = seeds.data();
  WalkerOptions co = o;
  co.initial.clear();
  const WalkerResult r = solve_random_walker(C, co);
  std::vector<float> start(static_cast<std::size_t>(d.prod()) * K);
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        const std::size_t v = static_cast<std::size_t>(i) + d.x() * (static_cast<std::size_t>(j) + static_cast<std::size_t>(d.y()) * k);
        const std::size_t b = block(i, j, k);
        for (int l = 0; l < K; ++l) start[v * K + l] = r.probability[b * K + l];
      }
  return start;
}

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
  Eigen::MatrixXd X(nu, systems);
  if (o.solver == Solver::Cholmod) {
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(static_cast<std::size_t>(nu) * 7);
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(nu, systems);
    std::vector<double> diag(static_cast<std::size_t>(nu), 0.0);
    for_each_edge(P, unknown, inv_h2, [&](int row, int, std::size_t u, double w) {
      if (u == kNoVoxel) return;
      diag[row] += w;
      if (unknown[u] >= 0) {
        trip.emplace_back(row, unknown[u], -w);
      } else {
        const int s = P.seeds[u] - 1;
        if (s < systems) B(row, s) += w;
      }
    });
    for (int i = 0; i < nu; ++i) trip.emplace_back(i, i, diag[i]);
    Eigen::SparseMatrix<double> L(nu, nu);
    L.setFromTriplets(trip.begin(), trip.end());
    trip.clear();
    trip.shrink_to_fit();
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> chol;
    chol.compute(L);
    if (chol.info() != Eigen::Success) throw Error("random walker: CHOLMOD factorisation failed");
    X = chol.solve(B);
    if (chol.info() != Eigen::Success) throw Error("random walker: CHOLMOD solve failed");
  } else {
    // Jacobi (diagonal) preconditioning: measured on the phantom's bones, incomplete Cholesky
    // saved few iterations (mc3: 172 against 163) at four times the cost of each, plus its
    // factorisation: the diagonal one is 4-5 times faster for the same labels. Matrix-free
    // (StencilSystem): no assembly, and a third of an assembled matrix's memory traffic.
    if (!o.initial.empty() && o.initial.size() != n * K) throw Error("random walker: warm start of the wrong size");
    WalkerOptions warm;
    const bool nested = o.initial.empty() && o.coarse_start_unknowns > 0 && nu >= o.coarse_start_unknowns &&
                        P.dims.minCoeff() >= 4;
    if (nested) {
      warm = o;
      warm.initial = coarse_start(P, o);
    }
    const WalkerOptions& use = nested ? warm : o;
    if (o.tolerance < 1e-5)
      solve_stencil<double>(P, use, unknown, nu, inv_h2, systems, X, R);
    else
      solve_stencil<float>(P, use, unknown, nu, inv_h2, systems, X, R);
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
