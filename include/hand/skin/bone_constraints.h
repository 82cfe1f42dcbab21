#pragma once
// htet's tet/constraints.json read back: which tet vertices move rigidly with which bone. The
// skinning weights (hskin) and the simulation's springs (hsim) both start from it.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "hand/rig/skeleton.h"
#include "hand/sim/constraints.h"

namespace hand::skin {

/// htet's constraints (one reader for hsim's springs and hskin's weights: sim::load_constraints).
using sim::BoneConstraint;
inline std::vector<BoneConstraint> load_bone_constraints(const std::string& path, const rig::Skeleton& skeleton,
                                                         int num_vertices) {
  return sim::load_constraints(path, skeleton, num_vertices);
}

/// Per skeleton bone, the bone whose world transform it has in every pose: itself for the root
/// and for a bone that a joint moves, else its parent's (rig::forward_kinematics gives a bone
/// without a joint its parent's transform: in the default hand the eight carpals move with the
/// capitate). Constraints remapped by it give the sum of the group's harmonic weights (the
/// problem is linear), so that the max_influences truncation never splits a rigid group.
std::vector<int> rigid_bone_of(const rig::Skeleton& skeleton);

}  // namespace hand::skin
