#include "hand/skin/bone_constraints.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <unordered_set>

#include "hand/core/error.h"
#include "hand/io/json.h"

namespace hand::skin {
std::vector<int> rigid_bone_of(const rig::Skeleton& skeleton) {
  std::vector<int> of(skeleton.bones.size());
  for (int b : skeleton.topological_order()) {  // parents first
    const int parent = skeleton.bones[b].parent;
    of[b] = parent < 0 || skeleton.joint_of_child(b) >= 0 ? b : of[parent];
  }
  return of;
}

}  // namespace hand::skin
