// Convex hulls by CGAL (CGAL lives in lib/mesh only).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

#include <Eigen/Dense>
#include <vector>

#include "hand/mesh/boolean.h"

namespace hand::mesh {

Eigen::MatrixXd convex_hull_planes(const Eigen::MatrixXd& P) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Point = Kernel::Point_3;
  if (P.rows() < 4) return Eigen::MatrixXd(0, 4);
  std::vector<Point> pts;
  pts.reserve(P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i) pts.emplace_back(P(i, 0), P(i, 1), P(i, 2));
  CGAL::Surface_mesh<Point> hull;
  CGAL::convex_hull_3(pts.begin(), pts.end(), hull);
  if (hull.number_of_faces() < 4) return Eigen::MatrixXd(0, 4);  // coplanar: no volume
  Eigen::MatrixXd H(hull.number_of_faces(), 4);
  int row = 0;
  for (auto f : hull.faces()) {
    Eigen::Vector3d c[3];
    int k = 0;
    for (auto v : CGAL::vertices_around_face(hull.halfedge(f), hull)) {
      const Point& p = hull.point(v);
      c[k++] = Eigen::Vector3d(p.x(), p.y(), p.z());
    }
    Eigen::Vector3d n = (c[1] - c[0]).cross(c[2] - c[0]);
    if (!(n.norm() > 0)) continue;
    n.normalize();
    H.row(row++) << n.transpose(), -n.dot(c[0]);
  }
  return H.topRows(row);
}

}  // namespace hand::mesh
