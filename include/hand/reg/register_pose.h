#pragma once
// All bones of one pose, walking the skeleton tree (issue 5).
#include <Eigen/Geometry>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/reg/image_refine.h"
#include "hand/reg/register_rigid.h"
#include "hand/rig/skeleton.h"

namespace hand::reg {

/// One bone's registration in one pose.
struct BoneRegistration {
  bool present = false;  ///< false: the bone's mesh is missing (in neutral or the pose)
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();  ///< world neutral -> pose
  RegisterSummary summary;
  bool image_tried = false;  ///< refine_pose() ran on this bone
  ImageRefineSummary image;  ///< its figures (image.accepted: transform is the refined one)
};

/// Registers each bone's neutral mesh onto its mesh in the pose with register_rigid, in
/// skeleton.topological_order(): the root starts from `root_initial`, every other bone from
/// its parent's registered motion (a missing parent passes its own start on). The bones are
/// independent otherwise; no joint constraint is imposed.
/// @param[in] neutral  skeleton.bones.size() meshes (empty F: missing)
/// @param[in] posed    skeleton.bones.size() meshes (empty F: missing)
/// Throws hand::Error when the counts differ from the skeleton's, or like icp().
std::vector<BoneRegistration> register_pose(const rig::Skeleton& skeleton,
                                            const std::vector<TriMesh>& neutral,
                                            const std::vector<TriMesh>& posed,
                                            const RegisterOptions& options = {},
                                            const Eigen::Isometry3d& root_initial =
                                                Eigen::Isometry3d::Identity());

/// Refines, in place, every bone of one pose that register_pose() placed (present, with
/// enough pairs) by refine_with_image() from its surface registration, and also from each of
/// its RegisterSummary::alternatives: an alternative whose refined residual is below 0.8 times
/// the chosen hypothesis's replaces it (summary.hypothesis then says so), refined when that
/// refinement is sure enough (ImageRefineOptions::max_sigma_deg), else as ICP left it. Then, for each bone
/// whose neighbours moved with it (ImageRefineOptions::together_deg / together_mm /
/// together_share), once more
/// with their voxels near it too (image.neighbours says how many). templates: like
/// skeleton.bones (image_templates() of the neutral scan and its labels); pose_scan: the
/// pose's scan. A bone whose template is empty is left as it is.
/// Throws hand::Error when the counts differ.
void refine_pose(const std::vector<ImageTemplate>& templates, const Volume& pose_scan,
                 std::vector<BoneRegistration>& bones, const ImageRefineOptions& options = {});

/// The surface figures (IcpSummary rms_mm and inlier_fraction; status TooFewPairs when the
/// pairs are gone) of every bone that refine_pose tried, evaluated at its transform as ICP
/// measures them, so that they describe the transform written (refined, or from another
/// hypothesis) and not the ICP result it replaced. Meshes as for register_pose.
void update_surface_figures(const std::vector<TriMesh>& neutral, const std::vector<TriMesh>& posed,
                            std::vector<BoneRegistration>& bones, const IcpOptions& options = {});

}  // namespace hand::reg
