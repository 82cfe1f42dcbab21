// Point-to-surface distances on a CGAL AABB tree of triangles (CGAL lives in lib/mesh only).
#include "hand/mesh/surface_distance.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "triangle_tree.h"

namespace hand::mesh {
namespace {

using detail::Point;
using detail::TriangleTree;

void distances(const TriangleTree& t, const Eigen::MatrixXd& P, Eigen::VectorXd& D) {
  D.resize(P.rows());
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, P.rows(), 256),
                    [&](const tbb::blocked_range<Eigen::Index>& r) {
                      for (Eigen::Index i = r.begin(); i != r.end(); ++i)
                        D[i] = std::sqrt(t.tree.squared_distance(Point(P(i, 0), P(i, 1), P(i, 2))));
                    });
}

// Referenced vertices, then (optionally) face centroids.
Eigen::MatrixXd samples(const TriMesh& m, bool centroids) {
  std::vector<char> used(m.V.rows(), 0);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) used[m.F(f, k)] = 1;
  const Eigen::Index nv = std::count(used.begin(), used.end(), 1);
  Eigen::MatrixXd S(nv + (centroids ? m.F.rows() : 0), 3);
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    if (used[i]) S.row(n++) = m.V.row(i);
  if (centroids)
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      S.row(n++) = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3.0;
  return S;
}

DirectedDistance directed(const Eigen::VectorXd& d) {
  DirectedDistance r;
  r.samples = static_cast<int>(d.size());
  if (d.size() == 0) return r;
  r.mean = d.mean();
  r.rms = std::sqrt(d.squaredNorm() / d.size());
  r.max = d.maxCoeff();
  return r;
}

}  // namespace

void point_mesh_distances(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                          const Eigen::MatrixXd& P, Eigen::VectorXd& D) {
  if (P.cols() != 3) throw Error("point_mesh_distances: P must be #P by 3");
  if (!P.allFinite()) throw Error("point_mesh_distances: a query point is not finite");
  TriangleTree t;
  detail::build_triangle_tree(V, F, "point_mesh_distances", t);
  distances(t, P, D);
}

SurfaceDistance surface_distance(const TriMesh& a, const TriMesh& b,
                                 const SurfaceDistanceOptions& options) {
  TriangleTree ta, tb;
  detail::build_triangle_tree(a.V, a.F, "surface_distance: mesh A", ta);
  detail::build_triangle_tree(b.V, b.F, "surface_distance: mesh B", tb);
  Eigen::VectorXd dab, dba;
  distances(tb, samples(a, options.face_centroids), dab);
  distances(ta, samples(b, options.face_centroids), dba);
  SurfaceDistance r;
  r.a_to_b = directed(dab);
  r.b_to_a = directed(dba);
  const double n = static_cast<double>(dab.size() + dba.size());
  r.mean = (dab.sum() + dba.sum()) / n;
  r.rms = std::sqrt((dab.squaredNorm() + dba.squaredNorm()) / n);
  r.hausdorff = std::max(r.a_to_b.max, r.b_to_a.max);
  return r;
}

namespace detail {

void build_triangle_tree(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what,
                         TriangleTree& t) {
  io::validate_mesh(V, F, what);
  if (F.rows() == 0) throw Error(what + ": the mesh has no faces");
  t.triangles.reserve(F.rows());
  t.face_of.reserve(F.rows());
  auto pt = [&V](int i) { return Point(V(i, 0), V(i, 1), V(i, 2)); };
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    detail::Triangle tri(pt(F(f, 0)), pt(F(f, 1)), pt(F(f, 2)));
    // A zero-area face has no well-defined projection; its points lie on its edges, which
    // in a mesh without boundary belong to neighbouring faces as well.
    if (tri.is_degenerate()) continue;
    t.triangles.push_back(tri);
    t.face_of.push_back(static_cast<int>(f));
  }
  if (t.triangles.empty()) throw Error(what + ": every face is degenerate (zero area)");
  t.tree.rebuild(t.triangles.cbegin(), t.triangles.cend());
  // Build the hierarchy and the search hint structure now: queries from several threads
  // are then read-only (CGAL builds both lazily on the first query otherwise).
  t.tree.build();
  t.tree.accelerate_distance_queries();
}

}  // namespace detail
}  // namespace hand::mesh
