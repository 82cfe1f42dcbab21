// htet's outputs, all or nothing: written into a hidden folder beside OUT, then swapped in.
#include <filesystem>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/json.h"
#include "hand/io/output.h"
#include "hand/tet/hand_tets.h"

namespace hand::tet {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json constraints_json(const HandTets& r, const rig::Skeleton& S) {
  json list = json::array();
  for (const Constraint& c : r.constraints) {
    json j = {{"vertex", c.vertex}, {"bone", S.bones[c.bone].name}, {"point", {c.point.x(), c.point.y(), c.point.z()}}};
    if (c.nail)
      j["nail"] = true;
    else {
      j["triangle"] = c.triangle;
      j["barycentric"] = {c.barycentric.x(), c.barycentric.y(), c.barycentric.z()};
    }
    list.push_back(j);
  }
  return {{"format", "mrihand-constraints"},
          {"version", 1},
          {"tet_vertices", r.mesh.V.rows()},
          {"triangles_of", "inner.obj"},
          {"note", "each vertex follows its bone rigidly: target = bone transform * point (neutral world, mm)"},
          {"constraints", list}};
}

void write_all(const fs::path& dir, const HandTets& r, const rig::Skeleton& S, const std::vector<std::string>& formats) {
  io::write_tet_mesh((dir / "hand.vtu").string(), r.mesh);
  // The other formats hold the material ids (and .veg/.msh the table), not the fields.
  TetMesh plain;
  plain.V = r.mesh.V;
  plain.T = r.mesh.T;
  plain.cell_data["material"] = r.mesh.cell_data.at("material");
  io::write_tet_mesh((dir / "hand.node").string(), plain);
  plain.materials = r.mesh.materials;
  for (const std::string& f : formats) {
    if (f == "vtu" || f == "node") continue;
    if (f != "veg" && f != "msh") throw Error("--formats: unknown format '" + f + "' (vtu, node, veg, msh)");
    io::write_tet_mesh((dir / ("hand." + f)).string(), plain);
  }
  io::write_mesh((dir / "outer.obj").string(), r.outer.V, r.outer.F);
  io::write_mesh((dir / "inner.obj").string(), r.inner.V, r.inner.F);
  io::write_mesh((dir / "creases.ply").string(), r.outer);
  io::write_mesh((dir / "inner.ply").string(), r.inner);  // face label: bone index
  io::write_json((dir / "constraints.json").string(), constraints_json(r, S));
  json summary = r.figures;
  summary["seconds"] = r.seconds;
  io::write_json((dir / "summary.json").string(), summary);
}

}  // namespace

HandTetInputs read_hand_tet_inputs(const std::string& skin, const std::string& bones_dir, const std::string& rig_path,
                                   const std::string& skeleton) {
  HandTetInputs in;
  in.skin_path = skin;
  in.bones_dir = bones_dir;
  in.rig_path = rig_path;
  in.skeleton = skeleton.empty() ? rig::default_skeleton() : rig::load_skeleton(skeleton);
  in.skin = io::read_mesh(skin);
  in.rig = rig::load_rig(rig_path, in.skeleton);
  if (!fs::is_directory(bones_dir)) throw Error(bones_dir, "no such folder of bone meshes");
  in.bones.resize(in.skeleton.bones.size());
  for (std::size_t b = 0; b < in.skeleton.bones.size(); ++b) {
    const fs::path f = fs::path(bones_dir) / (in.skeleton.bones[b].name + ".obj");
    if (fs::exists(f))
      in.bones[b] = io::read_mesh(f.string());
    else
      log::warn("htet: no " + f.string() + "; that bone is left out");
  }
  return in;
}

void write_hand_tets(const std::string& out_dir, const HandTets& r, const rig::Skeleton& S,
                     const std::vector<std::string>& formats) {
  io::StagedFolder staged(out_dir, io::StagedFolder::Mode::Replace);
  write_all(staged.temp(), r, S, formats);
  staged.commit();
}

}  // namespace hand::tet
