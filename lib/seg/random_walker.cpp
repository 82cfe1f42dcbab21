#include "hand/seg/random_walker.h"

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCholesky>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <memory>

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

// Coarse levels' ELLPACK width: their rows have 6.3 entries on average, up to some 60. Measured
// (27 phantom bones): all-CSR coarse levels took 0.50 of Jacobi-CG's time, 8 slots plus CSR for
// the rest 0.43 (no branch on each row's length in the inner loop).
constexpr int kCoarseWidth = 8;

// Visits every free voxel (its row in the system) and its six neighbour slots, in raster
// order: edge(row, slot, u, w) with u the neighbour and w the edge weight, or u = kNoVoxel and
// w = 0 when the slot lies beyond the box or outside the domain (no edge: Neumann boundary).
// An edge between two free voxels is weighed once: its far end reads it back from `ahead`,
// where the near end's +a slot left it (the exp is a third of building the system).
template <class Edge>
void for_each_edge(const WalkerProblem& P, const std::vector<int>& unknown, const double inv_h2[3], Edge&& edge) {
  const int nx = P.dims.x(), ny = P.dims.y(), nz = P.dims.z();
  const std::ptrdiff_t stride[3] = {1, nx, static_cast<std::ptrdiff_t>(nx) * ny};
  std::vector<double> ahead_y(nx), ahead_z(static_cast<std::size_t>(nx) * ny);
  double ahead_x = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = static_cast<std::size_t>(i) + nx * (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k);
        const int row = unknown[v];
        if (row < 0) continue;
        const int c[3] = {i, j, k}, lim[3] = {nx, ny, nz};
        double* ahead[3] = {&ahead_x, &ahead_y[i], &ahead_z[i + static_cast<std::size_t>(nx) * j]};
        int slot = 0;
        for (int a = 0; a < 3; ++a)
          for (int d : {-1, 1}) {
            const bool inside = c[a] + d >= 0 && c[a] + d < lim[a];
            const std::size_t u = inside ? v + d * stride[a] : kNoVoxel;
            if (u == kNoVoxel || P.seeds[u] < 0) {
              edge(row, slot++, kNoVoxel, 0.0);
              continue;
            }
            const bool both_free = unknown[u] >= 0;
            const double w = d < 0 && both_free ? *ahead[a] : edge_weight(P, v, u, inv_h2[a]);
            if (d > 0 && both_free) *ahead[a] = w;
            edge(row, slot++, u, w);
          }
      }
}

// One level of the system L_U x = b over its free voxels only (numbered so that neighbours
// stay close in memory): per row its neighbour rows and their edge weights in ELLPACK form (an
// empty slot points at a row past the end that holds 0), the diagonal, and the row's cell in
// the level's box (for coarsening). No assembly, no row pointers. The fine level has 6 slots
// (slot s: axis s / 2, direction s % 2); coarse levels, whose rows have from 1 to some 60
// neighbours, kCoarseWidth slots and the rest of a longer row in CSR (`more_*`). In floats
// (T = float) half the memory traffic of double, which is what CG's time is; dot products
// accumulate in double. Float CG reaches relative residuals down to about 1e-6; tighter
// tolerances use T = double.
template <typename T>
struct Stencil {
  int nu = 0;
  int red = 0;            // > 0: rows [0, red) and [red, nu) each have no edges within themselves
  Eigen::Vector3i dims;   // the level's box
  int width = 6;          // ELLPACK slots per row: 6 on the fine level, kCoarseWidth on coarse ones
  std::vector<int> nb;    // width per row
  std::vector<T> w;
  std::vector<int> more_start, more_nb;  // coarse levels: a row's entries beyond `width` (CSR)
  std::vector<T> more_w;
  std::vector<T> diag, diag_inv;
  std::vector<double> dirichlet;  // per row: its weight to seeds (the diagonal's part beyond its rows)
  std::vector<std::array<int, 3>> cell;  // per row: its cell (i, j, k) in the level's box

  std::vector<T> padded() const { return std::vector<T>(static_cast<std::size_t>(nu) + 1, T(0)); }

