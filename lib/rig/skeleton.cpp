#include "hand/rig/skeleton.h"

#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "hand/core/error.h"
#include "hand/core/share.h"
#include "hand/io/json.h"

using nlohmann::json;

namespace hand::rig {

int Skeleton::bone_index(const std::string& n) const {
  for (std::size_t i = 0; i < bones.size(); ++i)
    if (bones[i].name == n) return static_cast<int>(i);
  return -1;
}
int Skeleton::bone_with_label(int label) const {
  for (std::size_t i = 0; i < bones.size(); ++i)
    if (bones[i].label == label) return static_cast<int>(i);
  return -1;
}
int Skeleton::joint_index(const std::string& n) const {
  for (std::size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == n) return static_cast<int>(i);
  return -1;
}
int Skeleton::joint_of_child(int bone) const {
  for (std::size_t i = 0; i < joints.size(); ++i)
    if (joints[i].child == bone) return static_cast<int>(i);
  return -1;
}
int Skeleton::root() const {
  for (std::size_t i = 0; i < bones.size(); ++i)
    if (bones[i].parent < 0) return static_cast<int>(i);
  return -1;
}
std::vector<int> Skeleton::children(int bone) const {
  std::vector<int> c;
  for (std::size_t i = 0; i < bones.size(); ++i)
    if (bones[i].parent == bone) c.push_back(static_cast<int>(i));
  return c;
}
std::vector<int> Skeleton::topological_order() const {
  std::vector<int> order;
  int r = root();
  if (r < 0) return order;
  order.push_back(r);
  for (std::size_t k = 0; k < order.size(); ++k)
    for (int c : children(order[k])) order.push_back(c);
  return order;
}
int Skeleton::dof_count() const {
  int n = 0;
  for (const auto& j : joints) n += static_cast<int>(j.dofs.size());
  return n;
}
std::vector<std::string> Skeleton::dof_names() const {
  std::vector<std::string> names;
  for (const auto& j : joints)
    for (const auto& d : j.dofs) names.push_back(d.name);
  return names;
}

namespace {

const json& field(const json& obj, const char* key, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key)) throw Error(where, std::string("missing '") + key + "'");
  return obj.at(key);
}

std::string string_field(const json& obj, const char* key, const std::string& where) {
  const json& v = field(obj, key, where);
  if (!v.is_string() || v.get<std::string>().empty())
    throw Error(where, std::string("'") + key + "' must be a non-empty string");
  return v.get<std::string>();
}

}  // namespace

