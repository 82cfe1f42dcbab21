#pragma once
// Linear blend skinning: the paper's baseline against the FEM simulation (hskin).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "hand/skin/skin_weights.h"

namespace hand::skin {

/// Linear blend skinning of neutral positions by bone transforms:
/// \f[ x_i = \Big( \sum_b w_{ib} M_b \Big) \bar x_i \f]
/// TBB-parallel over points. A point with an empty weight row keeps its neutral position.
/// @param[in] V_neutral        #P by 3 neutral positions (world mm)
/// @param[in] weights          #P by #bones (interpolate_weights for a skin, or the tet
///                             vertices' own)
/// @param[in] bone_transforms  #bones world transforms neutral -> pose (rig::Rigid, as
///                             rig::forward_kinematics gives them)
/// @return #P by 3 posed positions
/// Throws hand::Error when the sizes disagree.
Eigen::MatrixXd lbs(const Eigen::MatrixXd& V_neutral, const SkinWeights& weights,
                    const std::vector<Eigen::Isometry3d>& bone_transforms);

}  // namespace hand::skin
