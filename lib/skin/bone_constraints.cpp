#include "hand/skin/bone_constraints.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <unordered_set>

#include "hand/core/error.h"
#include "hand/io/json.h"

namespace hand::skin {
namespace {

using nlohmann::json;

BoneConstraint parse_entry(const json& e, const rig::Skeleton& skeleton, int num_vertices,
                           const std::string& what) {
  if (!e.is_object()) throw Error(what + ": not an object");
  BoneConstraint c;
  if (!e.contains("vertex") || !e["vertex"].is_number_integer())
    throw Error(what + ": no integer \"vertex\"");
  c.vertex = e["vertex"].get<int>();
  if (c.vertex < 0 || (num_vertices >= 0 && c.vertex >= num_vertices))
    throw Error(what + ": vertex " + std::to_string(c.vertex) + " outside the tet mesh's " +
                std::to_string(num_vertices) + " vertices");
  if (!e.contains("bone") || !e["bone"].is_string()) throw Error(what + ": no \"bone\" name");
  const std::string bone = e["bone"].get<std::string>();
  c.bone = skeleton.bone_index(bone);
  if (c.bone < 0) throw Error(what + ": bone '" + bone + "' is not in the skeleton");
  const json* p = e.contains("point") ? &e["point"] : nullptr;
  if (!p || !p->is_array() || p->size() != 3) throw Error(what + ": no \"point\" [x, y, z]");
  for (int k = 0; k < 3; ++k) {
    const json& x = (*p)[k];
    if (!x.is_number() || !std::isfinite(x.get<double>()))
      throw Error(what + ": point has a non-finite or non-numeric coordinate");
    c.point[k] = x.get<double>();
  }
  c.nail = e.contains("nail") && e["nail"] == true;
  return c;
}

}  // namespace

std::vector<BoneConstraint> load_bone_constraints(const std::string& path,
                                                  const rig::Skeleton& skeleton, int num_vertices) {
  const json j = io::read_json(path);
  // Compared as JSON values: a field of another type is a mismatch, not a type_error.
  if (!j.is_object() || !j.contains("format") || j["format"] != "mrihand-constraints")
    throw Error(path, "not a constraints file (format \"mrihand-constraints\" expected)");
  if (!j.contains("version") || j["version"] != 1)
    throw Error(path, "unsupported version (1 expected)");
  if (num_vertices >= 0 && j.contains("tet_vertices") && j["tet_vertices"] != json(num_vertices))
    throw Error(path, "written for a mesh of " + j["tet_vertices"].dump() +
                          " vertices, the tet mesh has " + std::to_string(num_vertices));
  if (!j.contains("constraints") || !j["constraints"].is_array())
    throw Error(path, "no \"constraints\" array");
  std::vector<BoneConstraint> out;
  out.reserve(j["constraints"].size());
  std::unordered_set<int> seen;
  for (const json& e : j["constraints"]) {
    const std::string what = path + ": constraint " + std::to_string(out.size());
    out.push_back(parse_entry(e, skeleton, num_vertices, what));
    if (!seen.insert(out.back().vertex).second)
      throw Error(what + ": vertex " + std::to_string(out.back().vertex) + " is listed twice");
  }
  return out;
}

std::vector<int> rigid_bone_of(const rig::Skeleton& skeleton) {
  std::vector<int> of(skeleton.bones.size());
  for (int b : skeleton.topological_order()) {  // parents first
    const int parent = skeleton.bones[b].parent;
    of[b] = parent < 0 || skeleton.joint_of_child(b) >= 0 ? b : of[parent];
  }
  return of;
}

}  // namespace hand::skin
