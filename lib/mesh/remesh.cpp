// Graded region remeshing with CGAL's isotropic remeshing (CGAL lives in lib/mesh only).
#include "hand/mesh/remesh.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/angle_and_area_smoothing.h>
#include <CGAL/Polygon_mesh_processing/remesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Count_stop_predicate.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/mesh/mesh_query.h"
#include "surface_mesh.h"
#include "triangle_tree.h"

namespace hand::mesh {
namespace {

namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using detail::SurfaceMesh;
using detail::to_surface_mesh;
using Face = SurfaceMesh::Face_index;
using Edge = SurfaceMesh::Edge_index;
using Vertex = SurfaceMesh::Vertex_index;

// Patch ids: crease labels keep theirs (> 0); band k is kBand + k; the coarse rest kBand + n + 1.
constexpr int kBand = 1 << 20;

TriMesh to_trimesh(SurfaceMesh& sm, SurfaceMesh::Property_map<Face, int>* patch) {
  sm.collect_garbage();
  TriMesh m;
  m.V.resize(sm.number_of_vertices(), 3);
  for (Vertex v : sm.vertices()) {
    const Point& p = sm.point(v);
    m.V.row(v.idx()) << p.x(), p.y(), p.z();
  }
  m.F.resize(sm.number_of_faces(), 3);
  if (patch) m.face_labels.resize(sm.number_of_faces());
  for (Face f : sm.faces()) {
    int k = 0;
    for (Vertex v : CGAL::vertices_around_face(sm.halfedge(f), sm)) m.F(f.idx(), k++) = v.idx();
    if (patch) m.face_labels[f.idx()] = (*patch)[f] < kBand ? (*patch)[f] : 0;
  }
  return m;
}

// Edge-collapse simplification to at most `faces` faces; labels from the nearest input face.
TriMesh simplify(const TriMesh& in, int faces) {
  SurfaceMesh sm = to_surface_mesh(in, "remesh_regions");
  namespace SMS = CGAL::Surface_mesh_simplification;
  SMS::Count_stop_predicate<SurfaceMesh> stop(static_cast<std::size_t>(faces) * 3 / 2);
  SMS::edge_collapse(sm, stop);
  TriMesh out = to_trimesh(sm, nullptr);
  if (in.face_labels.size() == in.F.rows()) {
    const MeshQuery q(in.V, in.F, "remesh_regions");
    out.face_labels.resize(out.F.rows());
    for (Eigen::Index f = 0; f < out.F.rows(); ++f) {
      const Eigen::Vector3d c = (out.V.row(out.F(f, 0)) + out.V.row(out.F(f, 1)) + out.V.row(out.F(f, 2))) / 3.0;
      out.face_labels[f] = in.face_labels[q.closest(c).face];
    }
  }
  return out;
}

// Band targets fine·r^k below coarse, and the distance from the fine region where each ends.
void bands(const RemeshOptions& o, std::vector<double>& target, std::vector<double>& reach) {
  target.clear();
  reach.clear();
  if (!(o.grading > 1)) return;
  double t = o.fine_mm * o.grading, d = 0;
  for (; t < o.coarse_mm * 0.9 && target.size() < 16; t *= o.grading) {
    d += 1.5 * t;
    target.push_back(t);
    reach.push_back(d);
  }
}

// Each face's patch: its label when > 0, else its band by centroid distance to the fine faces.
std::vector<int> patches(const TriMesh& m, const std::vector<double>& reach) {
  const Eigen::Index n = m.F.rows();
  std::vector<int> p(n, kBand + static_cast<int>(reach.size()) + 1);
  std::vector<int> fine;
  for (Eigen::Index f = 0; f < n; ++f)
    if (m.face_labels.size() == n && m.face_labels[f] > 0) {
      p[f] = m.face_labels[f];
      fine.push_back(static_cast<int>(f));
    }
  if (fine.empty() || reach.empty()) return p;
  Eigen::MatrixXi Ff(fine.size(), 3);
  for (std::size_t i = 0; i < fine.size(); ++i) Ff.row(i) = m.F.row(fine[i]);
  const MeshQuery q(m.V, Ff, "remesh_regions: fine faces");
  for (Eigen::Index f = 0; f < n; ++f) {
    if (p[f] < kBand) continue;
    const Eigen::Vector3d c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3.0;
    const double d = q.distance(c);
    for (std::size_t k = 0; k < reach.size(); ++k)
      if (d < reach[k]) {
        p[f] = kBand + static_cast<int>(k) + 1;
        break;
      }
  }
  return p;
}

void mark_patch_borders(const SurfaceMesh& sm, const SurfaceMesh::Property_map<Face, int>& patch,
                        SurfaceMesh::Property_map<Edge, bool>& constrained) {
  for (Edge e : sm.edges()) {
    const auto h = sm.halfedge(e);
    const Face a = sm.face(h), b = sm.face(sm.opposite(h));
    constrained[e] = a == SurfaceMesh::null_face() || b == SurfaceMesh::null_face() || patch[a] != patch[b];
  }
}

// CGAL's isotropic remeshing of `faces` at `target`, patch borders constrained but free to
// be collapsed and to slide along themselves.
void remesh_faces(SurfaceMesh& sm, const std::vector<Face>& faces, double target, int iterations,
                  SurfaceMesh::Property_map<Face, int>& patch, SurfaceMesh::Property_map<Edge, bool>& constrained) {
  PMP::isotropic_remeshing(faces, target, sm,
                           PMP::parameters::number_of_iterations(iterations)
                               .edge_is_constrained_map(constrained)
                               .face_patch_map(patch)
                               .protect_constraints(false)
                               .collapse_constraints(true)
                               .relax_constraints(true));
  sm.collect_garbage();
}

// One stage: the faces of patches in [lo, hi] at `target`.
void remesh_stage(SurfaceMesh& sm, SurfaceMesh::Property_map<Face, int>& patch,
                  SurfaceMesh::Property_map<Edge, bool>& constrained, int lo, int hi, double target, int iterations) {
  std::vector<Face> faces;
  for (Face f : sm.faces())
    if (patch[f] >= lo && patch[f] <= hi) faces.push_back(f);
  if (faces.empty()) return;
  mark_patch_borders(sm, patch, constrained);
  remesh_faces(sm, faces, target, iterations, patch, constrained);
}

Point face_centroid(const SurfaceMesh& sm, Face f) {
  double x = 0, y = 0, z = 0;
  for (Vertex v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
    x += sm.point(v).x() / 3;
    y += sm.point(v).y() / 3;
    z += sm.point(v).z() / 3;
  }
  return Point(x, y, z);
}

// Where the coarse result folds through itself (two sheets of skin close together, such as
// in the webs between fingers), the faces within `radius` of the crossing faces are
// remeshed again at half the size, up to `rounds` times. Returns the faces remeshed.
int repair_self_intersections(SurfaceMesh& sm, SurfaceMesh::Property_map<Face, int>& patch,
                              SurfaceMesh::Property_map<Edge, bool>& constrained, double size, int iterations,
                              int rounds) {
  int repaired = 0;
  for (int round = 0; round < rounds; ++round) {
    std::vector<std::pair<Face, Face>> pairs;
    PMP::self_intersections(sm, std::back_inserter(pairs));
    if (pairs.empty()) break;
    size *= 0.5;
    std::vector<Point> centres;
    for (const auto& [a, b] : pairs)
      for (Face f : {a, b}) centres.push_back(face_centroid(sm, f));
    const double r2 = 16 * size * size + 9.0;  // 4 new edges, at least 3 mm
    for (Face f : sm.faces()) {
      const Point c = face_centroid(sm, f);
      for (const Point& q : centres)
        if (CGAL::squared_distance(c, q) < r2) {
          patch[f] = -patch[f] - 1;  // marked: remeshed now, label restored below
          ++repaired;
          break;
        }
    }
    mark_patch_borders(sm, patch, constrained);
    std::vector<Face> faces;
    for (Face f : sm.faces())
      if (patch[f] < 0) faces.push_back(f);
    remesh_faces(sm, faces, size, iterations, patch, constrained);
    for (Face f : sm.faces())
      if (patch[f] < 0) patch[f] = -patch[f] - 1;
  }
  return repaired;
}

}  // namespace

double min_triangle_angle(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  double best = 180;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = V.row(F(f, k)), b = V.row(F(f, (k + 1) % 3)), c = V.row(F(f, (k + 2) % 3));
      const Eigen::Vector3d u = b - a, v = c - a;
      const double nu = u.norm(), nv = v.norm();
      if (!(nu > 0 && nv > 0)) continue;
      const double ang = std::acos(std::clamp(u.dot(v) / (nu * nv), -1.0, 1.0)) * 180 / M_PI;
      best = std::min(best, ang);
    }
  return best;
}

