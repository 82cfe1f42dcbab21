#pragma once
// Private to lib/mesh (the CGAL module): an AABB tree over a mesh's non-degenerate triangles,
// shared by the distance queries (surface_distance.cpp, signed_distance.cpp).
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include <Eigen/Core>
#include <string>
#include <vector>

namespace hand::mesh::detail {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using TriangleIt = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, TriangleIt>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

/// The tree keeps iterators into `triangles`, so they live together; face_of[t] is the
/// mesh's face of tree triangle t.
struct TriangleTree {
  std::vector<Triangle> triangles;
  std::vector<int> face_of;
  Tree tree;
  /// Index into `triangles` of a primitive the tree returned.
  int index(TriangleIt it) const { return static_cast<int>(it - triangles.cbegin()); }
};

/// Builds `t` over the non-degenerate faces of V, F, ready for queries from several threads.
/// Throws hand::Error (naming `what`) for bad V/F (io::validate_mesh), no faces, or every
/// face degenerate.
void build_triangle_tree(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what,
                         TriangleTree& t);

}  // namespace hand::mesh::detail