  // entry(j, w_ij) for each of row i's slots (empty ones: j = nu, w = 0)
  template <class Entry>
  void for_each_entry(int i, Entry&& entry) const {
    const std::size_t q = static_cast<std::size_t>(i) * width;
    for (int k = 0; k < width; ++k) entry(nb[q + k], w[q + k]);
    if (!more_start.empty())
      for (int k = more_start[i]; k < more_start[i + 1]; ++k) entry(more_nb[k], more_w[k]);
  }

  // sum_j w_ij x_j over row i's neighbours: width 6 (the fine level), or coarse
  T offdiag6(int i, const T* X) const {
    const int* n = nb.data() + static_cast<std::size_t>(i) * 6;
    const T* c = w.data() + static_cast<std::size_t>(i) * 6;
    return c[0] * X[n[0]] + c[1] * X[n[1]] + c[2] * X[n[2]] + c[3] * X[n[3]] + c[4] * X[n[4]] + c[5] * X[n[5]];
  }
  T offdiag_coarse(int i, const T* X) const {
    static_assert(kCoarseWidth == 8, "unrolled for 8");
    const int* n = nb.data() + static_cast<std::size_t>(i) * 8;
    const T* c = w.data() + static_cast<std::size_t>(i) * 8;
    T s = (c[0] * X[n[0]] + c[1] * X[n[1]] + c[2] * X[n[2]] + c[3] * X[n[3]]) +
          (c[4] * X[n[4]] + c[5] * X[n[5]] + c[6] * X[n[6]] + c[7] * X[n[7]]);
    for (int k = more_start[i]; k < more_start[i + 1]; ++k) s += more_w[k] * X[more_nb[k]];
    return s;
  }

  // y = L x (x[nu] must be 0).
  void apply(const std::vector<T>& x, std::vector<T>& y) const {
    const T* X = x.data();
    if (width == 6)
      for (int i = 0; i < nu; ++i) y[i] = diag[i] * X[i] - offdiag6(i, X);
    else
      for (int i = 0; i < nu; ++i) y[i] = diag[i] * X[i] - offdiag_coarse(i, X);
    y[nu] = T(0);
  }

  // One Gauss-Seidel sweep on L z = r in place, forward or in exactly the reverse order (so
  // that a forward-backward pair is symmetric). A two-coloured level goes in row order: red
  // rows, then black. Others visit their rows as four interleaved runs (row s of each quarter in
  // turn), so that consecutive updates do not wait for each other through a neighbour.
  void gauss_seidel(const std::vector<T>& r, std::vector<T>& z, bool forward) const {
    if (width == 6)
      sweep(r, z, forward, [this](int i, const T* X) { return offdiag6(i, X); });
    else
      sweep(r, z, forward, [this](int i, const T* X) { return offdiag_coarse(i, X); });
  }

  template <class Offdiag>
  void sweep(const std::vector<T>& r, std::vector<T>& z, bool forward, Offdiag&& off) const {
    T* Z = z.data();
    auto row = [&](int i) { Z[i] = diag_inv[i] * (r[i] + off(i, Z)); };
    if (red > 0) {
      if (forward)
        for (int i = 0; i < nu; ++i) row(i);
      else
        for (int i = nu - 1; i >= 0; --i) row(i);
      return;
    }
    const int q = nu / 4;
    if (forward) {
      for (int s = 0; s < q; ++s) {
        row(s);
        row(s + q);
        row(s + 2 * q);
        row(s + 3 * q);
      }
      for (int i = 4 * q; i < nu; ++i) row(i);
    } else {
      for (int i = nu - 1; i >= 4 * q; --i) row(i);
      for (int s = q - 1; s >= 0; --s) {
        row(s + 3 * q);
        row(s + 2 * q);
        row(s + q);
        row(s);
      }
    }
  }

  void finish() {
    diag_inv.assign(static_cast<std::size_t>(nu) + 1, T(0));
    for (int i = 0; i < nu; ++i) diag_inv[i] = diag[i] > T(0) ? T(1) / diag[i] : T(0);  // 0: a voxel with no edges
  }
};

