#pragma once
// Graph-Laplacian (random-walker) segmentation [Grady 2006] on a box of a volume.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace hand::seg {

enum class Solver {
  Cholmod,            ///< sparse Cholesky (CHOLMOD supernodal): one factorisation, K solves
  ConjugateGradient,  ///< preconditioned CG (WalkerOptions::preconditioner); optional warm start
};
Solver parse_solver(const std::string& name);  ///< "cholmod" | "cg"; throws hand::Error
const char* solver_name(Solver s);

/// The Laplace problem on a 6-connected grid: edge weights
/// \f[ w_{ij} = \frac{1}{h_{ij}^2} \exp\left(-\beta (g_i - g_j)^2\right) \f]
/// on normalised intensities g (h_ij: voxel spacing along the edge, so anisotropic grids
/// approximate the same continuous problem). For each class c the probabilities x solve
/// \f[ L_U x_U = -B^T x_M^{(c)} \f]
/// with x_M = 1 on the seeds of c and 0 on the other seeds [Grady 2006, eq. 10].
struct WalkerProblem {
  Eigen::Vector3i dims;                ///< box size in voxels
  Eigen::Vector3d spacing{1, 1, 1};    ///< mm
  const float* intensity = nullptr;    ///< normalised g, x fastest, dims.prod() values
  const int* seeds = nullptr;          ///< 0 free, 1..classes a seed of that class, -1 not in the domain
  int classes = 2;
  double beta = 100;
};

/// CG's preconditioner.
enum class Preconditioner {
  Jacobi,     ///< the diagonal
  /// A symmetric V-cycle (Gauss-Seidel, red-black on the voxel grid) over a hierarchy of
  /// aggregations: 2x2x2 blocks split along weak edges, Galerkin coarse operators P^T L P,
  /// sparse Cholesky at the coarsest level, which also corrects CG's start
  /// (WalkerOptions::coarse_grid_start). On the phantom's 27 bones 199 CG iterations against
  /// Jacobi's 3790, and a third of its time.
  Multigrid,
};

struct WalkerOptions {
  Solver solver = Solver::ConjugateGradient;
  Preconditioner preconditioner = Preconditioner::Multigrid;
  /// Multigrid: coarsen until a level has at most this many unknowns (or stops shrinking),
  /// then solve it by sparse Cholesky.
  int coarsest_unknowns = 200;
  /// Multigrid: CG starts from the start (cold or warm) corrected by the exact solve, on the
  /// hierarchy's coarsest level, of the residual's equation restricted there,
  /// \f[ x_0 \leftarrow x_0 + P A_c^{-1} P^T (b - L_U x_0) \f]
  /// (P: piecewise constant over the aggregates of every level, A_c = P^T L_U P), which removes
  /// the start's smooth error. 27 phantom bones: 338 CG iterations without it, 199 with it, at
  /// the same Dice.
  bool coarse_grid_start = true;
  double tolerance = 1e-4;      ///< CG: relative residual
  int max_iterations = 3000;    ///< CG
  /// CG warm start: for each free voxel, an initial probability per class (classes values
  /// per voxel, same layout as the output); empty for a cold start.
  std::vector<float> initial;
  /// Nested iteration: without `initial`, CG starts from the solution of the same problem on
  /// a grid twice as coarse (2x2x2 blocks: mean intensity, majority seed, recursively) when
  /// there are at least this many free voxels; 0 never. It paid with Jacobi (20000: a third
  /// fewer iterations); with Multigrid it saves 18% of the iterations but costs more than that
  /// (27 phantom bones: 0.88 s with it at 20000, 0.85 s without), so the default is 0.
  int coarse_start_unknowns = 0;
};

struct WalkerResult {
  /// classes probabilities per voxel (x fastest, class fastest within a voxel); seeds have
  /// 1 for their class and 0 elsewhere.
  std::vector<float> probability;
  int unknowns = 0;
  int iterations = 0;   ///< CG iterations, summed over classes (0 for CHOLMOD)
  double residual = 0;  ///< largest relative residual over classes
  bool converged = true;
  double seconds = 0;
};

/// Solves one problem. Two classes: one system (the second class is 1 - the first).
/// Throws hand::Error for inconsistent input (no seeds of some class is allowed: its
/// probability is 0 everywhere).
WalkerResult solve_random_walker(const WalkerProblem& problem, const WalkerOptions& options = {});

}  // namespace hand::seg
