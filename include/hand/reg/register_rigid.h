#pragma once
// Rigid registration that survives large rotations (a fist's 90° flexion): ICP from several
// starting hypotheses, the best one kept.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "hand/reg/icp.h"

namespace hand::reg {

struct RegisterOptions {
  IcpOptions icp;
  /// Also start from the principal axes alignment (4 proper sign flips).
  bool principal_axes = true;
  /// Also start from the initial rotation with the centroids aligned.
  bool centroid_aligned = true;
  /// Stop trying hypotheses once one converged with rms_mm at or below this (0: try all).
  double accept_rms_mm = 0;
  /// Coarse-to-fine: every hypothesis is first run on an even subsample of at most this many
  /// source points (at most screen_iterations iterations), and only the chosen one is refined
  /// on all points with the full options. 0: every hypothesis on all points.
  int screen_points = 1000;
  int screen_iterations = 30;
  /// Hypotheses whose result scores within this factor of the chosen one's, and lies more
  /// than 5° from it (and from each other), are kept as RegisterSummary::alternatives.
  double alternative_ratio = 2.0;
};

/// One hypothesis's result.
struct RegisterCandidate {
  std::string hypothesis;
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  double score = 0;  ///< rms_mm / inlier_fraction (lower is better)
};

struct RegisterSummary {
  IcpSummary icp;          ///< of the chosen hypothesis
  int hypotheses = 0;      ///< how many were tried
  std::string hypothesis;  ///< "initial", "initial+centroid" or "pca+-" style names
  double seconds = 0;      ///< all hypotheses
  /// Other plausible results (see RegisterOptions::alternative_ratio), best first: on nearly
  /// symmetric bones a flipped fit can score as well as the right one; refine_pose() judges
  /// them on the scans.
  std::vector<RegisterCandidate> alternatives;
};

/// Hypotheses: (1) `initial` (e.g. the parent bone's registered motion); (2) its rotation with
/// the translation that maps the source centroid onto the target's; (3-6) the principal axes
/// alignment R = U_t D U_s^T, t = c_t - R c_s, with U the eigenvectors of the vertex
/// covariances (descending) and D = diag(±1, ±1, ±1), det D = +1. ICP runs from each; the
/// result with the smallest score rms_mm / inlier_fraction among the hypotheses that found
/// enough pairs is returned (ties: the earlier hypothesis); a principal-axes result must
/// score 20% below the chain's. With screen_points, the hypotheses compete on a subsample
/// and the winner is refined on every point (the summary is that refinement's).
/// @param[in]  S        #S by 3 source points (mm)
/// @param[in]  target   the target mesh
/// @param[in]  initial  the first guess, source -> target
/// @param[out] summary  optional
/// Throws like icp().
Eigen::Isometry3d register_rigid(const Eigen::MatrixXd& S, const IcpTarget& target,
                                 const Eigen::Isometry3d& initial,
                                 const RegisterOptions& options = {},
                                 RegisterSummary* summary = nullptr);

}  // namespace hand::reg
