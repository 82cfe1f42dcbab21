#pragma once
// htet's bone constraints (tet/constraints.json) and the springs they give per frame: each
// constrained tet vertex follows a point of its bone rigidly (PAPER.md section 4).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/sim/static_solve.h"

namespace hand::sim {

/// One constrained tet vertex: its target is bone transform * point.
struct BoneConstraint {
  int vertex = -1;
  int bone = -1;  ///< index into skeleton.bones
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< neutral world (mm)
  bool nail = false;  ///< a nail vertex of the skin, not a point of the bone's surface
};

/// Reads tet/constraints.json ({"format": "mrihand-constraints", "version": 1, "tet_vertices",
/// "constraints": [{"vertex", "bone", "point", "nail"?}, ...]}).
/// Throws hand::Error naming the file and the entry for a bad format or version, a bone the
/// skeleton does not have, a vertex outside [0, num_vertices), a vertex constrained twice, a
/// non-finite point, or a tet_vertices count that is not num_vertices (the constraints of
/// another mesh).
std::vector<BoneConstraint> load_constraints(const std::string& path, const rig::Skeleton& skeleton,
                                             int num_vertices);

/// The springs of one frame: vertex c.vertex pulled to bones[c.bone] * c.point.
/// @param[in] bones      world transform of every bone (rig::forward_kinematics)
/// @param[in] stiffness  N/mm
std::vector<Spring> bone_springs(const std::vector<BoneConstraint>& constraints,
                                 const std::vector<rig::Rigid>& bones, double stiffness);

}  // namespace hand::sim
