// CGAL lives here and in the other CGAL translation units of lib/mesh only.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <iterator>
#include <vector>

#include "hand/mesh/boolean.h"
#include "hand/mesh/mesh_stats.h"

namespace hand::mesh {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Face = SurfaceMesh::Face_index;

// Collects pairs (as input face indices) and stops the search once `limit` were found.
struct LimitReached {};
struct PairOutput {
  std::vector<std::pair<int, int>>* pairs;
  const std::vector<int>* input_face;
  std::size_t limit;
  PairOutput& operator*() { return *this; }
  PairOutput& operator++() { return *this; }
  PairOutput operator++(int) { return *this; }
  PairOutput& operator=(const std::pair<Face, Face>& p) {
    pairs->emplace_back((*input_face)[p.first.idx()], (*input_face)[p.second.idx()]);
    if (pairs->size() >= limit) throw LimitReached();
    return *this;
  }
};
}  // namespace

std::vector<std::pair<int, int>> self_intersecting_pairs(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                                         int limit) {
  SurfaceMesh m;
  std::vector<SurfaceMesh::Vertex_index> vh(V.rows());
  for (int i = 0; i < V.rows(); ++i) vh[i] = m.add_vertex(Point(V(i, 0), V(i, 1), V(i, 2)));
  // Faces a halfedge structure cannot hold (non-manifold) are left out of the test.
  std::vector<int> input_face;
  for (int f = 0; f < F.rows(); ++f)
    if (m.add_face(vh[F(f, 0)], vh[F(f, 1)], vh[F(f, 2)]) != SurfaceMesh::null_face()) input_face.push_back(f);
  std::vector<std::pair<int, int>> pairs;
  if (limit <= 0) return pairs;
  try {
    CGAL::Polygon_mesh_processing::self_intersections(
        m, PairOutput{&pairs, &input_face, static_cast<std::size_t>(limit)});
  } catch (const LimitReached&) {
  }
  return pairs;
}

int count_self_intersections(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, int limit) {
  return static_cast<int>(self_intersecting_pairs(V, F, limit).size());
}

}  // namespace hand::mesh
