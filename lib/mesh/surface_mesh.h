#pragma once
// Private to lib/mesh (the CGAL module): our TriMesh as a CGAL Surface_mesh.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>

#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/mesh_io.h"

namespace hand::mesh::detail {

using SurfaceMesh = CGAL::Surface_mesh<CGAL::Exact_predicates_inexact_constructions_kernel::Point_3>;

/// Throws hand::Error(what, ...) naming the first face a halfedge structure cannot hold.
inline SurfaceMesh to_surface_mesh(const TriMesh& m, const std::string& what) {
  using Point = SurfaceMesh::Point;
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> vh(m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) vh[i] = sm.add_vertex(Point(m.V(i, 0), m.V(i, 1), m.V(i, 2)));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    if (sm.add_face(vh[m.F(f, 0)], vh[m.F(f, 1)], vh[m.F(f, 2)]) == SurfaceMesh::null_face())
      throw Error(what, "face " + std::to_string(f) + " cannot be added to a manifold surface (non-manifold or "
                        "misoriented edge)");
  return sm;
}

}  // namespace hand::mesh::detail
