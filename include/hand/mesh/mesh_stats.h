#pragma once
#include <Eigen/Core>

namespace hand::mesh {

/// Topology and geometry figures of a triangle mesh (what hinfo prints, what hsurf checks).
struct MeshStats {
  int vertices = 0, faces = 0, edges = 0;
  int unreferenced_vertices = 0;
  int boundary_edges = 0;        ///< edges with one face
  int nonmanifold_edges = 0;     ///< edges with three or more faces
  int nonmanifold_vertices = 0;  ///< vertices whose faces form more than one fan
  int misoriented_edges = 0;     ///< manifold edges whose two faces traverse it the same way
  int degenerate_faces = 0;      ///< zero area (within 1e-12 of the squared edge scale)
  int components = 0;            ///< connected through shared vertices
  int euler = 0;                 ///< V - E + F over referenced vertices
  bool closed = false;           ///< no boundary edges
  bool manifold = false;         ///< no non-manifold edges or vertices
  bool oriented = false;         ///< manifold and consistently oriented
  double area = 0;               ///< mm²
  double volume = 0;             ///< mm³, signed (divergence theorem; meaningful when closed)
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  double min_edge = 0, mean_edge = 0, max_edge = 0;
};

/// @param[in] V #V by 3 positions (mm)
/// @param[in] F #F by 3 indices (must be in range: see io::validate_mesh)
MeshStats mesh_stats(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

/// Number of pairs of faces that intersect other than at shared vertices or edges, counted
/// up to `limit` (CGAL Polygon Mesh Processing on an exact-predicates kernel). Faces that a
/// halfedge structure cannot hold (at non-manifold edges) are left out of the test.
int count_self_intersections(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, int limit = 1000);

}  // namespace hand::mesh
