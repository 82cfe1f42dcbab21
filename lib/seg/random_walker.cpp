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

// The stencil products sit in the inner loop of every sweep; called out of line (as GCC chose
// for some of them) they cost a fifth of the solve.
#if defined(__GNUC__)
#define HAND_ALWAYS_INLINE __attribute__((always_inline)) inline
#define HAND_FLATTEN __attribute__((flatten))
#else
#define HAND_ALWAYS_INLINE inline
#define HAND_FLATTEN
#endif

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
// empty slot points at a row past the end that holds 0), the diagonal, and (coarse levels) the
// row's cell in the level's box. No assembly, no row pointers. The fine level has 6 slots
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
  std::vector<T> strongest;       // per row: its largest edge weight (for coarsening)
  std::vector<double> dirichlet;  // per row: its weight to seeds (the diagonal's part beyond its rows)
  std::vector<std::array<int, 3>> cell;  // coarse levels, per row: its cell (i, j, k) in the box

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
  HAND_ALWAYS_INLINE T offdiag6(int i, const T* X) const {
    const int* n = nb.data() + static_cast<std::size_t>(i) * 6;
    const T* c = w.data() + static_cast<std::size_t>(i) * 6;
    return c[0] * X[n[0]] + c[1] * X[n[1]] + c[2] * X[n[2]] + c[3] * X[n[3]] + c[4] * X[n[4]] + c[5] * X[n[5]];
  }
  HAND_ALWAYS_INLINE T offdiag_coarse(int i, const T* X) const {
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

  // acc_j += w_ij z_i over row i's neighbours j (an empty slot adds 0 to acc[nu]). With
  // symmetric weights, scattering each row's final value leaves acc = sum_j w_ij z_j for every
  // row, without a second pass over the stencil.
  HAND_ALWAYS_INLINE void scatter6(int i, T zi, T* acc) const {
    const int* n = nb.data() + static_cast<std::size_t>(i) * 6;
    const T* c = w.data() + static_cast<std::size_t>(i) * 6;
    for (int k = 0; k < 6; ++k) acc[n[k]] += c[k] * zi;
  }
  HAND_ALWAYS_INLINE void scatter_coarse(int i, T zi, T* acc) const {
    const int* n = nb.data() + static_cast<std::size_t>(i) * 8;
    const T* c = w.data() + static_cast<std::size_t>(i) * 8;
    for (int k = 0; k < 8; ++k) acc[n[k]] += c[k] * zi;
    for (int k = more_start[i]; k < more_start[i + 1]; ++k) acc[more_nb[k]] += more_w[k] * zi;
  }

  // One Gauss-Seidel sweep on L z = r in place, forward or in exactly the reverse order (so
  // that a forward-backward pair is symmetric); with acc (zero on entry, nu + 1 values), also
  // acc = sum_j w_ij z_j at the end (scatter6). A two-coloured level goes in row order: red
  // rows, then black. Others visit their rows as four interleaved runs (row s of each quarter in
  // turn), so that consecutive updates do not wait for each other through a neighbour.
  void gauss_seidel(const std::vector<T>& r, std::vector<T>& z, bool forward,
                    T* acc = nullptr) const {
    T* Z = z.data();
    const T* R = r.data();
    if (width == 6) {
      if (acc)
        visit(forward, [&](int i) {
          const T zi = diag_inv[i] * (R[i] + offdiag6(i, Z));
          Z[i] = zi;
          scatter6(i, zi, acc);
        });
      else
        visit(forward, [&](int i) { Z[i] = diag_inv[i] * (R[i] + offdiag6(i, Z)); });
    } else {
      if (acc)
        visit(forward, [&](int i) {
          const T zi = diag_inv[i] * (R[i] + offdiag_coarse(i, Z));
          Z[i] = zi;
          scatter_coarse(i, zi, acc);
        });
      else
        visit(forward, [&](int i) { Z[i] = diag_inv[i] * (R[i] + offdiag_coarse(i, Z)); });
    }
  }

  // row(i) for every row in a sweep's order
  template <class Row>
  HAND_FLATTEN void visit(bool forward, Row&& row) const {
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
// free voxel i to seeds of class c + 1. One pass over the box that weighs each edge once, from
// its lower end, and writes it into both of its rows.
template <typename T>
Stencil<T> fine_stencil(const WalkerProblem& P, const std::vector<int>& unknown, int nu, const double inv_h2[3],
                        std::vector<std::vector<T>>& rhs) {
  Stencil<T> L;
  L.nu = nu;
  L.dims = P.dims;
  L.nb.assign(static_cast<std::size_t>(nu) * 6, nu);
  L.w.assign(static_cast<std::size_t>(nu) * 6, T(0));
  L.dirichlet.assign(nu, 0.0);
  const int systems = P.classes - 1;
  rhs.assign(systems, L.padded());
  const int nx = P.dims.x(), ny = P.dims.y(), nz = P.dims.z();
  const std::ptrdiff_t stride[3] = {1, nx, static_cast<std::ptrdiff_t>(nx) * ny};
  const int* seeds = P.seeds;
  // Edge v-u (u = v + stride[a]) with its weight w; rv, ru: their rows or -1 (seeds).
  auto edge = [&](int rv, int ru, int sv, int su, int a, double w) {
    if (rv >= 0) {
      if (ru >= 0) {
        const std::size_t q = static_cast<std::size_t>(rv) * 6 + 2 * a + 1;
        L.nb[q] = ru;
        L.w[q] = static_cast<T>(w);
      } else {
        L.dirichlet[rv] += w;
        if (su - 1 < systems) rhs[su - 1][rv] += static_cast<T>(w);
      }
    }
    if (ru >= 0) {
      if (rv >= 0) {
        const std::size_t q = static_cast<std::size_t>(ru) * 6 + 2 * a;
        L.nb[q] = rv;
        L.w[q] = static_cast<T>(w);
      } else {
        L.dirichlet[ru] += w;
        if (sv - 1 < systems) rhs[sv - 1][ru] += static_cast<T>(w);
      }
    }
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const std::size_t line =
          nx * (static_cast<std::size_t>(j) + static_cast<std::size_t>(ny) * k);
      const bool up_y = j + 1 < ny, up_z = k + 1 < nz;
      for (int i = 0; i < nx; ++i) {
        const std::size_t v = line + i;
        const int sv = seeds[v];
        if (sv < 0) continue;
        const int rv = unknown[v];
        const bool up[3] = {i + 1 < nx, up_y, up_z};
        for (int a = 0; a < 3; ++a) {
          if (!up[a]) continue;
          const std::size_t u = v + stride[a];
          const int su = seeds[u];
          if (su < 0) continue;
          const int ru = unknown[u];
          if (rv < 0 && ru < 0) continue;
          edge(rv, ru, sv, su, a, edge_weight(P, v, u, inv_h2[a]));
        }
      }
    }
  // The diagonal: the row's weights to seeds and its stored (rounded) weights to free rows.
  L.diag.assign(static_cast<std::size_t>(nu) + 1, T(0));
  L.strongest.resize(nu);
  for (int i = 0; i < nu; ++i) {
    const T* c = L.w.data() + static_cast<std::size_t>(i) * 6;
    double dg = L.dirichlet[i];
    T top = T(0);
    for (int k = 0; k < 6; ++k) {
      dg += c[k];
      top = std::max(top, c[k]);
    }
    L.diag[i] = static_cast<T>(dg);
    L.strongest[i] = top;
  }
  L.finish();
  return L;
}

// An aggregation of a level's rows into the next level's: coarse row I holds the rows
// members[first[I]] .. members[first[I + 1] - 1]; coarse rows go in the raster order of their
// 2x2x2 blocks (which keeps neighbours close), and within a block by their first member.
struct Aggregation {
  int n = 0;
  std::vector<int> agg;  // fine row -> coarse row
  std::vector<int> first{0}, members;
  std::vector<std::array<int, 3>> cell;  // per coarse row: its block's coordinates

  // The components of a block's rows (`rows[0..m)`, parent[] their union-find forest whose
  // roots are each component's first row) become coarse rows of cell b.
  void add_block(const int* rows, int* parent, int m, const std::array<int, 3>& b) {
    auto find = [&](int t) {
      while (parent[t] != t) t = parent[t] = parent[parent[t]];
      return t;
    };
    for (int t = 0; t < m; ++t) {
      if (find(t) != t) continue;
      for (int s = t; s < m; ++s)
        if (find(s) == t) {
          agg[rows[s]] = n;
          members.push_back(rows[s]);
        }
      first.push_back(static_cast<int>(members.size()));
      cell.push_back(b);
      ++n;
    }
  }
};

// Joins t and s in a union-find forest whose roots stay their trees' smallest element.
inline void unite(int* parent, int t, int s) {
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  const int a = find(t), b = find(s);
  if (a != b) parent[std::max(a, b)] = std::min(a, b);
}

// Aggregates: the rows of each 2x2x2 block of cells, split into the components that its strong
// edges join (w_ij >= strength * the larger of the two rows' largest weights), so that no
// aggregate straddles an intensity edge, which a coarse constant cannot represent.
//
// The fine level, on its voxel grid (unknown: voxel -> row or -1): a block's voxels and its 12
// edges are at fixed offsets, an edge's weight sits in its lower end's +a slot.
template <typename T>
Aggregation aggregate_grid(const Stencil<T>& F, const std::vector<int>& unknown, double strength) {
  const Eigen::Vector3i d = F.dims, c((d.array() + 1) / 2);
  const std::vector<T>& strongest = F.strongest;
  Aggregation A;
  A.agg.assign(F.nu, -1);
  A.members.reserve(F.nu);
  A.first.reserve(F.nu / 4 + 2);
  A.cell.reserve(F.nu / 4 + 1);
  const std::size_t sy = d.x(), sz = static_cast<std::size_t>(d.x()) * d.y();
  for (int bk = 0; bk < c.z(); ++bk)
    for (int bj = 0; bj < c.y(); ++bj)
      for (int bi = 0; bi < c.x(); ++bi) {
        int row[8], local[8], parent[8], m = 0;  // local: the block's voxel -> its place in row[]
        for (int l = 0; l < 8; ++l) {
          const int i = 2 * bi + (l & 1), j = 2 * bj + (l >> 1 & 1), k = 2 * bk + (l >> 2);
          local[l] = -1;
          if (i >= d.x() || j >= d.y() || k >= d.z()) continue;
          const int r = unknown[i + sy * j + sz * k];
          if (r < 0) continue;
          local[l] = m;
          parent[m] = m;
          row[m++] = r;
        }
        if (m == 0) continue;
        for (int a = 0; a < 3; ++a)
          for (int l = 0; l < 8; ++l) {
            const int h = l | 1 << a;
            if (h == l || local[l] < 0 || local[h] < 0) continue;
            const int r = row[local[l]], u = row[local[h]];
            const T w = F.w[static_cast<std::size_t>(r) * 6 + 2 * a + 1];
            if (w < strength * std::max(strongest[r], strongest[u])) continue;
            unite(parent, local[l], local[h]);
          }
        A.add_block(row, parent, m, {bi, bj, bk});
      }
  return A;
}

// Coarse levels: rows grouped by block (counting sort over their cells).
template <typename T>
Aggregation aggregate_cells(const Stencil<T>& F, double strength) {
  const Eigen::Vector3i c((F.dims.array() + 1) / 2);
  const std::size_t blocks = static_cast<std::size_t>(c.x()) * c.y() * c.z();
  std::vector<int> block(F.nu), start(blocks + 1, 0), order(F.nu), local(F.nu);
  for (int r = 0; r < F.nu; ++r) {
    const std::array<int, 3>& v = F.cell[r];
    block[r] = static_cast<int>(v[0] / 2 + c.x() * (static_cast<std::size_t>(v[1] / 2) + static_cast<std::size_t>(c.y()) * (v[2] / 2)));
    ++start[block[r] + 1];
  }
  for (std::size_t b = 0; b < blocks; ++b) start[b + 1] += start[b];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int r = 0; r < F.nu; ++r) order[fill[block[r]]++] = r;
  }
  const std::vector<T>& strongest = F.strongest;
  Aggregation A;
  A.agg.assign(F.nu, -1);
  A.members.reserve(F.nu);
  std::vector<int> parent;
  for (std::size_t b = 0; b < blocks; ++b) {
    const int* rows = order.data() + start[b];
    const int m = start[b + 1] - start[b];
    if (m == 0) continue;
    parent.resize(m);
    for (int t = 0; t < m; ++t) {
      local[rows[t]] = t;
      parent[t] = t;
    }
    for (int t = 0; t < m; ++t) {
      const int r = rows[t];
      F.for_each_entry(r, [&](int u, T w) {
        if (u >= F.nu || u < r || block[u] != block[r]) return;
        if (w < strength * std::max(strongest[r], strongest[u])) return;
        unite(parent.data(), t, local[u]);
      });
    }
    const int bi = static_cast<int>(b % c.x()), bj = static_cast<int>(b / c.x() % c.y()),
              bk = static_cast<int>(b / (static_cast<std::size_t>(c.x()) * c.y()));
    A.add_block(rows, parent.data(), m, {bi, bj, bk});
  }
  return A;
}

