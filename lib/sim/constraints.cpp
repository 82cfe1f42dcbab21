#include "hand/sim/constraints.h"

#include <cmath>

#include "hand/core/error.h"
#include "hand/io/json.h"

namespace hand::sim {
namespace {

BoneConstraint constraint_of(const nlohmann::json& c, const rig::Skeleton& skeleton, int num_vertices,
                             const std::string& what) {
  BoneConstraint b;
  if (!c.is_object() || !c.contains("vertex") || !c.contains("bone") || !c.contains("point") ||
      !c["vertex"].is_number_integer() || !c["bone"].is_string() || !c["point"].is_array() ||
      c["point"].size() != 3)
    throw Error(what + ": needs integer \"vertex\", string \"bone\" and a 3-number \"point\"");
  b.vertex = c["vertex"].get<int>();
  if (b.vertex < 0 || b.vertex >= num_vertices)
    throw Error(what + ": vertex " + std::to_string(b.vertex) + " is outside [0, " + std::to_string(num_vertices) + ") (the tet mesh has " +
                std::to_string(num_vertices) + " vertices)");
  const std::string bone = c["bone"].get<std::string>();
  b.bone = skeleton.bone_index(bone);
  if (b.bone < 0) throw Error(what + ": bone '" + bone + "' is not in the skeleton");
  for (int k = 0; k < 3; ++k) {
    if (!c["point"][k].is_number()) throw Error(what + ": \"point\" must hold numbers");
    b.point[k] = c["point"][k].get<double>();
  }
  if (!b.point.allFinite()) throw Error(what + ": non-finite point");
  b.nail = c.value("nail", false);
  return b;
}

}  // namespace

std::vector<BoneConstraint> load_constraints(const std::string& path, const rig::Skeleton& skeleton,
                                             int num_vertices) {
  const nlohmann::json j = io::read_json(path);
  if (!j.is_object() || j.value("format", "") != "mrihand-constraints")
    throw Error(path, "not a constraints file (format is not \"mrihand-constraints\")");
  if (j.value("version", 0) != 1) throw Error(path, "unsupported version (this build reads version 1)");
  if (j.contains("tet_vertices") && j["tet_vertices"].is_number_integer() &&
      j["tet_vertices"].get<long>() != num_vertices)
    throw Error(path, "written for a tet mesh of " + std::to_string(j["tet_vertices"].get<long>()) +
                          " vertices, this one has " + std::to_string(num_vertices) +
                          " (constraints and tets from different htet runs?)");
  if (!j.contains("constraints") || !j["constraints"].is_array())
    throw Error(path, "no \"constraints\" list");
  std::vector<BoneConstraint> out;
  std::vector<char> seen(static_cast<std::size_t>(num_vertices), 0);
  for (std::size_t i = 0; i < j["constraints"].size(); ++i) {
    const std::string what = path + ": constraint " + std::to_string(i);
    out.push_back(constraint_of(j["constraints"][i], skeleton, num_vertices, what));
    char& s = seen[static_cast<std::size_t>(out.back().vertex)];
    if (s) throw Error(what + ": vertex " + std::to_string(out.back().vertex) + " is constrained twice");
    s = 1;
  }
  return out;
}

std::vector<Spring> bone_springs(const std::vector<BoneConstraint>& constraints,
                                 const std::vector<rig::Rigid>& bones, double stiffness) {
  std::vector<Spring> springs;
  springs.reserve(constraints.size());
  for (const BoneConstraint& c : constraints)
    springs.push_back({c.vertex, bones.at(static_cast<std::size_t>(c.bone)) * c.point, stiffness});
  return springs;
}

}  // namespace hand::sim