TriMesh remesh_regions(const TriMesh& input, const RemeshOptions& o, RemeshSummary* summary) {
  Timer timer;
  io::validate_mesh(input.V, input.F, "remesh_regions");
  if (!(o.coarse_mm > 0) || !(o.fine_mm > 0) || o.iterations < 1)
    throw Error("remesh_regions: target lengths must be positive and iterations at least 1");
  RemeshSummary s;
  s.input_faces = static_cast<int>(input.F.rows());
  const TriMesh in = input.F.rows() > o.max_input_faces ? simplify(input, o.max_input_faces) : input;
  s.simplified_faces = static_cast<int>(in.F.rows());

  std::vector<double> target, reach;
  bands(o, target, reach);
  const std::vector<int> p = patches(in, reach);
  SurfaceMesh sm = to_surface_mesh(in, "remesh_regions");
  auto patch = sm.add_property_map<Face, int>("f:patch", 0).first;
  auto constrained = sm.add_property_map<Edge, bool>("e:constrained", false).first;
  for (Face f : sm.faces()) patch[f] = p[f.idx()];

  remesh_stage(sm, patch, constrained, 1, kBand - 1, o.fine_mm, o.iterations);
  for (std::size_t k = 0; k < target.size(); ++k)
    remesh_stage(sm, patch, constrained, kBand + int(k) + 1, kBand + int(k) + 1, target[k], o.iterations);
  remesh_stage(sm, patch, constrained, kBand + int(target.size()) + 1, kBand + int(target.size()) + 1, o.coarse_mm,
               o.iterations);
  s.stages = static_cast<int>(target.size()) + 2;
  // Where regions meet (the corners of a crease band) the stages leave a few thin triangles:
  // CGAL's angle smoothing, projected onto the input, evens them out without moving sizes.
  PMP::angle_and_area_smoothing(sm, PMP::parameters::number_of_iterations(o.smoothing_iterations)
                                        .use_angle_smoothing(true)
                                        .use_area_smoothing(false)
                                        .use_safety_constraints(true)
                                        .do_project(true));
  s.repaired_faces = repair_self_intersections(sm, patch, constrained, o.coarse_mm, o.iterations, 4);

  TriMesh out = to_trimesh(sm, &patch);
  if (input.face_labels.size() != input.F.rows()) out.face_labels.resize(0);
  s.output_faces = static_cast<int>(out.F.rows());
  s.output_vertices = static_cast<int>(out.V.rows());
  s.min_angle_deg = min_triangle_angle(out.V, out.F);
  double sum[2] = {0, 0};
  int cnt[2] = {0, 0};
  for (Eigen::Index f = 0; f < out.F.rows(); ++f) {
    const int fine = out.face_labels.size() == out.F.rows() && out.face_labels[f] > 0;
    for (int k = 0; k < 3; ++k) sum[fine] += (out.V.row(out.F(f, k)) - out.V.row(out.F(f, (k + 1) % 3))).norm();
    cnt[fine] += 3;
  }
  s.mean_edge_coarse = cnt[0] ? sum[0] / cnt[0] : 0;
  s.mean_edge_fine = cnt[1] ? sum[1] / cnt[1] : 0;
  s.seconds = timer.seconds();
  if (summary) *summary = s;
  return out;
}

}  // namespace hand::mesh