// The fine level, and per class c < classes - 1 its right-hand side: b_i = the weights from
// free voxel i to seeds of class c + 1.
template <typename T>
Stencil<T> fine_stencil(const WalkerProblem& P, const std::vector<int>& unknown, int nu, const double inv_h2[3],
                        std::vector<std::vector<T>>& rhs) {
  Stencil<T> L;
  L.nu = nu;
  L.dims = P.dims;
  L.nb.assign(static_cast<std::size_t>(nu) * 6, nu);
  L.w.assign(static_cast<std::size_t>(nu) * 6, T(0));
  L.dirichlet.assign(nu, 0.0);
  L.cell.resize(nu);
  std::vector<double> diag(nu, 0.0);
  const int systems = P.classes - 1;
  std::vector<double> seeded(static_cast<std::size_t>(nu) * systems, 0.0);
  for_each_edge(P, unknown, inv_h2, [&](int row, int slot, std::size_t u, double w) {
    const std::size_t q = static_cast<std::size_t>(row) * 6 + slot;
    diag[row] += w;
    if (u == kNoVoxel) return;
    if (unknown[u] >= 0) {
      L.nb[q] = unknown[u];
      L.w[q] = static_cast<T>(w);
      return;
    }
    L.dirichlet[row] += w;
    if (P.seeds[u] - 1 < systems) seeded[static_cast<std::size_t>(row) * systems + P.seeds[u] - 1] += w;
  });
  for (int k = 0, v = 0; k < P.dims.z(); ++k)
    for (int j = 0; j < P.dims.y(); ++j)
      for (int i = 0; i < P.dims.x(); ++i, ++v)
        if (unknown[v] >= 0) L.cell[unknown[v]] = {i, j, k};
  L.diag.assign(static_cast<std::size_t>(nu) + 1, T(0));
  for (int i = 0; i < nu; ++i) L.diag[i] = static_cast<T>(diag[i]);
  L.finish();
  rhs.assign(systems, L.padded());
  for (int i = 0; i < nu; ++i)
    for (int c = 0; c < systems; ++c) rhs[c][i] = static_cast<T>(seeded[static_cast<std::size_t>(i) * systems + c]);
  return L;
}

