// htet's stage, step by step (issue 13). Geometry queries go through hand::mesh, so that no
// CGAL header is compiled here.
#include "face_geometry.h"
#include "hand/tet/hand_tets.h"

#include <tbb/parallel_for.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <set>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/mesh/boolean.h"
#include "hand/mesh/mesh_query.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/repair.h"
#include "hand/mesh/surface_distance.h"
#include "hand/reg/align_skin.h"
#include "hand/tet/tet_stats.h"
#include "steps.h"

namespace hand::tet {
namespace {

using detail::face_centroid;
using detail::face_area;

using nlohmann::json;



void require_closed(const TriMesh& m, const std::string& what, bool one_component) {
  const mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  if (!s.closed || !s.manifold || !s.oriented)
    throw Error(what, std::string(!s.closed ? "not closed (" + std::to_string(s.boundary_edges) + " boundary edges)"
                                  : !s.manifold ? "not manifold (" + std::to_string(s.nonmanifold_edges) +
                                                      " non-manifold edges)"
                                                : "not consistently oriented") +
                          "; it cannot bound the soft tissue");
  if (one_component && s.components != 1)
    throw Error(what, std::to_string(s.components) + " components; the skin must be one closed surface");
}

// The skin as given when it is one closed, manifold, oriented surface; else repaired
// (mesh::repair_surface), with what was done in the figures and a warning.
TriMesh usable_skin(const HandTetInputs& in, const HandTetOptions& o, json& fig) {
  io::validate_mesh(in.skin.V, in.skin.F, in.skin_path);
  const mesh::MeshStats st = mesh::mesh_stats(in.skin.V, in.skin.F);
  if (st.closed && st.manifold && st.oriented && st.components == 1 && st.volume > 0) return in.skin;
  std::vector<Eigen::Vector3d> centres;
  for (const TriMesh& b : in.bones)
    if (b.V.rows() > 0) centres.push_back(b.V.colwise().mean().transpose());
  mesh::RepairSummary rs;
  TriMesh skin = mesh::repair_surface(in.skin, centres, o.repair, in.skin_path, &rs);
  fig["skin_repair"] = {{"soup_fixes", rs.soup_fixes},     {"reoriented", rs.reoriented},
                        {"stitched", rs.stitched},         {"holes_filled", rs.holes_filled},
                        {"holes_left", rs.holes_left},     {"largest_hole_left_mm", rs.largest_hole_left_mm},
                        {"components", rs.components},     {"components_dropped", rs.components_dropped}};
  log::warn(in.skin_path + ": repaired: " + std::to_string(rs.soup_fixes) + " duplicate or degenerate items, " +
            (rs.reoriented ? "reoriented, " : "") + std::to_string(rs.stitched) + " edges stitched, " +
            std::to_string(rs.holes_filled) + " holes filled, " + std::to_string(rs.components_dropped) +
            " components dropped");
  if (rs.holes_left > 0)
    throw Error(in.skin_path, "not closed after repair: " + std::to_string(rs.holes_left) +
                                  " holes longer than " + fixed(o.repair.max_hole_mm, 1) + " mm (the largest " +
                                  fixed(rs.largest_hole_left_mm, 1) + " mm; --max-hole)");
  return skin;
}

// The skin moved onto the scan's skin surface (reg::align_skin); the motion in the figures.
void align_to_scan(const HandTetInputs& in, TriMesh& skin, json& fig) {
  if (in.mri.empty()) throw Error(in.skin_path, "--align needs the neutral MRI scan");
  reg::SkinAlignSummary as;
  const Eigen::Isometry3d T = reg::align_skin(skin, in.mri, reg::SkinAlignOptions(), in.skin_path, &as);
  skin.V = (skin.V * T.linear().transpose()).rowwise() + T.translation().transpose();
  const Eigen::Quaterniond q(T.linear());
  fig["skin_alignment"] = {{"scan", in.mri_path},
                           {"threshold", as.threshold},
                           {"scan_skin_faces", as.scan_skin_faces},
                           {"rotation_deg", as.rotation_deg},
                           {"translation_mm", as.translation_mm},
                           {"mean_distance_before_mm", as.mean_before_mm},
                           {"mean_distance_after_mm", as.mean_after_mm},
                           {"icp_rms_mm", as.icp_rms_mm},
                           {"iterations", as.iterations},
                           {"status", as.status},
                           {"rotation", {q.w(), q.x(), q.y(), q.z()}},
                           {"translation", {T.translation().x(), T.translation().y(), T.translation().z()}}};
}

// Checks the inputs: meshes valid and closed, every bone with a rig joint or a parent, the
// rig matching the skeleton, every bone inside the skin.
void check_inputs(const HandTetInputs& in, const TriMesh& skin_mesh, const mesh::MeshQuery& skin) {
  require_closed(skin_mesh, in.skin_path, true);
  const rig::Skeleton& S = in.skeleton;
  if (in.bones.size() != S.bones.size()) throw Error(in.bones_dir, "bone list does not match the skeleton");
  int present = 0;
  for (std::size_t b = 0; b < S.bones.size(); ++b) {
    const TriMesh& m = in.bones[b];
    if (m.F.rows() == 0) continue;
    ++present;
    const std::string what = in.bones_dir + "/" + S.bones[b].name + ".obj";
    io::validate_mesh(m.V, m.F, what);
    require_closed(m, what, false);
    const int j = S.joint_of_child(static_cast<int>(b));
    if (j >= 0 && in.rig.joint_index(S.joints[j].name) < 0)
      throw Error(in.rig_path, "no joint '" + S.joints[j].name + "' for bone '" + S.bones[b].name + "'");
    for (Eigen::Index v = 0; v < m.V.rows(); ++v)
      if (!skin.inside(m.V.row(v).transpose()))
        throw Error(what, "vertex " + std::to_string(v) + " lies outside the skin " + in.skin_path);
  }
  if (present == 0) throw Error(in.bones_dir, "no bone meshes");
  for (const auto& j : S.joints)
    if (in.bones[j.child].F.rows() > 0 && in.rig.joint_index(j.name) < 0)
      throw Error(in.rig_path, "no joint '" + j.name + "' (the skeleton's joint of '" + S.bones[j.child].name + "')");
}

// The skin's crease labels: the input's, or computed from the rig. With input labels the
// automatic ones are computed too and their agreement reported (area shares).
Eigen::VectorXi crease_input(const HandTetInputs& in, const TriMesh& skin, const HandTetOptions& o, json& fig) {
  const bool labelled = skin.face_labels.size() == skin.F.rows() && skin.face_labels.maxCoeff() > 0;
  fig["creases_from"] = labelled && !o.auto_creases ? "input labels" : "rig";
  const Eigen::VectorXi automatic = auto_creases(skin, in.bones, in.skeleton, in.rig, o.crease_band_mm);
  if (!labelled) return automatic;
  double both = 0, given = 0, found = 0;
  for (Eigen::Index f = 0; f < skin.F.rows(); ++f) {
    const bool g = skin.face_labels[f] == kInputCrease || skin.face_labels[f] == kInputPalm, a = automatic[f] > 0;
    const double area = face_area(skin, f);
    given += g ? area : 0;
    found += a ? area : 0;
    both += g && a ? area : 0;
  }
  fig["auto_creases_vs_input"] = {{"input_area_mm2", given},
                                  {"auto_area_mm2", found},
                                  {"input_share_found", given > 0 ? both / given : 0},
                                  {"auto_share_in_input", found > 0 ? both / found : 0}};
  return o.auto_creases ? automatic : skin.face_labels;
}

// The skin remeshed by regions; checked closed, manifold, oriented; figures.
TriMesh outer_surface(const TriMesh& skin, const HandTetOptions& o, json& fig) {
  mesh::RemeshSummary rs;
  TriMesh outer = mesh::remesh_regions(skin, o.skin, &rs);
  Eigen::VectorXd dist;
  mesh::point_mesh_distances(skin.V, skin.F, outer.V, dist);
  const mesh::MeshStats os = mesh::mesh_stats(outer.V, outer.F);
  if (!os.closed || !os.manifold || !os.oriented)
    throw QualityError("the remeshed skin is not a closed oriented manifold (" + std::to_string(os.boundary_edges) +
                       " boundary, " + std::to_string(os.nonmanifold_edges) + " non-manifold edges)");
  fig["outer"] = {{"input_faces", rs.input_faces},         {"faces", rs.output_faces},
                  {"vertices", rs.output_vertices},        {"stages", rs.stages}, {"repaired_faces", rs.repaired_faces},
                  {"min_angle_deg", rs.min_angle_deg},     {"mean_edge_crease_mm", rs.mean_edge_fine},
                  {"mean_edge_other_mm", rs.mean_edge_coarse}, {"distance_to_input_mean_mm", dist.mean()},
                  {"distance_to_input_max_mm", dist.maxCoeff()},
                  {"closed_manifold_oriented", true}};
  return outer;
}

// Remeshed bones, welded where they overlap; face labels = bone index.
TriMesh inner_surface(const HandTetInputs& in, const HandTetOptions& o, json& fig) {
  const rig::Skeleton& S = in.skeleton;
  std::vector<int> bone;
  for (std::size_t b = 0; b < S.bones.size(); ++b)
    if (in.bones[b].F.rows() > 0) bone.push_back(static_cast<int>(b));
  std::vector<TriMesh> parts(bone.size());
  std::vector<std::string> names(bone.size());
  // Each bone at bone_mm, or at a quarter of its thinnest extent for small bones; a bone
  // whose remeshed surface still crosses itself keeps its input mesh.
  std::vector<char> kept(bone.size(), 0);
  tbb::parallel_for(std::size_t(0), bone.size(), [&](std::size_t i) {
    TriMesh m = in.bones[bone[i]];
    m.face_labels.resize(0);
    mesh::RemeshOptions ro;
    ro.grading = 0;
    const Eigen::Vector3d extent = m.V.colwise().maxCoeff() - m.V.colwise().minCoeff();
    ro.coarse_mm = std::min(o.bone_mm, extent.minCoeff() / 4);
    parts[i] = mesh::remesh_regions(m, ro);
    if (!mesh::self_intersecting_pairs(parts[i].V, parts[i].F, 1).empty()) {
      parts[i] = m;
      kept[i] = 1;
    }
    names[i] = in.bones_dir + "/" + S.bones[bone[i]].name + ".obj (remeshed)";
  });
  json kept_input = json::array();
  for (std::size_t i = 0; i < bone.size(); ++i)
    if (kept[i]) kept_input.push_back(S.bones[bone[i]].name);
  Eigen::VectorXi part;
  mesh::UnionSummary us;
  TriMesh inner = mesh::mesh_union(parts, names, part, &us);
  inner.face_labels.resize(part.size());
  for (Eigen::Index f = 0; f < part.size(); ++f) inner.face_labels[f] = bone[part[f]];
  json pairs = json::array();
  for (const auto& [a, b] : us.overlapping) pairs.push_back({S.bones[bone[a]].name, S.bones[bone[b]].name});
  fig["inner"] = {{"faces", inner.F.rows()},     {"vertices", inner.V.rows()},
                  {"overlapping_bones", pairs},  {"welded_groups", us.merged_groups},
                  {"kept_input_mesh", kept_input},
                  {"min_angle_deg", mesh::min_triangle_angle(inner.V, inner.F)}};
  return inner;
}

// Outer and inner as one complex; nothing may cross.
void check_complex(const TriMesh& outer, const TriMesh& inner, const HandTetInputs& in, Eigen::MatrixXd& V,
                   Eigen::MatrixXi& F) {
  const Eigen::Index no = outer.V.rows();
  V.resize(no + inner.V.rows(), 3);
  V << outer.V, inner.V;
  F.resize(outer.F.rows() + inner.F.rows(), 3);
  F << outer.F, (inner.F.array() + static_cast<int>(no)).matrix();
  const auto pairs = mesh::self_intersecting_pairs(V, F, 20);
  if (pairs.empty()) {
    // No crossing: then a bone is either wholly inside the skin or wholly outside.
    const mesh::MeshQuery skin(outer.V, outer.F, "remeshed skin");
    for (Eigen::Index f = 0; f < inner.F.rows(); ++f)
      if (!skin.inside(inner.V.row(inner.F(f, 0)).transpose()))
        throw Error(in.bones_dir, "bone '" + in.skeleton.bones[inner.face_labels[f]].name +
                                      "': the remeshed bone lies outside the remeshed skin");
    return;
  }
  const Eigen::Index nf = outer.F.rows();
  auto name = [&](int f) {
    return f < nf ? "skin face " + std::to_string(f)
                  : "bone '" + in.skeleton.bones[inner.face_labels[f - nf]].name + "' face " + std::to_string(f - nf);
  };
  auto at = [&](int f) {
    const Eigen::Vector3d c = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))).transpose() / 3.0;
    char buf[96];
    std::snprintf(buf, sizeof buf, " at (%.1f, %.1f, %.1f)", c.x(), c.y(), c.z());
    return std::string(buf);
  };
  std::string list;
  for (std::size_t i = 0; i < std::min<std::size_t>(pairs.size(), 5); ++i)
    list += (i ? "; " : "") + name(pairs[i].first) + " x " + name(pairs[i].second) + at(pairs[i].first);
  throw Error(in.skin_path, "the remeshed skin and bone surfaces intersect (" + std::to_string(pairs.size()) +
                                (pairs.size() >= 20 ? "+" : "") + " face pairs: " + list +
                                "); TetGen was not run");
}

