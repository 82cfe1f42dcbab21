#pragma once
// Rigid point-to-plane ICP of one bone mesh onto another (PAPER.md section 2, issue 5).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

namespace hand::reg {

/// How a pair (source point, nearest target vertex) is judged an outlier, after pairs farther
/// than IcpOptions::max_distance_mm have been dropped.
enum class IcpTrim {
  Fraction,  ///< keep the trim_fraction closest pairs (trimmed ICP, Chetverikov et al. 2002)
  Mad,       ///< keep pairs with d <= median(d) + mad_k * 1.4826 * MAD(d)
  None,      ///< keep every pair within max_distance_mm
};

struct IcpOptions {
  int max_iterations = 100;
  /// Converged when the trimmed RMS changes by less than this, relative, between iterations
  /// (or the RMS drops below 1e-10 mm, or the update is below 1e-12 rad / 1e-12 mm, or the
  /// best RMS so far has not improved by this relative amount in 5 iterations).
  double tolerance = 1e-7;
  IcpTrim trim = IcpTrim::Fraction;
  double trim_fraction = 0.9;    ///< IcpTrim::Fraction: share of the pairs kept, (0, 1]
  double mad_k = 3.0;            ///< IcpTrim::Mad: width of the band in robust sigmas
  double max_distance_mm = 5.0;  ///< pairs farther apart are never used
  int min_pairs = 6;             ///< fewer inliers than this: status TooFewPairs
  /// Coarse-to-fine: with more than twice this many source points, ICP first runs on an even
  /// subsample of about this many and, if that converged, continues on all of them from its
  /// result (fewer iterations on all points; max_iterations is shared by both stages). The
  /// result can differ from an all-points run within the surface's own ambiguity (a sphere's
  /// rotation). 0: all points throughout.
  int coarse_points = 200;
};

enum class IcpStatus {
  Converged,      ///< the relative change of the trimmed RMS fell below tolerance
  MaxIterations,  ///< ran out of iterations; the transform is the last iterate
  TooFewPairs,    ///< not enough pairs within max_distance_mm (no overlap)
};
const char* status_name(IcpStatus status);

struct IcpSummary {
  IcpStatus status = IcpStatus::TooFewPairs;
  std::string message;
  int iterations = 0;
  /// RMS of the point-to-plane residuals n_j . (T s_i - q_j) of the inlier pairs at the
  /// returned transform (mm).
  double rms_mm = 0;
  /// Inlier pairs / source points at the returned transform.
  double inlier_fraction = 0;
  double seconds = 0;
};

/// A target mesh prepared for ICP: its vertices in an exact kd-tree (FLANN) and its
/// area-weighted vertex normals. Build once, register many sources or hypotheses onto it.
/// Queries are const and may run concurrently.
class IcpTarget {
 public:
  /// @param[in] V  #V by 3 vertex positions (mm)
  /// @param[in] F  #F by 3 triangle indices, counter-clockwise from outside
  /// Throws hand::Error for bad V/F (io::validate_mesh) or no faces.
  IcpTarget(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);
  ~IcpTarget();
  IcpTarget(IcpTarget&&) noexcept;
  IcpTarget& operator=(IcpTarget&&) noexcept;

  const Eigen::MatrixXd& vertices() const;
  /// #V by 3 unit normals (zero for unreferenced vertices).
  const Eigen::MatrixXd& normals() const;
  /// Nearest target vertex of each point of P (#P by 3): index I and distance D (mm).
  void nearest(const Eigen::MatrixXd& P, Eigen::VectorXi& I, Eigen::VectorXd& D) const;
  /// As nearest(), for the rows of P listed in `rows` only, and also each one's margin: half
  /// the gap between its nearest and second-nearest vertex (infinite for a one-vertex
  /// target). A point that then moves by less than its margin keeps the same nearest vertex.
  void nearest_with_margin(const Eigen::MatrixXd& P, const std::vector<int>& rows,
                           Eigen::VectorXi& I, Eigen::VectorXd& D, Eigen::VectorXd& margin) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Rigid point-to-plane ICP [Besl & McKay 1992; Chen & Medioni 1992] of source points onto a
/// target mesh. Each iteration pairs every moved source point p_i = T s_i with its nearest
/// target vertex q_i (normal n_i), trims the pairs (IcpOptions::trim) and solves the
/// linearised point-to-plane problem over a small rotation w and translation t
/// \f[ \min_{w,t} \sum_{i \in \text{inliers}} \big( n_i \cdot (p_i - q_i)
///      + (p_i \times n_i) \cdot w + n_i \cdot t \big)^2 \f]
/// by its 6x6 normal equations; T <- (exp([w]x), t) T.
/// Directions the surface does not constrain (a sphere's rotations) are held by a tiny
/// damping, so a symmetric shape does not drift. Runs coarse-to-fine (IcpOptions::
/// coarse_points); the summary counts the iterations of both stages.
/// @param[in]  S        #S by 3 source points (mm), e.g. the vertices of the source mesh
/// @param[in]  target   the target mesh
/// @param[in]  initial  starting transform, source -> target
/// @param[out] summary  optional
/// @return the transform source -> target (X -> R X + t)
/// Throws hand::Error for non-finite S or invalid options.
Eigen::Isometry3d icp(const Eigen::MatrixXd& S, const IcpTarget& target,
                      const Eigen::Isometry3d& initial, const IcpOptions& options = {},
                      IcpSummary* summary = nullptr);

}  // namespace hand::reg