// The Galerkin coarse level A_c = P^T A P of an aggregation (P: piecewise constant on each
// aggregate): an edge between two aggregates is the sum of the fine edges between them, so the
// coarse operator is again a weighted graph Laplacian plus the seeds' weights on its diagonal.
// Aggregates: the rows of each 2x2x2 block of cells, split into the components that its strong
// edges join (w_ij >= strength * the larger of the two rows' largest weights), so that no
// aggregate straddles an intensity edge, which a coarse constant cannot represent.
// agg: fine row -> coarse row.
template <typename T>
Stencil<T> coarsen(const Stencil<T>& F, double strength, std::vector<int>& agg) {
  const Eigen::Vector3i c((F.dims.array() + 1) / 2);
  std::vector<int> block(F.nu);
  for (int r = 0; r < F.nu; ++r) {
    const std::array<int, 3>& v = F.cell[r];
    block[r] = static_cast<int>(v[0] / 2 + c.x() * (static_cast<std::size_t>(v[1] / 2) + static_cast<std::size_t>(c.y()) * (v[2] / 2)));
  }
  std::vector<T> strongest(F.nu, T(0));
  for (int r = 0; r < F.nu; ++r)
    F.for_each_entry(r, [&](int, T w) { strongest[r] = std::max(strongest[r], w); });
  // Union-find within each block over its strong edges.
  std::vector<int> parent(F.nu);
  for (int r = 0; r < F.nu; ++r) parent[r] = r;
  auto find = [&](int r) {
    while (parent[r] != r) r = parent[r] = parent[parent[r]];
    return r;
  };
  for (int r = 0; r < F.nu; ++r)
    F.for_each_entry(r, [&](int u, T w) {
      if (u >= F.nu || u < r || block[u] != block[r]) return;
      if (w < strength * std::max(strongest[r], strongest[u])) return;
      const int a = find(r), b = find(u);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    });
  // Coarse rows in the order their first fine row comes, which keeps the fine rows' locality.
  Stencil<T> C;
  C.dims = c;
  agg.assign(F.nu, -1);
  C.cell.reserve(F.nu / 4 + 1);
  for (int r = 0; r < F.nu; ++r) {
    const int root = find(r);
    if (agg[root] < 0) {
      agg[root] = C.nu++;
      const std::array<int, 3>& v = F.cell[r];
      C.cell.push_back({v[0] / 2, v[1] / 2, v[2] / 2});
    }
    agg[r] = agg[root];
  }
  // Fine rows grouped by coarse row (counting sort).
  std::vector<int> first(C.nu + 1, 0), members(F.nu);
  for (int r = 0; r < F.nu; ++r) ++first[agg[r] + 1];
  for (int I = 0; I < C.nu; ++I) first[I + 1] += first[I];
  {
    std::vector<int> fill(first.begin(), first.end() - 1);
    for (int r = 0; r < F.nu; ++r) members[fill[agg[r]]++] = r;
  }
  // Coarse rows' neighbour lists: merge the fine edges leaving each aggregate.
  std::vector<int> slot_of(C.nu, -1), adj_j, adj_start(1, 0);
  std::vector<double> adj_w;
  adj_j.reserve(static_cast<std::size_t>(C.nu) * 8);
  adj_w.reserve(static_cast<std::size_t>(C.nu) * 8);
  C.dirichlet.assign(C.nu, 0.0);
  for (int I = 0; I < C.nu; ++I) {
    const int at = adj_start.back();
    for (int e = first[I]; e < first[I + 1]; ++e) {
      const int r = members[e];
      C.dirichlet[I] += F.dirichlet[r];
      F.for_each_entry(r, [&](int u, T w) {
        if (u >= F.nu) return;
        const int J = agg[u];
        if (J == I) return;
        if (slot_of[J] < 0) {
          slot_of[J] = static_cast<int>(adj_j.size());
          adj_j.push_back(J);
          adj_w.push_back(0.0);
        }
        adj_w[slot_of[J]] += w;
      });
    }
    for (std::size_t k = at; k < adj_j.size(); ++k) slot_of[adj_j[k]] = -1;
    adj_start.push_back(static_cast<int>(adj_j.size()));
  }
  // ELLPACK of kCoarseWidth slots, the rest of the longer rows in CSR.
  const int W = kCoarseWidth;
  C.width = W;
  C.nb.assign(static_cast<std::size_t>(C.nu) * W, C.nu);
  C.w.assign(static_cast<std::size_t>(C.nu) * W, T(0));
  C.more_start.assign(static_cast<std::size_t>(C.nu) + 1, 0);
  C.diag.assign(static_cast<std::size_t>(C.nu) + 1, T(0));
  for (int I = 0; I < C.nu; ++I) {
    double dg = C.dirichlet[I];
    for (int k = adj_start[I], m = 0; k < adj_start[I + 1]; ++k, ++m) {
      if (m < W) {
        C.nb[static_cast<std::size_t>(I) * W + m] = adj_j[k];
        C.w[static_cast<std::size_t>(I) * W + m] = static_cast<T>(adj_w[k]);
      } else {
        C.more_nb.push_back(adj_j[k]);
        C.more_w.push_back(static_cast<T>(adj_w[k]));
      }
      dg += adj_w[k];
    }
    C.more_start[I + 1] = static_cast<int>(C.more_nb.size());
    C.diag[I] = static_cast<T>(dg);
  }
  C.finish();
  return C;
}

// A level whose coarsening keeps more than this share of its rows ends the hierarchy: its rows
// are the ones without strong edges inside their block (weakly coupled to everything), which
// coarsening by strength cannot reduce and which a direct solve handles best. Measured on the
// 27 bones of the 0.5 mm phantom (scripts/bench.sh, skimage case): 0.4 and 0.6 were 10% slower
// than 0.5; coarsening on regardless (by plain blocks, or by the looser rule) cost 1.5 times the
// CG iterations.
constexpr double kStalledCoarsening = 0.5;

