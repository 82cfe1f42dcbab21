#pragma once
#include <Eigen/Core>

#include "hand/io/mesh_io.h"

namespace hand::mesh {

/// Unsigned distance from each query point to a triangle mesh: the distance to the closest
/// point on any of its triangles (not only its vertices), by a CGAL AABB tree. Exact up to
/// floating point; parallel over the points (TBB), deterministic.
/// @param[in]  V  #V by 3 vertex positions (mm)
/// @param[in]  F  #F by 3 triangle indices (at least one face)
/// @param[in]  P  #P by 3 query points (mm)
/// @param[out] D  #P distances (mm)
/// Throws hand::Error for bad V/F (io::validate_mesh), no faces or non-finite P.
void point_mesh_distances(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                          const Eigen::MatrixXd& P, Eigen::VectorXd& D);

struct SurfaceDistanceOptions {
  /// Also sample the centroid of every face (besides every referenced vertex).
  bool face_centroids = false;
};

/// Directed figures from the samples of one mesh to the surface of the other.
struct DirectedDistance {
  int samples = 0;
  double mean = 0, rms = 0, max = 0;  ///< mm
};

/// Symmetric surface distance of two triangle meshes A and B, measured as follows.
///
/// Samples: every vertex of A that some face references (and with face_centroids, the
/// centroid of every face of A); the same for B. Each sample s of A gets
/// d(s, B) = min over the triangles t of B of |s - closest point of t| (point-to-triangle, so
/// the result does not depend on how finely B is tessellated), and each sample of B gets
/// d(s, A). The symmetric figures pool both sample sets, every sample weighing the same
/// (not area-weighted; meshes from mesh_implicit have near-uniform vertex density):
/// \f[ \text{mean} = \frac{\sum_{s \in S_A} d(s,B) + \sum_{s \in S_B} d(s,A)}{|S_A| + |S_B|},
///     \quad \text{rms} = \sqrt{\tfrac{\sum d^2}{|S_A| + |S_B|}},
///     \quad \text{hausdorff} = \max(\max_{S_A} d(s,B), \max_{S_B} d(s,A)) \f]
/// (the "average symmetric surface distance" of segmentation benchmarks). The Hausdorff
/// figure is the sampled one: the true one (sup over all surface points) exceeds it by at
/// most the largest distance from a surface point of A or B to its nearest sample.
/// Distances are unsigned: a mesh inside the other and one outside it count the same.
struct SurfaceDistance {
  DirectedDistance a_to_b, b_to_a;
  double mean = 0, rms = 0, hausdorff = 0;  ///< mm, symmetric (above)
};

/// Throws hand::Error when either mesh has no faces or bad V/F.
SurfaceDistance surface_distance(const TriMesh& a, const TriMesh& b,
                                 const SurfaceDistanceOptions& options = {});

}  // namespace hand::mesh