// One point strictly inside each connected component of the inner surface.
Eigen::MatrixXd hole_points(const TriMesh& inner) {
  const Eigen::Index nv = inner.V.rows();
  std::vector<int> up(nv);
  for (Eigen::Index i = 0; i < nv; ++i) up[i] = static_cast<int>(i);
  std::function<int(int)> find = [&](int i) { return up[i] == i ? i : up[i] = find(up[i]); };
  for (Eigen::Index f = 0; f < inner.F.rows(); ++f)
    for (int k = 1; k < 3; ++k) up[find(inner.F(f, k))] = find(inner.F(f, 0));
  std::map<int, std::vector<int>> comp;
  for (Eigen::Index f = 0; f < inner.F.rows(); ++f) comp[find(inner.F(f, 0))].push_back(static_cast<int>(f));
  std::vector<Eigen::Vector3d> holes;
  for (const auto& [root, faces] : comp) {
    Eigen::MatrixXi F(faces.size(), 3);
    for (std::size_t i = 0; i < faces.size(); ++i) F.row(i) = inner.F.row(faces[i]);
    const mesh::MeshQuery q(inner.V, F, "inner surface");
    // Faces by decreasing area: a point a little inside the largest that works.
    std::vector<int> order(faces.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::sort(order.begin(), order.end(),
              [&](int a, int b) { return face_area(inner, faces[a]) > face_area(inner, faces[b]); });
    bool found = false;
    for (std::size_t k = 0; k < std::min<std::size_t>(order.size(), 50) && !found; ++k) {
      const int f = faces[order[k]];
      const Eigen::Vector3d a = inner.V.row(inner.F(f, 0)), b = inner.V.row(inner.F(f, 1)), c = inner.V.row(inner.F(f, 2));
      const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
      for (double depth : {0.3, 0.1, 0.03}) {
        const Eigen::Vector3d p = (a + b + c) / 3.0 - depth * n;
        if (q.inside(p) && q.distance(p) > 0.5 * depth) {
          holes.push_back(p);
          found = true;
          break;
        }
      }
    }
    if (!found) throw Error("inner surface: no interior point found for a bone component of " +
                            std::to_string(faces.size()) + " faces (too thin to tetrahedralize)");
  }
  Eigen::MatrixXd H(holes.size(), 3);
  for (std::size_t i = 0; i < holes.size(); ++i) H.row(i) = holes[i];
  return H;
}

// Mean incident edge length of each vertex (TetGen's size field at the surfaces).
Eigen::VectorXd vertex_sizes(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(V.rows()), cnt = Eigen::VectorXd::Zero(V.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      const double l = (V.row(a) - V.row(b)).norm();
      sum[a] += l;
      sum[b] += l;
      cnt[a] += 1;
      cnt[b] += 1;
    }
  return sum.cwiseQuotient(cnt.cwiseMax(1.0));
}

// Whether the boundary faces of the tets are exactly the complex's triangles.
bool boundary_matches(const TetMesh& m, const Eigen::MatrixXi& F) {
  std::map<std::array<int, 3>, int> count;
  static const int kFaces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
  for (Eigen::Index t = 0; t < m.T.rows(); ++t)
    for (const auto& f : kFaces) {
      std::array<int, 3> k = {m.T(t, f[0]), m.T(t, f[1]), m.T(t, f[2])};
      std::sort(k.begin(), k.end());
      ++count[k];
    }
  std::set<std::array<int, 3>> boundary, input;
  for (const auto& [k, n] : count)
    if (n == 1) boundary.insert(k);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::array<int, 3> k = {F(f, 0), F(f, 1), F(f, 2)};
    std::sort(k.begin(), k.end());
    input.insert(k);
  }
  return boundary == input;
}

