#include "hand/mesh/voxelize.h"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/LU>
#include <cmath>

#include "hand/core/error.h"
#include "hand/mesh/mesh_stats.h"

namespace hand::mesh {
namespace {
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
}  // namespace

std::size_t voxelize(const TriMesh& m, Volume& grid, float label) {
  MeshStats s = mesh_stats(m.V, m.F);
  if (!s.closed) throw Error("voxelize: the mesh is not closed (" + std::to_string(s.boundary_edges) +
                             " boundary edges): its inside is undefined");
  SurfaceMesh sm;
  std::vector<SurfaceMesh::Vertex_index> vh(m.V.rows());
  for (int i = 0; i < m.V.rows(); ++i) vh[i] = sm.add_vertex(Point(m.V(i, 0), m.V(i, 1), m.V(i, 2)));
  for (int f = 0; f < m.F.rows(); ++f) sm.add_face(vh[m.F(f, 0)], vh[m.F(f, 1)], vh[m.F(f, 2)]);
  CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel> inside(sm);

  // Index range of the mesh's bounding box.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (int c = 0; c < 8; ++c) {
    Eigen::Vector3d corner((c & 1) ? s.hi.x() : s.lo.x(), (c & 2) ? s.hi.y() : s.lo.y(),
                           (c & 4) ? s.hi.z() : s.lo.z());
    Eigen::Vector3d ijk = grid.continuous_index(corner);
    lo = lo.cwiseMin(ijk);
    hi = hi.cwiseMax(ijk);
  }
  Eigen::Vector3i a, b;
  for (int d = 0; d < 3; ++d) {
    a[d] = std::max(0, static_cast<int>(std::floor(lo[d])));
    b[d] = std::min(grid.dims[d] - 1, static_cast<int>(std::ceil(hi[d])));
  }
  std::size_t n = 0;
  for (int k = a.z(); k <= b.z(); ++k)
    for (int j = a.y(); j <= b.y(); ++j)
      for (int i = a.x(); i <= b.x(); ++i) {
        Eigen::Vector3d p = grid.world(i, j, k);
        if (inside(Point(p.x(), p.y(), p.z())) == CGAL::ON_BOUNDED_SIDE) {
          grid.at(i, j, k) = label;
          ++n;
        }
      }
  return n;
}

double dice(const Volume& a, float la, const Volume& b, float lb) {
  if (a.dims != b.dims) throw Error("dice: volumes of different dims");
  std::size_t na = 0, nb = 0, both = 0;
  for (std::size_t v = 0; v < a.size(); ++v) {
    bool x = a.data[v] == la, y = b.data[v] == lb;
    na += x;
    nb += y;
    both += x && y;
  }
  return na + nb == 0 ? 1.0 : 2.0 * both / static_cast<double>(na + nb);
}

}  // namespace hand::mesh