// The Galerkin coarse level A_c = P^T A P of an aggregation (P: piecewise constant on each
// aggregate): an edge between two aggregates is the sum of the fine edges between them, so the
// coarse operator is again a weighted graph Laplacian plus the seeds' weights on its diagonal.
template <typename T>
Stencil<T> galerkin(const Stencil<T>& F, Aggregation& A) {
  Stencil<T> C;
  C.nu = A.n;
  C.dims = (F.dims.array() + 1) / 2;
  C.cell = std::move(A.cell);
  const int W = kCoarseWidth;
  C.width = W;
  C.nb.assign(static_cast<std::size_t>(C.nu) * W, C.nu);
  C.w.assign(static_cast<std::size_t>(C.nu) * W, T(0));
  C.more_start.assign(static_cast<std::size_t>(C.nu) + 1, 0);
  C.diag.assign(static_cast<std::size_t>(C.nu) + 1, T(0));
  C.dirichlet.assign(C.nu, 0.0);
  C.strongest.assign(C.nu, T(0));
  // A coarse row's neighbours: merge the fine edges leaving its aggregate.
  std::vector<int> slot_of(C.nu, -1), adj_j;
  std::vector<double> adj_w;
  for (int I = 0; I < C.nu; ++I) {
    adj_j.clear();
    adj_w.clear();
    double dirichlet = 0;
    for (int e = A.first[I]; e < A.first[I + 1]; ++e) {
      const int r = A.members[e];
      dirichlet += F.dirichlet[r];
      F.for_each_entry(r, [&](int u, T w) {
        if (u >= F.nu) return;
        const int J = A.agg[u];
        if (J == I) return;
        if (slot_of[J] < 0) {
          slot_of[J] = static_cast<int>(adj_j.size());
          adj_j.push_back(J);
          adj_w.push_back(0.0);
        }
        adj_w[slot_of[J]] += w;
      });
    }
    // ELLPACK of kCoarseWidth slots, the rest of the longer rows in CSR.
    double dg = dirichlet;
    for (std::size_t k = 0; k < adj_j.size(); ++k) {
      slot_of[adj_j[k]] = -1;
      if (k < static_cast<std::size_t>(W)) {
        C.nb[static_cast<std::size_t>(I) * W + k] = adj_j[k];
        C.w[static_cast<std::size_t>(I) * W + k] = static_cast<T>(adj_w[k]);
      } else {
        C.more_nb.push_back(adj_j[k]);
        C.more_w.push_back(static_cast<T>(adj_w[k]));
      }
      C.strongest[I] = std::max(C.strongest[I], static_cast<T>(adj_w[k]));
      dg += adj_w[k];
    }
    C.more_start[I + 1] = static_cast<int>(C.more_nb.size());
    C.diag[I] = static_cast<T>(dg);
    C.dirichlet[I] = dirichlet;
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
  // fine: the voxel grid's level, unknown: its voxel -> row map
  Multigrid(const Stencil<T>& fine, const std::vector<int>& unknown, int coarsest) : fine_(fine) {
    levels_.reserve(32);  // f points into it (a level at most halves: 2^32 rows)
    const Stencil<T>* f = &fine_;
    while (f->nu > coarsest && f->dims.maxCoeff() > 1 && levels_.size() < 32) {
      Aggregation a =
          f == &fine_ ? aggregate_grid(*f, unknown, kStrength) : aggregate_cells(*f, kStrength);
      levels_.emplace_back();
      Level& l = levels_.back();
      l.A = galerkin(*f, a);
      l.agg = std::move(a.agg);
      const bool stalled = l.A.nu > kStalledCoarsening * f->nu;
      f = &l.A;
      if (stalled) break;
    }
    const Stencil<T>& c = *f;
    // The lower triangle (all the factorisation reads), column by column, straight into CSC.
    Eigen::SparseMatrix<double> D(c.nu, c.nu);
    std::vector<int> nnz(c.nu, 1);
    for (int i = 0; i < c.nu; ++i)
      c.for_each_entry(i, [&](int j, T) { nnz[i] += j < c.nu && j > i; });
    D.reserve(nnz);
    double largest = 0;
    std::vector<std::pair<int, double>> col;
    for (int i = 0; i < c.nu; ++i) {
      // The diagonal from the same rounded weights as the off-diagonals, in double: rows of a
      // part without seeds then sum to 0 to round-off, which the pivots below show.
      double dg = c.dirichlet[i];
      col.clear();
      c.for_each_entry(i, [&](int j, T w) {
        if (j >= c.nu) return;
        dg += w;
        if (j > i) col.emplace_back(j, -static_cast<double>(w));
      });
      std::sort(col.begin(), col.end());
      D.insert(i, i) = dg;
      for (const auto& [j, v] : col) D.insert(j, i) = v;
      largest = std::max(largest, dg);
    }
    D.makeCompressed();
    coarse_.compute(D);
    // A part of the domain without seeds makes L_U singular (its block has zero right-hand
    // side, and CG leaves it at its start); so is its coarsest block, whose inverse would blow
    // up round-off there. Such problems take the Jacobi preconditioner (usable() false).
    usable_ = coarse_.info() == Eigen::Success;
    b_.resize(c.nu);
    x_.resize(c.nu);
    if (usable_) {
      const Eigen::VectorXd pivots = coarse_.matrixL().nestedExpression().diagonal();
      usable_ = pivots.size() == 0 || pivots.array().square().minCoeff() > 1e-10 * largest;
    }
    rhs_.resize(levels_.size() + 1);
    cor_.resize(levels_.size() + 1);
    acc_.resize(levels_.size() + 1);
    for (std::size_t l = 0; l <= levels_.size(); ++l) {
      if (l > 0) rhs_[l] = level(l).padded();
      if (l > 0) cor_[l] = level(l).padded();
      if (l < levels_.size()) acc_[l] = level(l).padded();
    }
  }

  bool usable() const { return usable_; }

  // z = M^{-1} r; returns r.z
  double precondition(const std::vector<T>& r, std::vector<T>& z) { return cycle(0, r, z); }

  // e = P A_c^{-1} P^T r: the exact solve on the coarsest level of the restricted residual,
  // prolonged (P: piecewise constant through every level's aggregates). Added to x it makes the
  // error A-orthogonal to the coarsest space, the best start that space offers.
  void coarse_correction(const std::vector<T>& r, std::vector<T>& e) {
    const std::size_t L = levels_.size();
    if (L == 0) {
      solve_coarsest(r, e);
      return;
    }
    for (std::size_t l = 0; l < L; ++l) {
      const std::vector<T>& fine = l == 0 ? r : rhs_[l];
      std::vector<T>& coarse = rhs_[l + 1];
      const std::vector<int>& agg = levels_[l].agg;
      std::fill(coarse.begin(), coarse.end(), T(0));
      for (int i = 0; i < level(l).nu; ++i) coarse[agg[i]] += fine[i];
    }
    solve_coarsest(rhs_[L], cor_[L]);
    for (std::size_t l = L; l-- > 0;) {
      std::vector<T>& fine = l == 0 ? e : cor_[l];
      const std::vector<int>& agg = levels_[l].agg;
      for (int i = 0; i < level(l).nu; ++i) fine[i] = cor_[l + 1][agg[i]];
      fine[level(l).nu] = T(0);
    }
  }

  // On a red-black fine level the cycle ends with the red rows' update, which leaves them no
  // residual: (L z)_i = r_i there, so CG gets L z for the price of the black rows.
  bool red_rows_exact() const { return fine_.red > 0 && fine_.width == 6 && !levels_.empty(); }

 private:
  struct Level {
    Stencil<T> A;
    std::vector<int> agg;  // the finer level's row -> this level's row
  };
  const Stencil<T>& level(std::size_t l) const { return l == 0 ? fine_ : levels_[l - 1].A; }

  // returns r.z on the fine level (0 on the others)
  double cycle(std::size_t l, const std::vector<T>& r, std::vector<T>& z) {
    const Stencil<T>& A = level(l);
    if (l == levels_.size()) {
      solve_coarsest(r, z);
      return l == 0 ? dot(r, z) : 0.0;
    }
    const std::vector<int>& agg = levels_[l].agg;
    std::vector<T>& rc = rhs_[l + 1];
    std::vector<T>& zc = cor_[l + 1];
    T* acc = acc_[l].data();
    T* Z = z.data();
    std::fill(rc.begin(), rc.end(), T(0));
    if (A.red > 0 && A.width == 6) {
      // Red-black from z = 0: the red rows need no neighbours, and the black rows' residuals
      // are 0 after their update, so only the red rows' residuals are restricted (summed over
      // each aggregate): r_i - (d_i z_i - sum_j w_ij z_j) = sum_j w_ij z_j, which the black rows'
      // update scatters to them.
      const int red = A.red;
      for (int i = 0; i < red; ++i) {
        Z[i] = A.diag_inv[i] * r[i];
        acc[i] = T(0);
      }
      for (int i = red; i < A.nu; ++i) {
        const T zi = A.diag_inv[i] * (r[i] + A.offdiag6(i, Z));
        Z[i] = zi;
        A.scatter6(i, zi, acc);
      }
      for (int i = 0; i < red; ++i) rc[agg[i]] += acc[i];
      cycle(l + 1, rc, zc);
      // Backward: the black rows' update does not read their own values, so only the red rows
      // take the correction before it; then the black rows, whose update scatters the red rows'
      // sums, then the red ones (the reverse of the forward sweep: within a colour the order
      // does not matter).
      for (int i = 0; i < red; ++i) {
        Z[i] += zc[agg[i]];
        acc[i] = T(0);
      }
      double rz = 0;
      for (int i = red; i < A.nu; ++i) {
        const T zi = A.diag_inv[i] * (r[i] + A.offdiag6(i, Z));
        Z[i] = zi;
        A.scatter6(i, zi, acc);
        rz += static_cast<double>(r[i]) * zi;
      }
      rz += sum(red, [&](std::size_t i) {
        Z[i] = A.diag_inv[i] * (r[i] + acc[i]);
        return static_cast<double>(r[i]) * Z[i];
      });
      Z[A.nu] = T(0);
      return rz;
    }
    // Forward from z = 0, scattering W z, so that the residual r - (D z - W z) needs no
    // second pass over the stencil.
    std::fill(z.begin(), z.end(), T(0));
    std::fill(acc_[l].begin(), acc_[l].end(), T(0));
    A.gauss_seidel(r, z, true, acc);
    for (int i = 0; i < A.nu; ++i) rc[agg[i]] += r[i] - A.diag[i] * Z[i] + acc[i];
    cycle(l + 1, rc, zc);
    for (int i = 0; i < A.nu; ++i) Z[i] += zc[agg[i]];
    A.gauss_seidel(r, z, false);
    return l == 0 ? dot(r, z) : 0.0;
  }

  void solve_coarsest(const std::vector<T>& r, std::vector<T>& z) {
    const int n = level(levels_.size()).nu;
    for (int i = 0; i < n; ++i) b_[i] = r[i];
    x_ = coarse_.solve(b_);
    for (int i = 0; i < n; ++i) z[i] = static_cast<T>(x_[i]);
    z[n] = T(0);
  }

  const Stencil<T>& fine_;
  std::vector<Level> levels_;
  Eigen::VectorXd b_, x_;  // the coarsest level's right-hand side and solution
  Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> coarse_;
  bool usable_ = true;
  // per level: restricted residual, correction, scattered sums
  std::vector<std::vector<T>> rhs_, cor_, acc_;
};

// Preconditioned CG on L x = b from x (in place), z = M^{-1} r and r.z by precondition(r, z);
// returns iterations, sets the relative residual |b - L x| / |b| (Eigen's definition, so
// tolerances mean the same as before). start(r, e), if it returns true, has put a correction
// of x for the residual r into e, which CG adds to x before its first iteration. red_exact: the
// preconditioner leaves (L z)_i = r_i on the red rows [0, L.red) (Multigrid::red_rows_exact),
// so that q = L p comes from the recurrence q = L z + beta q with L z computed on the black rows
// only, fused with the update of p; otherwise q = L p by a full product.
template <typename T, class Precondition, class Start>
int stencil_cg(const Stencil<T>& L, const std::vector<T>& b, std::vector<T>& x, double tolerance,
               int max_iterations, Precondition&& precondition, Start&& start, bool red_exact,
               double& residual) {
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
  if (start(r, z)) {
    for (std::size_t i = 0; i < n; ++i) x[i] += z[i];
    L.apply(x, q);
    for (std::size_t i = 0; i < n; ++i) r[i] = b[i] - q[i];
  }
  double rr = dot(r, r);
  const double threshold = tolerance * tolerance * bnorm2;
  if (rr <= threshold) {
    residual = std::sqrt(rr / bnorm2);
    return 0;
  }
  std::fill(q.begin(), q.end(), T(0));
  double rz = precondition(r, z), beta = 0;
  int it = 0;
  while (it < max_iterations) {
    // p = z + beta p, q = L p
    const T bt = static_cast<T>(beta);
    double pq;
    if (red_exact) {
      const int red = L.red;
      const T* Z = z.data();
      pq = sum(red, [&](std::size_t i) {
             p[i] = z[i] + bt * p[i];
             q[i] = r[i] + bt * q[i];
             return static_cast<double>(p[i]) * q[i];
           }) +
           sum(L.nu - red, [&](std::size_t k) {
             const int i = red + static_cast<int>(k);
             p[i] = z[i] + bt * p[i];
             q[i] = (L.diag[i] * z[i] - L.offdiag6(i, Z)) + bt * q[i];
             return static_cast<double>(p[i]) * q[i];
           });
    } else {
      for (std::size_t i = 0; i < n; ++i) p[i] = z[i] + bt * p[i];
      L.apply(p, q);
      pq = dot(p, q);
    }
    const T a = static_cast<T>(rz / pq);
    rr = sum(n, [&](std::size_t i) {
      x[i] += a * p[i];
      r[i] -= a * q[i];
      return static_cast<double>(r[i]) * r[i];
    });
    ++it;
    if (rr <= threshold) break;
    const double rz_new = precondition(r, z);
    beta = rz_new / rz;
    rz = rz_new;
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
    mg = std::make_unique<Multigrid<T>>(L, unknown, o.coarsest_unknowns);
    if (!mg->usable()) mg.reset();
  }
  auto jacobi = [&](const std::vector<T>& r, std::vector<T>& z) {
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = L.diag_inv[i] * r[i];
    return dot(r, z);
  };
  auto vcycle = [&](const std::vector<T>& r, std::vector<T>& z) { return mg->precondition(r, z); };
  auto no_start = [](const std::vector<T>&, std::vector<T>&) { return false; };
  auto coarse_start = [&](const std::vector<T>& r, std::vector<T>& e) {
    if (!o.coarse_grid_start) return false;
    mg->coarse_correction(r, e);
    return true;
  };
  const std::size_t n = unknown.size();
  std::vector<T> x;
  for (int s = 0; s < systems; ++s) {
    x = L.padded();
    for (std::size_t v = 0; v < n; ++v)
      if (unknown[v] >= 0) x[unknown[v]] = o.initial.empty() ? T(1) / T(K) : static_cast<T>(o.initial[v * K + s]);
    double residual = 0;
    R.iterations += mg ? stencil_cg(L, rhs[s], x, o.tolerance, o.max_iterations, vcycle,
                                    coarse_start, mg->red_rows_exact(), residual)
                       : stencil_cg(L, rhs[s], x, o.tolerance, o.max_iterations, jacobi, no_start,
                                    false, residual);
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
    // few iterations over Jacobi (mc3: 172 against 163) at four times the cost of each. Then
    // (same problems, medians of 5 runs, CPU time): the coarse-grid start, 199 iterations; the
    // V-cycle's sums scattered instead of gathered a second time, L p from the red rows' zero
    // residual, the hierarchy built block by block: 0.82 -> 0.59 s, the same Dice.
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