// Strong edges: w_ij >= kStrength * the larger of the two rows' largest weights. Measured as
// above (CG iterations over the 27 bones, with the nested start then in use): 0.25, 275; 0.1,
// 359; 0.5, 220 but 1.5 times the time (slow coarsening); plain 2x2x2 blocks (0), 1251; the
// smaller of the two largest weights instead (at 0.25), 501.
constexpr double kStrength = 0.25;

// Symmetric V-cycle of the aggregation hierarchy as CG's preconditioner z = M^{-1} r: one
// forward Gauss-Seidel sweep, the coarse correction, one backward sweep (so M is symmetric
// positive definite), down to a level solved by sparse Cholesky. Measured against the
// alternatives: two sweeps each way cut the iterations by a third at more than their cost; a
// W-cycle (two coarse corrections) left the iterations unchanged; over-correcting (1.3 to 1.8
// times the coarse correction) raised them; symmetric Gauss-Seidel sweeps instead of the direct
// solve at the coarsest level, 1.3-1.5 times the iterations.
template <typename T>
class Multigrid {
 public:
  Multigrid(const Stencil<T>& fine, int coarsest) : fine_(fine) {
    levels_.reserve(32);  // f points into it (a level at most halves: 2^32 rows)
    const Stencil<T>* f = &fine_;
    while (f->nu > coarsest && f->dims.maxCoeff() > 1 && levels_.size() < 32) {
      levels_.emplace_back();
      Level& l = levels_.back();
      l.A = coarsen(*f, kStrength, l.agg);
      const bool stalled = l.A.nu > kStalledCoarsening * f->nu;
      f = &l.A;
      if (stalled) break;
    }
    const Stencil<T>& c = *f;
    std::vector<Eigen::Triplet<double>> trip;
    double largest = 0;
    for (int i = 0; i < c.nu; ++i) {
      // The diagonal from the same rounded weights as the off-diagonals, in double: rows of a
      // part without seeds then sum to 0 to round-off, which the pivots below show.
      double dg = c.dirichlet.empty() ? static_cast<double>(c.diag[i]) : c.dirichlet[i];
      c.for_each_entry(i, [&](int j, T w) {
        if (j >= c.nu) return;
        trip.emplace_back(i, j, -static_cast<double>(w));
        if (!c.dirichlet.empty()) dg += w;
      });
      trip.emplace_back(i, i, dg);
      largest = std::max(largest, dg);
    }
    Eigen::SparseMatrix<double> D(c.nu, c.nu);
    D.setFromTriplets(trip.begin(), trip.end());
    coarse_.compute(D);
    // A part of the domain without seeds makes L_U singular (its block has zero right-hand
    // side, and CG leaves it at its start); so is its coarsest block, whose inverse would blow
    // up round-off there. Such problems take the Jacobi preconditioner (usable() false).
    usable_ = coarse_.info() == Eigen::Success;
    if (usable_) {
      const Eigen::VectorXd pivots = coarse_.matrixL().nestedExpression().diagonal();
      usable_ = pivots.size() == 0 || pivots.array().square().minCoeff() > 1e-10 * largest;
    }
    rhs_.resize(levels_.size() + 1);
    cor_.resize(levels_.size() + 1);
    for (std::size_t l = 1; l <= levels_.size(); ++l) {
      rhs_[l] = level(l).padded();
      cor_[l] = level(l).padded();
    }
  }

  bool usable() const { return usable_; }

  void precondition(const std::vector<T>& r, std::vector<T>& z) { cycle(0, r, z); }

 private:
  struct Level {
    Stencil<T> A;
    std::vector<int> agg;  // the finer level's row -> this level's row
  };
  const Stencil<T>& level(std::size_t l) const { return l == 0 ? fine_ : levels_[l - 1].A; }

