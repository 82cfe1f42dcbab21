// Closest points and inside tests on a CGAL AABB tree (CGAL lives in lib/mesh only).
#include "hand/mesh/mesh_query.h"

#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <mutex>
#include <vector>

#include "triangle_tree.h"

namespace hand::mesh {

using detail::Point;

using SurfaceMesh = CGAL::Surface_mesh<Point>;
using Side = CGAL::Side_of_triangle_mesh<SurfaceMesh, detail::Kernel>;

struct MeshQuery::Impl {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  detail::TriangleTree t;
  // Inside tests need CGAL's own tree over a Surface_mesh: built on first use.
  std::once_flag side_once;
  SurfaceMesh sm;
  std::unique_ptr<Side> side;
  const Side& inside_test() {
    std::call_once(side_once, [this] {
      std::vector<SurfaceMesh::Vertex_index> vh(V.rows());
      for (Eigen::Index i = 0; i < V.rows(); ++i) vh[i] = sm.add_vertex(Point(V(i, 0), V(i, 1), V(i, 2)));
      for (Eigen::Index f = 0; f < F.rows(); ++f) sm.add_face(vh[F(f, 0)], vh[F(f, 1)], vh[F(f, 2)]);
      side = std::make_unique<Side>(sm);
    });
    return *side;
  }
};

MeshQuery::MeshQuery(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what)
    : impl_(std::make_unique<Impl>()) {
  impl_->V = V;
  impl_->F = F;
  detail::build_triangle_tree(impl_->V, impl_->F, what, impl_->t);
}
MeshQuery::~MeshQuery() = default;
MeshQuery::MeshQuery(MeshQuery&&) noexcept = default;
MeshQuery& MeshQuery::operator=(MeshQuery&&) noexcept = default;

namespace {
// Barycentric coordinates of p (on or near triangle a b c), clamped to the triangle.
Eigen::Vector3d barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
  const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = p - a;
  const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1);
  const double d20 = v2.dot(v0), d21 = v2.dot(v1), den = d00 * d11 - d01 * d01;
  if (!(std::abs(den) > 0)) return Eigen::Vector3d(1, 0, 0);
  const double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
  Eigen::Vector3d l(1 - v - w, v, w);
  l = l.cwiseMax(0.0);
  return l / l.sum();
}
}  // namespace

ClosestPoint MeshQuery::closest(const Eigen::Vector3d& p) const {
  const auto hit = impl_->t.tree.closest_point_and_primitive(Point(p.x(), p.y(), p.z()));
  ClosestPoint r;
  r.face = impl_->t.face_of[impl_->t.index(hit.second)];
  r.point = Eigen::Vector3d(hit.first.x(), hit.first.y(), hit.first.z());
  r.distance = (p - r.point).norm();
  const auto& V = impl_->V;
  const auto f = impl_->F.row(r.face);
  r.barycentric = barycentric(r.point, V.row(f(0)).transpose(), V.row(f(1)).transpose(),
                              V.row(f(2)).transpose());
  return r;
}

double MeshQuery::distance(const Eigen::Vector3d& p) const {
  return std::sqrt(impl_->t.tree.squared_distance(Point(p.x(), p.y(), p.z())));
}

bool MeshQuery::inside(const Eigen::Vector3d& p) const {
  return impl_->inside_test()(Point(p.x(), p.y(), p.z())) == CGAL::ON_BOUNDED_SIDE;
}

}  // namespace hand::mesh