// Drops the tets marked and the vertices no tet uses; old_to_new maps vertices (-1: gone).
void remove_tets(TetMesh& m, const std::vector<char>& remove, std::vector<int>& old_to_new) {
  std::vector<char> used(m.V.rows(), 0);
  int kept = 0;
  for (Eigen::Index t = 0; t < m.T.rows(); ++t)
    if (!remove[t]) {
      ++kept;
      for (int k = 0; k < 4; ++k) used[m.T(t, k)] = 1;
    }
  old_to_new.assign(m.V.rows(), -1);
  int nv = 0;
  for (Eigen::Index v = 0; v < m.V.rows(); ++v)
    if (used[v]) old_to_new[v] = nv++;
  Eigen::MatrixXd V(nv, 3);
  for (Eigen::Index v = 0; v < m.V.rows(); ++v)
    if (used[v]) V.row(old_to_new[v]) = m.V.row(v);
  Eigen::MatrixXi T(kept, 4);
  int row = 0;
  for (Eigen::Index t = 0; t < m.T.rows(); ++t)
    if (!remove[t]) {
      for (int k = 0; k < 4; ++k) T(row, k) = old_to_new[m.T(t, k)];
      ++row;
    }
  m.V = std::move(V);
  m.T = std::move(T);
}

// Output crease labels: 1 + joint index (finger-joint creases: nearest joint with DOFs;
// palm lines: nearest MP joint), nails 1000 + bone.
Eigen::VectorXi label_creases(const TriMesh& outer, const rig::Skeleton& S, const rig::Rig& rig) {
  Eigen::VectorXi out = Eigen::VectorXi::Zero(outer.F.rows());
  for (Eigen::Index f = 0; f < outer.F.rows(); ++f) {
    const int l = outer.face_labels.size() == outer.F.rows() ? outer.face_labels[f] : 0;
    if (l != kInputCrease && l != kInputPalm) continue;
    const Eigen::Vector3d c = face_centroid(outer, f);
    double best = 1e300;
    for (std::size_t j = 0; j < S.joints.size(); ++j) {
      const int r = rig.joint_index(S.joints[j].name);
      if (r < 0 || rig.joints[r].dofs == 0) continue;
      if (l == kInputPalm && S.joints[j].name.rfind("mp", 0) != 0) continue;
      const double d = (rig.joints[r].center - c).norm();
      if (d < best) {
        best = d;
        out[f] = static_cast<int>(j) + 1;
      }
    }
  }
  return out;
}

}  // namespace

