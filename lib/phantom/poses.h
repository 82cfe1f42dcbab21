#pragma once
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "hand/rig/rig.h"

namespace hand::phantom {

struct PoseSpec {
  std::string description;
  rig::Angles angles;
};

/// "p00", "p01", ...
std::string pose_name(int pose);

/// The 12 built-in poses, neutral first.
std::vector<PoseSpec> builtin_poses();

/// The whole hand's motion in the scanner between the neutral scan and pose `pose`
/// (identity for pose 0): 1.5-4° and 1-4 mm, drawn from `seed`.
Eigen::Isometry3d root_motion(int pose, std::uint64_t seed);

/// Every bone's transform (neutral world -> pose world) in each of `poses`, keyed as in
/// truth/transforms.json ("pNN", bone name): the rig's forward kinematics from pose p's
/// root_motion(p, seed). hphantom writes exactly these for its truth rig.
rig::PoseTransforms pose_transforms(const rig::Skeleton& skeleton, const rig::Rig& rig,
                                    const std::vector<PoseSpec>& poses, std::uint64_t seed);

/// Throws hand::Error naming `what` when an angle is unknown or outside its range.
void check_pose_angles(const rig::Skeleton& skeleton, const rig::Angles& angles, const std::string& what);

}  // namespace hand::phantom
