#pragma once
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <utility>
#include <vector>

namespace hand::rig {

/// One bone: a rigid body with a label id in the segmentation label maps (>= 2; in seed maps
/// 0 is unlabeled and 1 background) and a parent in the bone tree (-1 for the root).
struct Bone {
  std::string name;
  int label = 0;
  int parent = -1;
};

/// One degree of freedom of a joint, angles in degrees, zero at the neutral pose.
struct Dof {
  std::string name;
  double min_deg = 0, max_deg = 0;  ///< range of motion
};

/// A joint between a parent bone and a child bone with 0, 1 or 2 rotational DOFs
/// (0: a fixed rigid offset fitted from data, like CMC II and III in the paper).
/// Bones with a parent but no joint (the carpals) move rigidly with their parent.
struct Joint {
  std::string name;
  int parent = -1, child = -1;  ///< bone indices
  std::vector<Dof> dofs;
};

/// The bone tree and its joints, as in skeleton.json:
///   {"name": ..., "bones": [{"name", "label", "parent": name|null}],
///    "joints": [{"name", "parent", "child", "dofs": N,
///                "dof_names": [...], "range_deg": [[min, max], ...]}]}
struct Skeleton {
  std::string name;
  std::vector<Bone> bones;
  std::vector<Joint> joints;

  int bone_index(const std::string& name) const;  ///< -1 if absent
  int bone_with_label(int label) const;           ///< -1 if absent
  int joint_index(const std::string& name) const; ///< -1 if absent
  int joint_of_child(int bone) const;             ///< the joint that moves `bone`, or -1
  int root() const;
  std::vector<int> children(int bone) const;
  /// Bones ordered so that every parent comes before its children (root first).
  std::vector<int> topological_order() const;
  int dof_count() const;
  /// All DOF names in joint order (the columns of anim/*.csv and truth/angles.csv).
  std::vector<std::string> dof_names() const;
};

/// Builds and validates a skeleton; `what` names the source in errors. Throws hand::Error
/// for: missing fields, duplicate bone/joint/DOF names, duplicate or reserved (< 2) labels,
/// unknown bones, not exactly one root, a cycle, a joint whose parent is not the child's
/// parent bone, two joints moving one bone, a DOF count other than 0/1/2 or one that does
/// not match the names and ranges, a range with min >= max.
Skeleton skeleton_from_json(const nlohmann::json& j, const std::string& what);
nlohmann::json skeleton_to_json(const Skeleton& skeleton);

Skeleton load_skeleton(const std::string& path);
void save_skeleton(const std::string& path, const Skeleton& skeleton);

/// The default 27-bone, 19-joint (17 with DOFs), 23-DOF human right hand in share/.
Skeleton default_skeleton();

}  // namespace hand::rig
