#pragma once
#include <vector>

#include "hand/io/mesh_io.h"

namespace hand::mesh {

/// Graded region remeshing of a closed surface (the paper's two-stage skin remeshing, with
/// transition bands so that no needle triangles form where 0.5 mm meets 2.5 mm).
struct RemeshOptions {
  double coarse_mm = 2.5;  ///< target edge length of faces labelled 0
  double fine_mm = 0.5;    ///< target edge length of faces with a label > 0 (creases)
  /// Size ratio between neighbouring bands on the coarse side of the fine region: band k has
  /// target fine·r^k and reaches 1.5 targets further (distance from the fine faces). 0: no
  /// bands (the paper's two stages only).
  double grading = 1.7;
  int iterations = 4;         ///< CGAL isotropic remeshing iterations per stage
  int smoothing_iterations = 5;  ///< CGAL angle smoothing of the whole result
  int max_input_faces = 500000;  ///< larger inputs are simplified first (edge collapse)
};

struct RemeshSummary {
  int input_faces = 0, simplified_faces = 0, output_faces = 0, output_vertices = 0;
  int stages = 0;                 ///< remeshing passes run (fine, bands, coarse)
  /// Faces remeshed again, finer, where the result crossed itself (sheets closer than the
  /// coarse size, as in the webs between fingers).
  int repaired_faces = 0;
  double min_angle_deg = 0;       ///< smallest triangle angle of the output
  double mean_edge_fine = 0, mean_edge_coarse = 0;  ///< mm, by output face label
  double seconds = 0;
};

/// Isotropic remeshing by regions (CGAL Polygon_mesh_processing::isotropic_remeshing):
/// first the faces with label > 0 at fine_mm, then each transition band, then the rest at
/// coarse_mm; each stage remeshes only its own faces, their border with the other regions
/// constrained (its vertices stay on the border polyline, its edges may be collapsed to the
/// stage's size), and projects onto the input surface. Where the result crosses itself,
/// the faces around the crossing are remeshed at half the size (up to 4 times). Face labels
/// are carried to the
/// output (bands and coarse faces 0). Inputs over max_input_faces are first simplified
/// (CGAL edge-collapse, labels by nearest input face).
/// @param[in] in  closed, manifold, oriented triangle mesh (mm); face_labels empty or #F
/// Throws hand::Error for bad V/F or a mesh CGAL cannot hold as a manifold surface.
TriMesh remesh_regions(const TriMesh& in, const RemeshOptions& options, RemeshSummary* summary = nullptr);

/// Smallest interior angle of any non-degenerate triangle (degrees).
double min_triangle_angle(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

}  // namespace hand::mesh