  void cycle(std::size_t l, const std::vector<T>& r, std::vector<T>& z) {
    const Stencil<T>& A = level(l);
    if (l == levels_.size()) {
      Eigen::VectorXd b(A.nu);
      for (int i = 0; i < A.nu; ++i) b[i] = r[i];
      const Eigen::VectorXd x = coarse_.solve(b);
      for (int i = 0; i < A.nu; ++i) z[i] = static_cast<T>(x[i]);
      z[A.nu] = T(0);
      return;
    }
    const std::vector<int>& agg = levels_[l].agg;
    std::vector<T>& rc = rhs_[l + 1];
    std::vector<T>& zc = cor_[l + 1];
    std::fill(rc.begin(), rc.end(), T(0));
    if (A.red > 0 && A.width == 6) {
      // Red-black from z = 0: the red rows need no neighbours, and the black rows' residuals
      // are 0 after their update, so only the red rows' residuals are restricted (summed over
      // each aggregate).
      for (int i = 0; i < A.red; ++i) z[i] = A.diag_inv[i] * r[i];
      for (int i = A.red; i < A.nu; ++i) z[i] = A.diag_inv[i] * (r[i] + A.offdiag6(i, z.data()));
      for (int i = 0; i < A.red; ++i) rc[agg[i]] += r[i] - (A.diag[i] * z[i] - A.offdiag6(i, z.data()));
      cycle(l + 1, rc, zc);
      // Backward: the black rows' update does not read their own values, so only the red rows
      // take the correction before it.
      for (int i = 0; i < A.red; ++i) z[i] += zc[agg[i]];
    } else {
      std::fill(z.begin(), z.end(), T(0));
      A.gauss_seidel(r, z, true);
      auto restrict_residual = [&](auto off) {
        for (int i = 0; i < A.nu; ++i) rc[agg[i]] += r[i] - (A.diag[i] * z[i] - off(i, z.data()));
      };
      if (A.width == 6)
        restrict_residual([&A](int i, const T* X) { return A.offdiag6(i, X); });
      else
        restrict_residual([&A](int i, const T* X) { return A.offdiag_coarse(i, X); });
      cycle(l + 1, rc, zc);
      for (int i = 0; i < A.nu; ++i) z[i] += zc[agg[i]];
    }
    A.gauss_seidel(r, z, false);
  }

  const Stencil<T>& fine_;
  std::vector<Level> levels_;
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> coarse_;
  bool usable_ = true;
  std::vector<std::vector<T>> rhs_, cor_;
};

// sum_{i < n} term(i) in double, in four interleaved partial sums: one sum is a chain of
// dependent additions, which made CG's dot products a third of its time.
template <class Term>
double sum(std::size_t n, Term&& term) {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    s0 += term(i);
    s1 += term(i + 1);
    s2 += term(i + 2);
    s3 += term(i + 3);
  }
  for (; i < n; ++i) s0 += term(i);
  return (s0 + s1) + (s2 + s3);
}

template <typename T>
double dot(const std::vector<T>& a, const std::vector<T>& b) {
  return sum(a.size(), [&](std::size_t i) { return static_cast<double>(a[i]) * b[i]; });
}

