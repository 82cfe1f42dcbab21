// Repair of scanned surfaces with CGAL Polygon Mesh Processing (CGAL lives in lib/mesh only).
#include "hand/mesh/repair.h"

#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/stitch_borders.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Side_of_triangle_mesh.h>

#include <iterator>
#include <map>

#include "hand/core/error.h"
#include "hand/mesh/mesh_query.h"
#include "surface_mesh.h"

namespace hand::mesh {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using detail::SurfaceMesh;
using Point = SurfaceMesh::Point;
using Face = SurfaceMesh::Face_index;
using Halfedge = SurfaceMesh::Halfedge_index;

// The soup cleaned and oriented, as a halfedge mesh.
SurfaceMesh from_soup(const TriMesh& in, RepairSummary& s) {
  std::vector<Point> points;
  for (Eigen::Index i = 0; i < in.V.rows(); ++i) points.emplace_back(in.V(i, 0), in.V(i, 1), in.V(i, 2));
  std::vector<std::vector<std::size_t>> polygons;
  for (Eigen::Index f = 0; f < in.F.rows(); ++f)
    polygons.push_back({std::size_t(in.F(f, 0)), std::size_t(in.F(f, 1)), std::size_t(in.F(f, 2))});
  const std::size_t np = points.size(), nf = polygons.size();
  PMP::repair_polygon_soup(points, polygons);
  s.soup_fixes = static_cast<int>((np - points.size()) + (nf - polygons.size()));
  SurfaceMesh before;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, before);
  const bool was_manifold = PMP::is_polygon_soup_a_polygon_mesh(polygons);
  s.reoriented = !PMP::orient_polygon_soup(points, polygons) || !was_manifold;
  SurfaceMesh sm;
  PMP::polygon_soup_to_polygon_mesh(points, polygons, sm);
  return sm;
}

double cycle_length(const SurfaceMesh& sm, Halfedge h) {
  double l = 0;
  for (Halfedge c : CGAL::halfedges_around_face(h, sm))
    l += std::sqrt(CGAL::squared_distance(sm.point(sm.source(c)), sm.point(sm.target(c))));
  return l;
}

void fill_holes(SurfaceMesh& sm, const RepairOptions& o, RepairSummary& s) {
  std::vector<Halfedge> cycles;
  PMP::extract_boundary_cycles(sm, std::back_inserter(cycles));
  for (Halfedge h : cycles) {
    const double l = cycle_length(sm, h);
    if (l > o.max_hole_mm) {
      ++s.holes_left;
      s.largest_hole_left_mm = std::max(s.largest_hole_left_mm, l);
      continue;
    }
    std::vector<Face> faces;
    std::vector<SurfaceMesh::Vertex_index> vertices;
    PMP::triangulate_and_refine_hole(sm, h, std::back_inserter(faces), std::back_inserter(vertices));
    ++s.holes_filled;
  }
}

// Keeps the closed component enclosing most points (else the largest) and orients it outward.
void keep_enclosing(SurfaceMesh& sm, const std::vector<Eigen::Vector3d>& inside, RepairSummary& s) {
  auto comp = sm.add_property_map<Face, std::size_t>("f:component", 0).first;
  const std::size_t n = PMP::connected_components(sm, comp);
  s.components = static_cast<int>(n);
  std::vector<int> faces(n, 0), enclosed(n, 0);
  for (Face f : sm.faces()) ++faces[comp[f]];
  if (n > 1 && !inside.empty())
    for (std::size_t c = 0; c < n; ++c) {
      SurfaceMesh part = sm;
      auto pc = part.property_map<Face, std::size_t>("f:component").first;
      PMP::keep_connected_components(part, std::vector<std::size_t>{c}, pc);
      if (!CGAL::is_closed(part)) continue;
      CGAL::Side_of_triangle_mesh<SurfaceMesh, SurfaceMesh::Point::R> side(part);
      for (const Eigen::Vector3d& p : inside) enclosed[c] += side(Point(p.x(), p.y(), p.z())) == CGAL::ON_BOUNDED_SIDE;
    }
  std::size_t best = 0;
  for (std::size_t c = 1; c < n; ++c)
    if (enclosed[c] > enclosed[best] || (enclosed[c] == enclosed[best] && faces[c] > faces[best])) best = c;
  if (n > 1) {
    PMP::keep_connected_components(sm, std::vector<std::size_t>{best}, comp);
    s.components_dropped = static_cast<int>(n - 1);
    sm.collect_garbage();
  }
  sm.remove_property_map(comp);
  if (CGAL::is_closed(sm) && !PMP::is_outward_oriented(sm)) {
    PMP::reverse_face_orientations(sm);
    s.reoriented = true;
  }
}

}  // namespace

TriMesh repair_surface(const TriMesh& in, const std::vector<Eigen::Vector3d>& inside, const RepairOptions& o,
                       const std::string& what, RepairSummary* summary) {
  RepairSummary s;
  s.input_faces = static_cast<int>(in.F.rows());
  io::validate_mesh(in.V, in.F, what);
  SurfaceMesh sm = from_soup(in, s);
  s.stitched = static_cast<int>(PMP::stitch_borders(sm));
  fill_holes(sm, o, s);
  keep_enclosing(sm, inside, s);
  if (sm.number_of_faces() == 0) throw Error(what, "nothing left after repair");
  sm.collect_garbage();
  TriMesh out;
  out.V.resize(sm.number_of_vertices(), 3);
  for (auto v : sm.vertices()) out.V.row(v.idx()) << sm.point(v).x(), sm.point(v).y(), sm.point(v).z();
  out.F.resize(sm.number_of_faces(), 3);
  for (Face f : sm.faces()) {
    int k = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) out.F(f.idx(), k++) = static_cast<int>(v.idx());
  }
  if (in.face_labels.size() == in.F.rows()) {
    const MeshQuery q(in.V, in.F, what);
    out.face_labels.resize(out.F.rows());
    for (Eigen::Index f = 0; f < out.F.rows(); ++f) {
      const Eigen::Vector3d c = (out.V.row(out.F(f, 0)) + out.V.row(out.F(f, 1)) + out.V.row(out.F(f, 2))) / 3.0;
      out.face_labels[f] = in.face_labels[q.closest(c).face];
    }
  }
  s.output_faces = static_cast<int>(out.F.rows());
  if (summary) *summary = s;
  return out;
}

}  // namespace hand::mesh