HandTets build_hand_tets(const HandTetInputs& in, const HandTetOptions& o) {
  HandTets r;
  json& fig = r.figures;
  const rig::Skeleton& S = in.skeleton;
  Timer t;
  TriMesh skin = usable_skin(in, o, fig);
  if (o.align) align_to_scan(in, skin, fig);
  const mesh::MeshQuery skin_query(skin.V, skin.F, in.skin_path);
  check_inputs(in, skin, skin_query);
  fig["joined_digits"] = joined_digits(in, skin_query);
  std::string joined;
  for (const json& p : fig["joined_digits"])
    if (p["beyond_web"].get<bool>())
      joined += std::string(joined.empty() ? "" : ", ") + p["digits"][0].get<std::string>() + "-" +
                p["digits"][1].get<std::string>() + " " + fixed(p["joined_mm"].get<double>(), 0) + " mm (to " +
                p["to"].get<std::string>() + ")";
  if (!joined.empty())
    log::warn(in.skin_path + ": the skin joins neighbouring fingers beyond their webs (a web reaches about half of "
              "the first phalanx): " + joined + "; the tissue between them is one and tears when they move apart "
              "(hsim: thumb opposition, spreading)");
  r.seconds["check"] = t.seconds();

  t.reset();
  skin.face_labels = crease_input(in, skin, o, fig);
  r.seconds["creases"] = t.seconds();

  t.reset();
  r.outer = outer_surface(skin, o, fig);
  r.seconds["remesh_skin"] = t.seconds();

  t.reset();
  r.inner = inner_surface(in, o, fig);
  r.seconds["inner"] = t.seconds();

  t.reset();
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  check_complex(r.outer, r.inner, in, V, F);
  r.seconds["check_surfaces"] = t.seconds();

  t.reset();
  TetgenSummary ts;
  r.mesh = tetrahedralize(V, F, hole_points(r.inner), o.size_field ? vertex_sizes(V, F) : Eigen::VectorXd(),
                          o.tetgen, &ts);
  fig["tetgen"] = {{"switches", ts.switches}, {"tets", ts.tets}, {"vertices", ts.vertices}, {"holes", ts.holes},
                   {"seconds", ts.seconds}, {"boundary_is_input", boundary_matches(r.mesh, F)}};
  r.seconds["tetgen"] = t.seconds();

  t.reset();
  json per_joint = json::object();
  const std::vector<char> remove = joint_tets(r.mesh, r.inner, static_cast<int>(r.outer.V.rows()), S, o, &per_joint);
  std::vector<int> old_to_new;
  remove_tets(r.mesh, remove, old_to_new);
  fig["joint_tets"] = per_joint;
  r.seconds["joint_tets"] = t.seconds();

  t.reset();
  json sweep;
  std::vector<char> in_u = swept_articular_vertices(r.inner, in.bones, S, in.rig, o, &sweep);
  fig["sweep"] = sweep;
  const std::vector<char> released = detail::flexion_released(r.inner, in, o);
  int n_released = 0;
  for (std::size_t k = 0; k < in_u.size(); ++k)
    if (released[k] && !in_u[k]) in_u[k] = 1, ++n_released;
  fig["flexion_release"] = {{"mm", o.flexion_release_mm}, {"inner_vertices", n_released}};
  r.seconds["sweep"] = t.seconds();

  t.reset();
  const Eigen::VectorXi outer_kind = r.outer.face_labels;
  r.outer.face_labels = label_creases(r.outer, S, in.rig);
  for (Eigen::Index f = 0; f < outer_kind.size(); ++f)
    if (outer_kind[f] == kInputNail) r.outer.face_labels[f] = 0;
  const detail::InnerSurface surface(r.inner, in);
  detail::attach_constraints(r, in, o, surface, in_u, old_to_new, outer_kind);
  r.seconds["constraints"] = t.seconds();

  t.reset();
  detail::assign_materials(r, in, o, surface);
  r.seconds["materials"] = t.seconds();

  detail::summarise(r, S);
  return r;
}

}  // namespace hand::tet