// Preconditioned CG on L x = b from x (in place), z = M^{-1} r by precondition(r, z); returns
// iterations, sets the relative residual |b - L x| / |b| (Eigen's definition, so tolerances
// mean the same as before).
template <typename T, class Precondition>
int stencil_cg(const Stencil<T>& L, const std::vector<T>& b, std::vector<T>& x, double tolerance,
               int max_iterations, Precondition&& precondition, double& residual) {
  const double bnorm2 = dot(b, b);
  if (bnorm2 == 0) {
    std::fill(x.begin(), x.end(), T(0));
    residual = 0;
    return 0;
  }
  const std::size_t n = x.size();
  std::vector<T> r = L.padded(), z = L.padded(), p = L.padded(), q = L.padded();
  L.apply(x, q);
  for (std::size_t i = 0; i < n; ++i) r[i] = b[i] - q[i];
  double rr = dot(r, r);
  const double threshold = tolerance * tolerance * bnorm2;
  if (rr <= threshold) {
    residual = std::sqrt(rr / bnorm2);
    return 0;
  }
  precondition(r, z);
  p = z;
  double rz = dot(r, z);
  int it = 0;
  while (it < max_iterations) {
    L.apply(p, q);
    const double alpha = rz / dot(p, q);
    const T a = static_cast<T>(alpha);
    rr = sum(n, [&](std::size_t i) {
      x[i] += a * p[i];
      r[i] -= a * q[i];
      return static_cast<double>(r[i]) * r[i];
    });
    ++it;
    if (rr <= threshold) break;
    precondition(r, z);
    const double rz_new = dot(r, z);
    const T beta = static_cast<T>(rz_new / rz);
    rz = rz_new;
    for (std::size_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
  }
  residual = std::sqrt(rr / bnorm2);
  return it;
}

// Every system of the problem by stencil_cg, written into X (#unknowns by systems).
template <typename T>
void solve_stencil(const WalkerProblem& P, const WalkerOptions& o, const std::vector<int>& unknown, int nu, int red,
                   const double inv_h2[3], int systems, Eigen::MatrixXd& X, WalkerResult& R) {
  const int K = P.classes;
  std::vector<std::vector<T>> rhs;
  Stencil<T> L = fine_stencil<T>(P, unknown, nu, inv_h2, rhs);
  L.red = red;
  std::unique_ptr<Multigrid<T>> mg;
  if (o.preconditioner == Preconditioner::Multigrid) {
    mg = std::make_unique<Multigrid<T>>(L, o.coarsest_unknowns);
    if (!mg->usable()) mg.reset();
  }
  auto jacobi = [&](const std::vector<T>& r, std::vector<T>& z) {
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = L.diag_inv[i] * r[i];
  };
  auto vcycle = [&](const std::vector<T>& r, std::vector<T>& z) { mg->precondition(r, z); };
  const std::size_t n = unknown.size();
  std::vector<T> x;
  for (int s = 0; s < systems; ++s) {
    x = L.padded();
    for (std::size_t v = 0; v < n; ++v)
      if (unknown[v] >= 0) x[unknown[v]] = o.initial.empty() ? T(1) / T(K) : static_cast<T>(o.initial[v * K + s]);
    double residual = 0;
    R.iterations += mg ? stencil_cg(L, rhs[s], x, o.tolerance, o.max_iterations, vcycle, residual)
                       : stencil_cg(L, rhs[s], x, o.tolerance, o.max_iterations, jacobi, residual);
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

  // Free voxels numbered red (i + j + k even) first, then black, each in raster order: a
  // 6-neighbour edge joins the two colours, so one Gauss-Seidel sweep in row order is a
  // red-black sweep, each half free of dependencies within itself.
  std::vector<int> unknown(n, -1);
  int nu = 0, red = 0, seeded = 0;
  for (std::size_t v = 0; v < n; ++v) {
    int s = P.seeds[v];
    if (s < -1 || s > K) throw Error("random walker: seed class " + std::to_string(s) + " out of range");
    nu += s == 0;
    seeded += s > 0;
  }
  if (seeded == 0) throw Error("random walker: no seeds in the region");
  for (int pass = 0, row = 0; pass < 2; ++pass) {
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = (j + k + pass) % 2; i < nx; i += 2) {
          const std::size_t v = static_cast<std::size_t>(i) + nx * (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k);
          if (P.seeds[v] == 0) unknown[v] = row++;
        }
    if (pass == 0) red = row;
  }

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
    // Preconditioners measured on the 27 bones of the 0.5 mm phantom (hand_bench_seg export,
    // one thread, tolerance 1e-4): Jacobi, 3790 CG iterations in all, 1.71 s; the aggregation
    // V-cycle (Multigrid), 335 iterations, 0.47 times Jacobi's time, the same labels up to a
    // handful of voxels per bone (Dice within 0.0003). Before it, incomplete Cholesky had saved
    // few iterations over Jacobi (mc3: 172 against 163) at four times the cost of each.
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
      solve_stencil<double>(P, use, unknown, nu, red, inv_h2, systems, X, R);
    else
      solve_stencil<float>(P, use, unknown, nu, red, inv_h2, systems, X, R);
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
