#pragma once
// The subject folder, the contract between the stages (DESIGN.md, "The subject folder"): the
// path of every stage's output for a subject and pose, the poses present, and the check that
// an input exists with a message naming the stage that makes it. Each tool's subject mode
// takes its paths from here, so that the layout is spelled out once.
//
//   const fs::path dir(subject_dir);
//   subject::require(dir, subject::transforms(dir));   // "...: missing (run hreg --subject DIR)"
//   for (const std::string& pose : subject::find_poses(dir, subject::PoseData::BoneMeshes))
//     read(subject::bone_meshes(dir, pose, subject::Mode::Cancellous));
#include <filesystem>
#include <string>
#include <vector>

namespace hand::subject {

using Path = std::filesystem::path;

/// The neutral pose, whose meshes every other pose is registered from.
inline const std::string kNeutral = "p00";

/// Which bone a label map or mesh holds: the cancellous bone (every pose; registration) or
/// the full bone with its cortex (the neutral pose; the meshes that are moved and simulated).
enum class Mode { Cancellous, Full };

/// "cancellous" or "full", as in file names and hseg's --mode.
const char* mode_name(Mode mode);

/// Whether `name` is a pose name: "p" and two digits ("p00", "p07").
bool is_pose(const std::string& name);

/// The pose name of index `index` in [0, 99]: 0 -> "p00", 7 -> "p07".
std::string pose_name(int index);

// ---- Inputs -----------------------------------------------------------------------------

/// skeleton.json: bones (name, label, parent) and joints.
Path skeleton(const Path& dir);
/// mri/POSE.nii.gz: the scan of a pose.
Path mri(const Path& dir, const std::string& pose);
/// mri/POSE.png: mid slices of the scan (hphantom).
Path mri_picture(const Path& dir, const std::string& pose);
/// seeds/POSE.nii.gz: seed strokes (0 unlabeled, 1 background, bone labels).
Path seeds(const Path& dir, const std::string& pose);
/// skin/neutral.obj: optical scan of the neutral hand, in the MRI's world frame.
Path skin(const Path& dir);
/// skin/neutral.ply: the same skin with per-face crease labels (hphantom).
Path labelled_skin(const Path& dir);

// ---- Stage outputs ----------------------------------------------------------------------

/// seg/: the label maps (hseg).
Path seg_dir(const Path& dir);
/// seg/POSE-MODE.nii.gz: a pose's label map (hseg --mode MODE; full: p00 only).
Path labels(const Path& dir, const std::string& pose, Mode mode);
/// bones/: the surface meshes of every pose (hsurf).
Path bones_dir(const Path& dir);
/// bones/POSE/MODE/: one <bone>.obj per bone (hsurf; full: p00 only).
Path bone_meshes(const Path& dir, const std::string& pose, Mode mode);
/// FOLDER/BONE.obj: a bone's mesh in a folder of bone meshes (bones/POSE/MODE/, reg/POSE/).
Path bone_mesh(const Path& folder, const std::string& bone);
/// reg/: the registration (hreg).
Path reg_dir(const Path& dir);
/// reg/transforms.json: per pose and bone, the world rigid motion neutral -> pose.
Path transforms(const Path& dir);
/// reg/POSE/: the registered full bone meshes of a pose, neutral connectivity.
Path registered_meshes(const Path& dir, const std::string& pose);
/// rig/: the fitted rig (hrig fit).
Path rig_dir(const Path& dir);
/// rig/rig.json: the fitted rig.
Path rig(const Path& dir);
/// rig/report.csv: per-joint errors (the paper's Table 1).
Path rig_report(const Path& dir);
/// rig/angles.csv: the fitted joint angles of every pose (a poses CSV).
Path rig_angles(const Path& dir);
/// tet/: the soft-tissue tet mesh (htet).
Path tet_dir(const Path& dir);
/// tet/hand.vtu: tet mesh with per-tet materials.
Path tet_mesh(const Path& dir);
/// tet/constraints.json: constrained vertices -> bone, triangle, barycentric coordinates.
Path tet_constraints(const Path& dir);
/// tet/summary.json: htet's figures.
Path tet_summary(const Path& dir);
/// tet/outer.obj: the remeshed skin.
Path tet_outer(const Path& dir);
/// tet/inner.obj: the merged bone surface.
Path tet_inner(const Path& dir);
/// tet/creases.ply: the remeshed skin with per-face crease labels.
Path tet_creases(const Path& dir);
/// anim/NAME.csv: a joint-angle animation (hrig sweep, ik, retarget).
Path animation(const Path& dir, const std::string& name);
/// sim/ANIM/: simulated skin per frame of animation ANIM (hsim).
Path sim_dir(const Path& dir, const std::string& anim);
/// skinning/ANIM/: the linear-blend-skinning baseline of animation ANIM (hskin).
Path skinning_dir(const Path& dir, const std::string& anim);
/// pictures/: PNGs of every stage (hview).
Path pictures_dir(const Path& dir);

// ---- Ground truth (hphantom only) -------------------------------------------------------

/// truth/
Path truth_dir(const Path& dir);
/// truth/seg/POSE-MODE.nii.gz (every pose, both modes).
Path truth_labels(const Path& dir, const std::string& pose, Mode mode);
/// truth/bones/POSE/MODE/ (every pose, both modes).
Path truth_bone_meshes(const Path& dir, const std::string& pose, Mode mode);
/// truth/tissue/POSE.nii.gz: the tissue classes of a pose.
Path truth_tissue(const Path& dir, const std::string& pose);
/// truth/skin/POSE.obj: the skin of a pose.
Path truth_skin(const Path& dir, const std::string& pose);
/// truth/transforms.json: the exact motions, keyed like reg/transforms.json.
Path truth_transforms(const Path& dir);
/// truth/rig.json: the rig that made the poses.
Path truth_rig(const Path& dir);
/// truth/angles.csv: the joint angles of every pose.
Path truth_angles(const Path& dir);
/// truth/phantom.json: hphantom's options and tissue table.
Path truth_phantom(const Path& dir);

// ---- Poses present and inputs required --------------------------------------------------

/// What find_poses() looks for per pose.
enum class PoseData {
  Mri,         ///< mri/POSE.nii.gz
  Seeds,       ///< seeds/POSE.nii.gz
  Labels,      ///< seg/POSE-cancellous.nii.gz
  BoneMeshes,  ///< the folder bones/POSE/cancellous/
  Registered,  ///< the folder reg/POSE/
};

/// The poses of the subject at `dir` that have `what`, sorted ("p00" first when present);
/// empty when the stage's folder is missing.
std::vector<std::string> find_poses(const Path& dir, PoseData what);

/// What makes `path` of the subject at `dir`, from the library's one table of the subject
/// folder: "run hsurf --subject DIR --pose p03" (DIR as given), or for the inputs from outside
/// (scans, seeds, skin) where they come from. Empty when `path` is not in the table.
std::string maker(const Path& dir, const Path& path);

/// Throws hand::Error(path, "missing (MAKER)") unless `path` exists, MAKER from maker()
/// ("missing" alone for a path outside the table).
void require(const Path& dir, const Path& path);

}  // namespace hand::subject