Skeleton skeleton_from_json(const json& j, const std::string& what) {
  Skeleton s;
  if (!j.is_object()) throw Error(what, "a skeleton must be a JSON object");
  if (j.contains("name") && j["name"].is_string()) s.name = j["name"].get<std::string>();
  const json& bones = field(j, "bones", what);
  if (!bones.is_array() || bones.empty()) throw Error(what, "'bones' must be a non-empty array");

  std::map<std::string, int> by_name;
  std::set<int> labels;
  std::vector<std::string> parent_names;
  for (std::size_t i = 0; i < bones.size(); ++i) {
    std::string where = what + ": bones[" + std::to_string(i) + "]";
    Bone b;
    b.name = string_field(bones[i], "name", where);
    where = what + ": bone '" + b.name + "'";
    const json& label = field(bones[i], "label", where);
    if (!label.is_number_integer()) throw Error(where, "'label' must be an integer");
    b.label = label.get<int>();
    if (b.label < 2) throw Error(where, "label " + std::to_string(b.label) +
                                            " is reserved (0 unlabeled, 1 background): use >= 2");
    if (!labels.insert(b.label).second)
      throw Error(where, "duplicate label " + std::to_string(b.label));
    if (!by_name.emplace(b.name, static_cast<int>(i)).second)
      throw Error(where, "duplicate bone name");
    const json& p = bones[i].contains("parent") ? bones[i]["parent"] : json();
    if (!p.is_null() && !p.is_string()) throw Error(where, "'parent' must be a bone name or null");
    parent_names.push_back(p.is_null() ? "" : p.get<std::string>());
    s.bones.push_back(b);
  }
  int roots = 0;
  for (std::size_t i = 0; i < s.bones.size(); ++i) {
    if (parent_names[i].empty()) {
      ++roots;
      continue;
    }
    auto it = by_name.find(parent_names[i]);
    if (it == by_name.end())
      throw Error(what, "bone '" + s.bones[i].name + "': unknown parent bone '" + parent_names[i] + "'");
    s.bones[i].parent = it->second;
  }
  if (roots != 1)
    throw Error(what, "the bone tree needs exactly one root (a bone with parent null), found " +
                          std::to_string(roots));
  for (std::size_t i = 0; i < s.bones.size(); ++i) {
    // Walking up must reach the root in fewer steps than there are bones.
    int b = static_cast<int>(i);
    for (std::size_t steps = 0; b >= 0; ++steps, b = s.bones[b].parent)
      if (steps > s.bones.size())
        throw Error(what, "the bone tree has a cycle through bone '" + s.bones[i].name + "'");
  }

  if (j.contains("joints")) {
    const json& joints = j["joints"];
    if (!joints.is_array()) throw Error(what, "'joints' must be an array");
    std::set<std::string> joint_names, dof_names;
    for (std::size_t i = 0; i < joints.size(); ++i) {
      std::string where = what + ": joints[" + std::to_string(i) + "]";
      Joint jt;
      jt.name = string_field(joints[i], "name", where);
      where = what + ": joint '" + jt.name + "'";
      if (!joint_names.insert(jt.name).second) throw Error(where, "duplicate joint name");
      std::string pn = string_field(joints[i], "parent", where);
      std::string cn = string_field(joints[i], "child", where);
      if (!by_name.count(pn)) throw Error(where, "unknown parent bone '" + pn + "'");
      if (!by_name.count(cn)) throw Error(where, "unknown child bone '" + cn + "'");
      jt.parent = by_name[pn];
      jt.child = by_name[cn];
      if (s.bones[jt.child].parent != jt.parent)
        throw Error(where, "bone '" + cn + "' has parent '" +
                               (s.bones[jt.child].parent < 0 ? std::string("(none)")
                                                            : s.bones[s.bones[jt.child].parent].name) +
                               "' in the bone tree, not '" + pn + "'");
      if (s.joint_of_child(jt.child) >= 0)
        throw Error(where, "bone '" + cn + "' is already moved by another joint");
      const json& nd = field(joints[i], "dofs", where);
      if (!nd.is_number_integer() || nd.get<int>() < 0 || nd.get<int>() > 2)
        throw Error(where, "'dofs' must be 0, 1 or 2, got " + nd.dump());
      int n = nd.get<int>();
      json names = joints[i].value("dof_names", json::array());
      json ranges = joints[i].value("range_deg", json::array());
      if (!names.is_array() || static_cast<int>(names.size()) != n)
        throw Error(where, std::to_string(n) + " DOFs but " +
                               std::to_string(names.is_array() ? names.size() : 0) + " dof_names");
      if (!ranges.is_array() || static_cast<int>(ranges.size()) != n)
        throw Error(where, std::to_string(n) + " DOFs but " +
                               std::to_string(ranges.is_array() ? ranges.size() : 0) +
                               " range_deg entries");
      for (int d = 0; d < n; ++d) {
        Dof dof;
        if (!names[d].is_string() || names[d].get<std::string>().empty())
          throw Error(where, "dof_names[" + std::to_string(d) + "] must be a non-empty string");
        dof.name = names[d].get<std::string>();
        if (!dof_names.insert(dof.name).second)
          throw Error(where, "duplicate DOF name '" + dof.name + "'");
        const json& r = ranges[d];
        if (!r.is_array() || r.size() != 2 || !r[0].is_number() || !r[1].is_number())
          throw Error(where, "range_deg[" + std::to_string(d) + "] must be [min, max]");
        dof.min_deg = r[0].get<double>();
        dof.max_deg = r[1].get<double>();
        if (!(dof.min_deg < dof.max_deg))
          throw Error(where, "DOF '" + dof.name + "': range min must be below max");
        jt.dofs.push_back(dof);
      }
      s.joints.push_back(jt);
    }
  }
  return s;
}

json skeleton_to_json(const Skeleton& s) {
  json bones = json::array(), joints = json::array();
  for (const auto& b : s.bones)
    bones.push_back({{"name", b.name},
                     {"label", b.label},
                     {"parent", b.parent < 0 ? json() : json(s.bones[b.parent].name)}});
  for (const auto& jt : s.joints) {
    json names = json::array(), ranges = json::array();
    for (const auto& d : jt.dofs) {
      names.push_back(d.name);
      ranges.push_back({d.min_deg, d.max_deg});
    }
    joints.push_back({{"name", jt.name},
                      {"parent", s.bones[jt.parent].name},
                      {"child", s.bones[jt.child].name},
                      {"dofs", jt.dofs.size()},
                      {"dof_names", names},
                      {"range_deg", ranges}});
  }
  return {{"name", s.name}, {"bones", bones}, {"joints", joints}};
}

Skeleton load_skeleton(const std::string& path) { return skeleton_from_json(io::read_json(path), path); }

void save_skeleton(const std::string& path, const Skeleton& s) { io::write_json(path, skeleton_to_json(s)); }

Skeleton default_skeleton() { return load_skeleton(share_file("skeleton.json")); }

}  // namespace hand::rig
