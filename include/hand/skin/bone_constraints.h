#pragma once
// htet's tet/constraints.json read back: which tet vertices move rigidly with which bone. The
// skinning weights (hskin) and the simulation's springs (hsim) both start from it.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "hand/rig/skeleton.h"

namespace hand::skin {

/// A tet vertex that follows a bone rigidly (htet's tet::Constraint as written to
/// constraints.json); its target in a pose is bone transform * point.
struct BoneConstraint {
  int vertex = -1;  ///< tet vertex index (0-based, as in tet/hand.vtu)
  int bone = -1;    ///< skeleton bone index
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< neutral attachment point (world mm)
  bool nail = false;  ///< a nail vertex, attached to its distal phalanx without a bone triangle
};

/// Reads htet's constraints.json:
///   {"format": "mrihand-constraints", "version": 1, "tet_vertices": N,
///    "constraints": [{"vertex": i, "bone": "NAME", "point": [x, y, z],
///                     "triangle": t, "barycentric": [a, b, c]  |  "nail": true}, ...]}
/// (the triangle and barycentric coordinates, of inner.obj, are not kept: `point` is their
/// result). Throws hand::Error naming the file and the entry for another format or version, a
/// missing or non-integer vertex, a vertex outside [0, num_vertices) or listed twice, a bone
/// the skeleton does not have, a missing or non-finite point, and a "tet_vertices" other than
/// num_vertices (the constraints of another mesh). num_vertices < 0 skips the two checks
/// against the mesh.
std::vector<BoneConstraint> load_bone_constraints(const std::string& path,
                                                  const rig::Skeleton& skeleton, int num_vertices);

/// Per skeleton bone, the bone whose world transform it has in every pose: itself for the root
/// and for a bone that a joint moves, else its parent's (rig::forward_kinematics gives a bone
/// without a joint its parent's transform: in the default hand the eight carpals move with the
/// capitate). Constraints remapped by it give the sum of the group's harmonic weights (the
/// problem is linear), so that the max_influences truncation never splits a rigid group.
std::vector<int> rigid_bone_of(const rig::Skeleton& skeleton);

}  // namespace hand::skin
