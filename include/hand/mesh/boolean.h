#pragma once
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"

namespace hand::mesh {

struct UnionSummary {
  /// Pairs of parts whose surfaces intersect or one of which encloses the other (merged).
  std::vector<std::pair<int, int>> overlapping;
  int merged_groups = 0;  ///< groups of two or more parts welded by a union
  double seconds = 0;
};

/// The union of closed surfaces (CGAL corefinement; exact predicates): parts whose surfaces
/// meet are merged by PMP::corefine_and_compute_union, the others are copied as they are, so
/// the result is closed and welds parts only where they overlap. part[f] is the input part
/// each output face lies on (for faces on two parts' coincident surfaces, the lower index).
/// @param[in]  parts  closed, manifold, outward-oriented meshes (mm)
/// @param[out] part   #F of the result: index into parts
/// Throws hand::Error (naming parts[i] by `names[i]`) for a part CGAL cannot hold, a
/// self-intersecting part, or a union CGAL fails on.
TriMesh mesh_union(const std::vector<TriMesh>& parts, const std::vector<std::string>& names,
                   Eigen::VectorXi& part, UnionSummary* summary = nullptr);

/// Pairs of faces that intersect other than at shared vertices or edges (CGAL), at most
/// `limit` of them.
std::vector<std::pair<int, int>> self_intersecting_pairs(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                                         int limit = 1000);

/// Convex hull of points as half-spaces: row i (n, d) with unit outward n, and p inside the
/// hull where n·p + d <= 0 for every row (CGAL convex_hull_3). 0 rows when the points span
/// no volume (fewer than 4, or coplanar).
Eigen::MatrixXd convex_hull_planes(const Eigen::MatrixXd& P);

}  // namespace hand::mesh
