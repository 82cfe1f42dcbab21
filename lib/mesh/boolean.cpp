// Unions by CGAL corefinement (CGAL lives in lib/mesh only).
#include "hand/mesh/boolean.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/corefinement.h>
#include <CGAL/Polygon_mesh_processing/intersection.h>
#include <CGAL/Surface_mesh.h>

#include <numeric>

#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/mesh/mesh_query.h"
#include "surface_mesh.h"

namespace hand::mesh {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using detail::SurfaceMesh;
using Vertex = SurfaceMesh::Vertex_index;

SurfaceMesh closed_surface_mesh(const TriMesh& m, const std::string& what) {
  io::validate_mesh(m.V, m.F, what);
  SurfaceMesh sm = detail::to_surface_mesh(m, what);
  if (!CGAL::is_closed(sm)) throw Error(what, "not closed (a union needs closed surfaces)");
  return sm;
}

void append(const SurfaceMesh& sm, std::vector<Eigen::Vector3d>& V, std::vector<Eigen::Vector3i>& F) {
  std::vector<int> index(sm.number_of_vertices() + sm.number_of_removed_vertices(), -1);
  for (Vertex v : sm.vertices()) {
    index[v.idx()] = static_cast<int>(V.size());
    const Point& p = sm.point(v);
    V.emplace_back(p.x(), p.y(), p.z());
  }
  for (auto f : sm.faces()) {
    Eigen::Vector3i t;
    int k = 0;
    for (Vertex v : CGAL::vertices_around_face(sm.halfedge(f), sm)) t[k++] = index[v.idx()];
    F.push_back(t);
  }
}

int find(std::vector<int>& up, int i) {
  while (up[i] != i) i = up[i] = up[up[i]];
  return i;
}

}  // namespace

TriMesh mesh_union(const std::vector<TriMesh>& parts, const std::vector<std::string>& names, Eigen::VectorXi& part,
                   UnionSummary* summary) {
  Timer timer;
  UnionSummary s;
  const int n = static_cast<int>(parts.size());
  std::vector<SurfaceMesh> sm;
  sm.reserve(n);
  for (int i = 0; i < n; ++i) sm.push_back(closed_surface_mesh(parts[i], names.at(i)));
  std::vector<CGAL::Bbox_3> box(n);
  for (int i = 0; i < n; ++i) box[i] = PMP::bbox(sm[i]);
  std::vector<int> up(n);
  std::iota(up.begin(), up.end(), 0);
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (CGAL::do_overlap(box[i], box[j]) && PMP::do_intersect(sm[i], sm[j])) {
        s.overlapping.emplace_back(i, j);
        up[find(up, j)] = find(up, i);
      }
  std::vector<Eigen::Vector3d> V;
  std::vector<Eigen::Vector3i> F;
  std::vector<int> face_part;
  for (int i = 0; i < n; ++i) {
    if (find(up, i) != i) continue;
    std::vector<int> group = {i};
    for (int j = i + 1; j < n; ++j)
      if (find(up, j) == i) group.push_back(j);
    SurfaceMesh acc = sm[i];
    for (std::size_t g = 1; g < group.size(); ++g) {
      const int j = group[g];
      SurfaceMesh other = sm[j], out;
      bool ok = false;
      try {
        ok = PMP::corefine_and_compute_union(acc, other, out,
                                             PMP::parameters::throw_on_self_intersection(true),
                                             PMP::parameters::throw_on_self_intersection(true));
      } catch (const std::exception& e) {
        throw Error(names[j], std::string("union with ") + names[i] + " failed: " + e.what());
      }
      if (!ok) throw Error(names[j], "union with " + names[i] + " failed (the result would not bound a volume)");
      acc = std::move(out);
    }
    s.merged_groups += group.size() > 1;
    const std::size_t first = F.size();
    append(acc, V, F);
    face_part.resize(F.size(), i);
    if (group.size() == 1) continue;
    // A welded face lies on the member nearest its centroid (distance 0 on its own part).
    std::vector<MeshQuery> q;
    for (int j : group) q.emplace_back(parts[j].V, parts[j].F, names[j]);
    for (std::size_t f = first; f < F.size(); ++f) {
      const Eigen::Vector3d c = (V[F[f][0]] + V[F[f][1]] + V[F[f][2]]) / 3.0;
      double best = 1e300;
      for (std::size_t g = 0; g < group.size(); ++g) {
        const double d = q[g].distance(c);
        if (d < best - 1e-9) {
          best = d;
          face_part[f] = group[g];
        }
      }
    }
  }
  TriMesh m;
  m.V.resize(V.size(), 3);
  for (std::size_t i = 0; i < V.size(); ++i) m.V.row(i) = V[i];
  m.F.resize(F.size(), 3);
  for (std::size_t i = 0; i < F.size(); ++i) m.F.row(i) = F[i];
  part = Eigen::Map<Eigen::VectorXi>(face_part.data(), face_part.size());
  s.seconds = timer.seconds();
  if (summary) *summary = s;
  return m;
}

}  // namespace hand::mesh
