#pragma once
// Bone weights for linear blend skinning, the paper's baseline (hskin): harmonic functions on
// htet's tet mesh with the bones' constrained vertices as Dirichlet regions, and their transfer
// to any surface that lies in the mesh (the neutral skin). The use hskin makes of them:
//   constraints = load_bone_constraints(tet/constraints.json), bones remapped by rigid_bone_of;
//   W_tet = harmonic_bone_weights(..., max_influences = 0)     all weights on the tets
//   W_skin = interpolate_weights(W_tet, T, embedding, {4})     truncated once, on the skin
//   per frame: lbs(skin, W_skin, rig::forward_kinematics(...))
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "hand/skin/bone_constraints.h"

namespace hand::skin {

/// #points by #bones, row-major: row i holds the nonzero bone weights of point i.
using WeightMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// Bone weights of a set of points (tet vertices or skin vertices).
struct SkinWeights {
  /// #points by #bones, each in [0, 1]; a row sums to 1, or is empty for a point that no
  /// bone reaches (WeightSummary::unreached).
  WeightMatrix W;
};

struct WeightOptions {
  /// Weights kept per point, the largest (LBS engines take 4); 0 keeps them all.
  int max_influences = 4;
  /// Weights below this, after negatives are clamped to 0, are dropped.
  double min_weight = 1e-6;
};

/// What harmonic_bone_weights did (hskin prints it and writes it to --summary).
struct WeightSummary {
  int vertices = 0;     ///< tet vertices
  int constrained = 0;  ///< Dirichlet vertices (the constraints)
  int free = 0;         ///< vertices solved for
  /// Vertices in no tet, or in a connected part of the mesh without a constraint: their
  /// rows are empty (there is no harmonic function to solve for).
  int unreached = 0;
  int degenerate_tets = 0;  ///< left out of the Laplacian (volume ~ 0)
  int bones_solved = 0;     ///< bones with constraints: one solve each
  /// The smallest harmonic weight of a free vertex before clamping: >= 0 where L is an
  /// M-matrix (no obtuse dihedral angles), slightly negative elsewhere (P1 undershoot).
  double min_raw = 0;
  double max_raw = 0;         ///< the largest, before clamping (<= 1 under the same condition)
  int negative_vertices = 0;  ///< vertices with a weight below 0 before clamping
  double max_sum_error = 0;   ///< max over vertices of |sum_b w_b - 1| before clamping
  double max_dropped = 0;     ///< the largest weight mass a vertex lost to the truncation
  double assemble_seconds = 0, factorize_seconds = 0, solve_seconds = 0, seconds = 0;
};

/// Harmonic bone weights on a tet mesh. For each bone b with constraints,
/// \f[ L w_b = 0 \text{ at free vertices}, \quad w_b = 1 \text{ at vertices constrained to } b,
///     \quad w_b = 0 \text{ at vertices constrained to other bones} \f]
/// with L the P1 stiffness matrix (tet_laplacian) and natural (zero-flux) conditions on the
/// outer surface. One CHOLMOD (supernodal) factorization of \f$ L_{ff} \f$, one solve per bone
/// with constraints. Free vertices in a part of the mesh without constraints are left out
/// (WeightSummary::unreached). Then per vertex: negatives clamped to 0, weights under
/// min_weight dropped, the max_influences largest kept, renormalised to sum to 1.
/// @param[in]  V            #V by 3 tet vertex positions (mm)
/// @param[in]  T            #T by 4 tets
/// @param[in]  constraints  Dirichlet vertices and their bones (load_bone_constraints)
/// @param[in]  num_bones    columns of W (skeleton bones; bones without constraints get none)
/// @param[out] summary      optional: counts, the raw weight range, timings
/// Throws hand::Error for a constraint naming a vertex or bone out of range or a vertex twice,
/// hand::QualityError when L_ff is not positive definite (a broken mesh).
SkinWeights harmonic_bone_weights(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                  const std::vector<BoneConstraint>& constraints, int num_bones,
                                  const WeightOptions& options, WeightSummary* summary = nullptr);

/// Weights of points embedded in a tet mesh: per point, the barycentric interpolation of the
/// weights of its tet's corners, then truncated and renormalised as in harmonic_bone_weights.
/// Negative barycentric coordinates (a point slightly outside its closest tet) are clamped to
/// 0 and the rest renormalised, so the result stays a convex combination of the corners'.
/// @param[in] tet_weights   #V rows: weights of the tet vertices
/// @param[in] T             #T by 4 tets
/// @param[in] tet_of_point  #P tet index of each point
/// @param[in] barycentric   #P by 4 coordinates of each point in its tet (order of T's row)
/// @return #P rows; empty where none of the tet's corners has weights
/// Throws hand::Error for a tet index out of range, a non-finite coordinate, coordinates
/// with no positive entry, sizes that disagree.
SkinWeights interpolate_weights(const SkinWeights& tet_weights, const Eigen::MatrixXi& T,
                                const Eigen::VectorXi& tet_of_point,
                                const Eigen::MatrixX4d& barycentric,
                                const WeightOptions& options = WeightOptions());

// The steps, exposed for tests.

/// The stiffness matrix of linear (P1) elements, the tet mesh's cotangent Laplacian:
/// \f[ L_{ij} = \sum_{t \ni i,j} |t| \, \nabla\phi_i \cdot \nabla\phi_j \f]
/// (symmetric positive semi-definite, L 1 = 0). Tets with |det| <= 1e-12 times their longest
/// edge cubed are left out and counted in `degenerate`.
/// @return #V by #V, both triangles stored
Eigen::SparseMatrix<double> tet_laplacian(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T,
                                          int* degenerate = nullptr);

}  // namespace hand::skin
