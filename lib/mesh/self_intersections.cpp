// CGAL lives here and in the other CGAL translation units of lib/mesh only.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <iterator>
#include <vector>

#include "hand/mesh/mesh_stats.h"

namespace hand::mesh {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Face = SurfaceMesh::Face_index;

// Stops the search once `limit` pairs were found.
struct LimitReached {};
struct CountingOutput {
  int* count;
  int limit;
  CountingOutput& operator*() { return *this; }
  CountingOutput& operator++() { return *this; }
  CountingOutput operator++(int) { return *this; }
  CountingOutput& operator=(const std::pair<Face, Face>&) {
    if (++*count >= limit) throw LimitReached();
    return *this;
  }
};
}  // namespace

int count_self_intersections(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, int limit) {
  SurfaceMesh m;
  std::vector<SurfaceMesh::Vertex_index> vh(V.rows());
  for (int i = 0; i < V.rows(); ++i) vh[i] = m.add_vertex(Point(V(i, 0), V(i, 1), V(i, 2)));
  // Faces a halfedge structure cannot hold (non-manifold) are left out of the test.
  for (int f = 0; f < F.rows(); ++f) m.add_face(vh[F(f, 0)], vh[F(f, 1)], vh[F(f, 2)]);
  int count = 0;
  try {
    CGAL::Polygon_mesh_processing::self_intersections(m, CountingOutput{&count, limit});
  } catch (const LimitReached&) {
  }
  return count;
}

}  // namespace hand::mesh
