// hinfo FILE...: what is in any file mrihand reads — volumes, label maps, triangle meshes,
// tet meshes, skeletons — as text for people or JSON (--json) for scripts.
#include <Eigen/LU>
#include <algorithm>
#include <memory>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/json.h"
#include "hand/io/mesh_io.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/mesh_query.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/rig/anim.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/tet/tet_stats.h"

using nlohmann::json;
using namespace hand;

namespace {

json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

json volume_info(const std::string& path, const rig::Skeleton* names) {
  Volume v = io::read_volume(path);
  json j = {{"type", v.kind == VoxelKind::Label ? "label map" : "volume"}};
  j["dims"] = {v.dims.x(), v.dims.y(), v.dims.z()};
  j["spacing_mm"] = vec(v.spacing);
  j["origin_mm"] = vec(v.origin);
  j["direction"] = {vec(v.direction.col(0)), vec(v.direction.col(1)), vec(v.direction.col(2))};
  auto [lo, hi] = v.world_bounds();
  // Bounds of the voxel boxes, not only their centres: what a viewer shows.
  Eigen::Vector3d half = (v.direction * v.spacing.asDiagonal()).cwiseAbs() * Eigen::Vector3d::Constant(0.5);
  j["world_min_mm"] = vec(lo - half);
  j["world_max_mm"] = vec(hi + half);
  double mn = INFINITY, mx = -INFINITY, sum = 0;
  std::size_t nan = 0, finite = 0;
  std::map<long, std::size_t> counts;
  for (float x : v.data) {
    if (!std::isfinite(x)) {
      ++nan;
      continue;
    }
    ++finite;
    mn = std::min<double>(mn, x);
    mx = std::max<double>(mx, x);
    sum += x;
    if (v.kind == VoxelKind::Label) ++counts[std::lround(x)];
  }
  j["voxels"] = v.size();
  j["non_finite_voxels"] = nan;
  if (finite) j["value_range"] = {mn, mx}, j["mean"] = sum / finite;
  if (v.kind == VoxelKind::Label) {
    double voxel_mm3 = std::abs((v.direction * v.spacing.asDiagonal()).determinant());
    json labels = json::array();
    for (auto [label, n] : counts) {
      json l = {{"label", label}, {"voxels", n}, {"volume_mm3", n * voxel_mm3}};
      int b = names ? names->bone_with_label(static_cast<int>(label)) : -1;
      if (b >= 0) l["bone"] = names->bones[b].name;
      labels.push_back(l);
    }
    j["labels"] = labels;
  }
  return j;
}

json mesh_info(const TriMesh& m, bool check_intersections) {
  mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  json j = {{"type", "triangle mesh"},
            {"vertices", s.vertices},
            {"faces", s.faces},
            {"edges", s.edges},
            {"components", s.components},
            {"closed", s.closed},
            {"manifold", s.manifold},
            {"oriented", s.oriented},
            {"boundary_edges", s.boundary_edges},
            {"nonmanifold_edges", s.nonmanifold_edges},
            {"nonmanifold_vertices", s.nonmanifold_vertices},
            {"misoriented_edges", s.misoriented_edges},
            {"degenerate_faces", s.degenerate_faces},
            {"unreferenced_vertices", s.unreferenced_vertices},
            {"euler_characteristic", s.euler},
            {"area_mm2", s.area},
            {"volume_mm3", s.volume},
            {"bounds_min_mm", vec(s.lo)},
            {"bounds_max_mm", vec(s.hi)},
            {"edge_length_mm", {{"min", s.min_edge}, {"mean", s.mean_edge}, {"max", s.max_edge}}}};
  if (m.face_labels.size()) {
    std::map<int, int> c;
    for (int i = 0; i < m.face_labels.size(); ++i) ++c[m.face_labels[i]];
    json l = json::object();
    for (auto [label, n] : c) l[std::to_string(label)] = n;
    j["face_labels"] = l;
  }
  if (check_intersections) j["self_intersecting_pairs"] = mesh::count_self_intersections(m.V, m.F);
  return j;
}

// Distances (mm) from every vertex of mesh m (read from `path`) to the surface `reference`: mean, 95th percentile,
// max (--distance-to: a simulated skin against a scanned or ground-truth one).
json distance_info(const std::string& path, const TriMesh& m, const mesh::MeshQuery& reference,
                   const std::string& reference_path) {
  std::vector<double> d(static_cast<std::size_t>(m.V.rows()));
  for (Eigen::Index v = 0; v < m.V.rows(); ++v) d[static_cast<std::size_t>(v)] = reference.distance(m.V.row(v).transpose());
  if (d.empty()) throw Error(path, "no vertices to measure");
  std::sort(d.begin(), d.end());
  double mean = 0;
  for (double x : d) mean += x / static_cast<double>(d.size());
  return {{"surface", reference_path}, {"mean_mm", mean},
          {"p95_mm", d[std::min(d.size() - 1, static_cast<std::size_t>(0.95 * static_cast<double>(d.size())))]},
          {"max_mm", d.back()}};
}

json tet_info(const std::string& path) {
  TetMesh m = io::read_tet_mesh(path);
  tet::TetStats s = tet::tet_stats(m.V, m.T);
  json fields = json::object();
  for (const auto& [name, f] : m.point_data) fields["point:" + name] = f.values.cols();
  for (const auto& [name, f] : m.cell_data) fields["cell:" + name] = f.values.cols();
  json mats = json::array();
  for (const auto& mat : m.materials)
    mats.push_back({{"name", mat.name}, {"density", mat.density}, {"E_pa", mat.youngs_pa},
                    {"poisson", mat.poisson}});
  return {{"type", "tet mesh"},
          {"vertices", s.vertices},
          {"tets", s.tets},
          {"boundary_faces", s.boundary_faces},
          {"nonmanifold_faces", s.nonmanifold_faces},
          {"unreferenced_vertices", s.unreferenced_vertices},
          {"volume_mm3", s.volume},
          {"tet_volume_mm3", {{"min", s.min_volume}, {"max", s.max_volume}}},
          {"inverted_tets", s.inverted},
          {"degenerate_tets", s.degenerate},
          {"radius_ratio", {{"min", s.min_radius_ratio}, {"mean", s.mean_radius_ratio}}},
          {"worst_tet", s.worst_tet},
          {"min_dihedral_deg", s.min_dihedral_deg},
          {"max_radius_edge", std::isfinite(s.max_radius_edge) ? json(s.max_radius_edge) : json("inf")},
          {"bounds_min_mm", vec(s.lo)},
          {"bounds_max_mm", vec(s.hi)},
          {"fields", fields},
          {"materials", mats}};
}

json skeleton_info(const std::string& path, const json& doc) {
  rig::Skeleton s = rig::skeleton_from_json(doc, path);
  json bones = json::array();
  for (int b : s.topological_order()) {
    int depth = 0;
    for (int p = s.bones[b].parent; p >= 0; p = s.bones[p].parent) ++depth;
    json e = {{"name", s.bones[b].name}, {"label", s.bones[b].label}, {"depth", depth}};
    int jt = s.joint_of_child(b);
    if (jt >= 0) {
      json dofs = json::array();
      for (const auto& d : s.joints[jt].dofs)
        dofs.push_back({{"name", d.name}, {"range_deg", {d.min_deg, d.max_deg}}});
      e["joint"] = {{"name", s.joints[jt].name}, {"dofs", dofs}};
    }
    bones.push_back(e);
  }
  int with_dofs = 0;
  for (const auto& jt : s.joints) with_dofs += !jt.dofs.empty();
  return {{"type", "skeleton"}, {"name", s.name}, {"bone_count", s.bones.size()},
          {"joint_count", s.joints.size()}, {"joints_with_dofs", with_dofs},
          {"dof_count", s.dof_count()}, {"tree", bones}};
}

json rig_info(const std::string& path, const json& doc) {
  const rig::Rig r = rig::rig_from_json(doc, path);
  json joints = json::array();
  for (const auto& jt : r.joints) {
    json e = {{"name", jt.name}, {"parent", jt.parent}, {"child", jt.child}, {"dofs", jt.dofs}};
    if (jt.dofs > 0) {
      json axes = json::array(), ranges = json::array(), sampled = json::array();
      for (int d = 0; d < jt.dofs; ++d) {
        axes.push_back(vec(d == 0 ? jt.axis_a : jt.axis_b));
        ranges.push_back({jt.range_deg(d, 0), jt.range_deg(d, 1)});
        if (jt.sampled_deg.rows()) sampled.push_back({jt.sampled_deg(d, 0), jt.sampled_deg(d, 1)});
      }
      // Over the sampled range, where the residuals were measured.
      const rig::ResidualExtent x =
          jt.sampled_deg.rows() ? rig::residual_extent(jt, jt.sampled_deg, 5) : rig::ResidualExtent{};
      e.update({{"dof_names", jt.dof_names}, {"axes", axes}, {"center_mm", vec(jt.center)}, {"range_deg", ranges},
                {"sampled_range_deg", sampled}, {"residual_max_mm", x.mm}, {"residual_max_deg", x.deg}});
    }
    joints.push_back(e);
  }
  return {{"type", "rig"}, {"model", r.model}, {"joint_count", r.joints.size()}, {"joints", joints}};
}

json transforms_info(const std::string& path) {
  const rig::PoseTransforms t = rig::load_transforms(path);
  json poses = json::array();
  for (const auto& [pose, bones] : t.poses) {
    double largest = 0;
    std::string which;
    for (const auto& [bone, T] : bones) {
      const double a = Eigen::AngleAxisd(T.linear()).angle() * 180 / M_PI;
      if (a > largest) largest = a, which = bone;
    }
    int failed = 0;
    const auto f = t.figures.find(pose);
    if (f != t.figures.end())
      for (const auto& [bone, fig] : f->second) failed += fig.is_object() && fig.value("failed", false);
    poses.push_back({{"pose", pose}, {"bones", bones.size()}, {"largest_rotation_deg", largest},
                     {"largest_rotation_bone", which}, {"failed", failed}});
  }
  return {{"type", "transforms"}, {"pose_count", t.poses.size()}, {"poses", poses}};
}

json animation_info(const std::string& path, const rig::Skeleton& sk) {
  const rig::Animation a = rig::read_animation(path, sk);
  json dofs = json::array();
  for (const auto& name : sk.dof_names()) {
    double lo = 0, hi = 0;
    for (std::size_t f = 0; f < a.frames.size(); ++f) {
      const double v = a.frames[f].at(name);
      lo = f ? std::min(lo, v) : v;
      hi = f ? std::max(hi, v) : v;
    }
    if (lo != 0 || hi != 0) dofs.push_back({{"name", name}, {"min_deg", lo}, {"max_deg", hi}});
  }
  json j = {{"type", "animation"}, {"frames", a.frames.size()}, {"labels", !a.labels.empty()}, {"moving_dofs", dofs}};
  if (!a.times.empty()) j["time_s"] = {a.times.front(), a.times.back()};
  return j;
}

std::string fmt3(const json& v, const char* unit = "") {
  char buf[128];
  std::snprintf(buf, sizeof buf, "%.4g x %.4g x %.4g%s", v[0].get<double>(), v[1].get<double>(),
                v[2].get<double>(), unit);
  return buf;
}
std::string range3(const json& lo, const json& hi) {
  char buf[200];
  std::snprintf(buf, sizeof buf, "[%.2f, %.2f] x [%.2f, %.2f] x [%.2f, %.2f] mm",
                lo[0].get<double>(), hi[0].get<double>(), lo[1].get<double>(),
                hi[1].get<double>(), lo[2].get<double>(), hi[2].get<double>());
  return buf;
}

void print_text(const std::string& path, const json& j) {
  std::string type = j["type"];
  std::printf("%s: %s\n", path.c_str(), type.c_str());
  auto line = [](const char* key, const std::string& value) {
    std::printf("  %-22s %s\n", key, value.c_str());
  };
  auto yes = [](bool b) { return std::string(b ? "yes" : "no"); };
  auto num = [](const json& v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.6g", v.get<double>());
    return std::string(b);
  };
  if (type == "volume" || type == "label map") {
    line("dims", std::to_string(j["dims"][0].get<int>()) + " x " +
                     std::to_string(j["dims"][1].get<int>()) + " x " +
                     std::to_string(j["dims"][2].get<int>()));
    line("spacing", fmt3(j["spacing_mm"], " mm"));
    line("origin", fmt3(j["origin_mm"], " mm"));
    for (int c = 0; c < 3; ++c)
      line(c == 0 ? "direction (i, j, k)" : "", fmt3(j["direction"][c]));
    line("world bounds", range3(j["world_min_mm"], j["world_max_mm"]));
    if (j.contains("value_range"))
      line("values", "[" + num(j["value_range"][0]) + ", " + num(j["value_range"][1]) +
                         "], mean " + num(j["mean"]));
    if (j["non_finite_voxels"].get<std::size_t>() > 0)
      line("non-finite voxels", std::to_string(j["non_finite_voxels"].get<std::size_t>()));
    if (j.contains("labels"))
      for (const auto& l : j["labels"]) {
        std::string name = l.contains("bone") ? " " + l["bone"].get<std::string>() : "";
        line(("label " + std::to_string(l["label"].get<long>())).c_str(),
             std::to_string(l["voxels"].get<std::size_t>()) + " voxels, " +
                 num(l["volume_mm3"]) + " mm3" + name);
      }
  } else if (type == "triangle mesh") {
    line("vertices / faces", std::to_string(j["vertices"].get<int>()) + " / " +
                                 std::to_string(j["faces"].get<int>()));
    line("components", std::to_string(j["components"].get<int>()));
    line("closed", yes(j["closed"]) + " (" + std::to_string(j["boundary_edges"].get<int>()) +
                       " boundary edges)");
    line("manifold", yes(j["manifold"]) + " (" +
                         std::to_string(j["nonmanifold_edges"].get<int>()) + " edges, " +
                         std::to_string(j["nonmanifold_vertices"].get<int>()) + " vertices not)");
    line("consistently oriented", yes(j["oriented"]));
    if (j.contains("self_intersecting_pairs"))
      line("self-intersections", std::to_string(j["self_intersecting_pairs"].get<int>()) + " face pairs");
    line("degenerate faces", std::to_string(j["degenerate_faces"].get<int>()));
    line("area", num(j["area_mm2"]) + " mm2");
    line("volume", num(j["volume_mm3"]) + " mm3");
    line("bounds", range3(j["bounds_min_mm"], j["bounds_max_mm"]));
    line("edge length", num(j["edge_length_mm"]["min"]) + " / " + num(j["edge_length_mm"]["mean"]) +
                            " / " + num(j["edge_length_mm"]["max"]) + " mm (min/mean/max)");
    if (j.contains("face_labels")) line("face labels", j["face_labels"].dump());
    if (j.contains("distance_to"))
      line("distance to surface", num(j["distance_to"]["mean_mm"]) + " / " + num(j["distance_to"]["p95_mm"]) + " / " +
                                      num(j["distance_to"]["max_mm"]) + " mm (mean/95%/max) from its vertices to " +
                                      j["distance_to"]["surface"].get<std::string>());
  } else if (type == "tet mesh") {
    line("vertices / tets", std::to_string(j["vertices"].get<int>()) + " / " +
                                std::to_string(j["tets"].get<int>()));
    line("boundary faces", std::to_string(j["boundary_faces"].get<int>()));
    line("volume", num(j["volume_mm3"]) + " mm3");
    line("inverted / degenerate", std::to_string(j["inverted_tets"].get<int>()) + " / " +
                                      std::to_string(j["degenerate_tets"].get<int>()));
    line("radius ratio", "min " + num(j["radius_ratio"]["min"]) + " (tet " +
                             std::to_string(j["worst_tet"].get<int>()) + "), mean " +
                             num(j["radius_ratio"]["mean"]));
    line("min dihedral angle", num(j["min_dihedral_deg"]) + " deg");
    line("max radius-edge", j["max_radius_edge"].is_number() ? num(j["max_radius_edge"]) : "inf (a flat tet)");
    line("bounds", range3(j["bounds_min_mm"], j["bounds_max_mm"]));
    if (!j["fields"].empty()) line("fields", j["fields"].dump());
    for (const auto& m : j["materials"])
      line("material", m["name"].get<std::string>() + ": E " + num(m["E_pa"]) + " Pa, nu " +
                           num(m["poisson"]) + ", density " + num(m["density"]) + " kg/m3");
  } else if (type == "rig") {
    line("model", j["model"].get<std::string>());
    line("joints", std::to_string(j["joint_count"].get<int>()));
    for (const auto& jt : j["joints"]) {
      std::string text = jt["parent"].get<std::string>() + " -> " + jt["child"].get<std::string>() + ", " +
                         std::to_string(jt["dofs"].get<int>()) + " DOF";
      if (jt["dofs"].get<int>() > 0) {
        text += ", centre (" + fmt3(jt["center_mm"]) + ") mm";
        for (std::size_t d = 0; d < jt["dof_names"].size(); ++d)
          text += "; " + jt["dof_names"][d].get<std::string>() + " axis (" + fmt3(jt["axes"][d]) + ") range [" +
                  num(jt["range_deg"][d][0]) + ", " + num(jt["range_deg"][d][1]) + "]";
        text += "; residual up to " + num(jt["residual_max_mm"]) + " mm, " + num(jt["residual_max_deg"]) + " deg";
      }
      line(jt["name"].get<std::string>().c_str(), text);
    }
  } else if (type == "transforms") {
    line("poses", std::to_string(j["pose_count"].get<int>()));
    for (const auto& p : j["poses"])
      line(p["pose"].get<std::string>().c_str(),
           std::to_string(p["bones"].get<int>()) + " bones, largest rotation " + num(p["largest_rotation_deg"]) +
               " deg (" + p["largest_rotation_bone"].get<std::string>() + ")" +
               (p["failed"].get<int>() ? ", " + std::to_string(p["failed"].get<int>()) + " flagged failed" : ""));
  } else if (type == "animation") {
    line("frames", std::to_string(j["frames"].get<int>()) +
                       (j.contains("time_s") ? ", " + num(j["time_s"][0]) + " to " + num(j["time_s"][1]) + " s" : ""));
    for (const auto& d : j["moving_dofs"])
      line(d["name"].get<std::string>().c_str(), "[" + num(d["min_deg"]) + ", " + num(d["max_deg"]) + "] deg");
  } else if (type == "skeleton") {
    line("name", j["name"].get<std::string>());
    line("bones / joints", std::to_string(j["bone_count"].get<int>()) + " / " +
                               std::to_string(j["joint_count"].get<int>()) + " (" +
                               std::to_string(j["joints_with_dofs"].get<int>()) + " with DOFs)");
    line("DOFs", std::to_string(j["dof_count"].get<int>()));
    for (const auto& b : j["tree"]) {
      std::string text(2 * b["depth"].get<int>(), ' ');
      text += b["name"].get<std::string>() + " (label " + std::to_string(b["label"].get<int>()) + ")";
      if (b.contains("joint")) {
        text += "  <- " + b["joint"]["name"].get<std::string>();
        for (const auto& d : b["joint"]["dofs"])
          text += " " + d["name"].get<std::string>() + "[" + num(d["range_deg"][0]) + "," +
                  num(d["range_deg"][1]) + "]";
      }
      std::printf("    %s\n", text.c_str());
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hinfo", "Print what is in mrihand files: volumes, label maps, meshes, tet "
                          "meshes, skeletons, rigs, transforms, animations");
  std::vector<std::string> files;
  bool as_json = false, no_intersections = false;
  std::string skeleton_path, reference_path;
  tool.app().add_option("files", files, "Files to describe")->required();
  tool.app().add_option("--distance-to", reference_path,
                        "A triangle mesh: also the distances from each mesh's vertices to its surface (mean, 95%, max)");
  tool.app().add_flag("--json", as_json, "One JSON document on stdout instead of text");
  tool.app().add_flag("--no-self-intersections", no_intersections,
                      "Skip the (slower) self-intersection test of triangle meshes");
  tool.app().add_option("--skeleton", skeleton_path,
                        "Skeleton whose bone names label a label map (default: share/skeleton.json)");
  return tool.run(argc, argv, [&] {
    rig::Skeleton names;
    bool have_names = false;
    try {
      names = skeleton_path.empty() ? rig::default_skeleton() : rig::load_skeleton(skeleton_path);
      have_names = true;
    } catch (const Error& e) {
      if (!skeleton_path.empty()) throw;
      log::verbose(std::string("no bone names for labels: ") + e.what());
    }
    std::unique_ptr<mesh::MeshQuery> reference;
    if (!reference_path.empty()) {
      const TriMesh r = io::read_mesh(reference_path);
      if (r.F.rows() == 0) throw Error(reference_path, "no faces to measure distances to");
      reference = std::make_unique<mesh::MeshQuery>(r.V, r.F, reference_path);
    }
    json all = json::array();
    int failures = 0;
    for (const auto& path : files) {
      try {
        std::string ext = io::extension(path);
        json j;
        if (io::is_volume_path(path) || std::filesystem::is_directory(path))
          j = volume_info(path, have_names ? &names : nullptr);
        else if (io::is_mesh_path(path)) {
          const TriMesh m = io::read_mesh(path);
          j = mesh_info(m, !no_intersections);
          if (reference) j["distance_to"] = distance_info(path, m, *reference, reference_path);
        }
        else if (io::is_tet_path(path))
          j = tet_info(path);
        else if (ext == ".json") {
          json doc = io::read_json(path);
          if (doc.is_object() && doc.value("format", "") == "mrihand-rig")
            j = rig_info(path, doc);
          else if (doc.is_object() && doc.contains("poses"))
            j = transforms_info(path);
          else if (doc.is_object() && doc.contains("bones"))
            j = skeleton_info(path, doc);
          else
            throw Error(path, "a JSON file hinfo does not know (expected a skeleton with 'bones', a rig with "
                              "\"format\": \"mrihand-rig\" or transforms with 'poses')");
        } else if (ext == ".csv") {
          if (!have_names) throw Error(path, "an animation CSV needs a skeleton (--skeleton)");
          j = animation_info(path, names);
        } else {
          throw Error(path, "unknown file type '" + ext + "'");
        }
        j["path"] = path;
        if (as_json)
          all.push_back(j);
        else
          print_text(path, j);
      } catch (const Error& e) {
        log::error(e.what());
        ++failures;
      }
    }
    if (as_json) std::printf("%s\n", json{{"files", all}}.dump(2).c_str());
    tool.summary().set("files", files.size());
    tool.summary().set("failed", failures);
    return failures ? kExitBadInput : kExitOk;
  });
}
