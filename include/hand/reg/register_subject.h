#pragma once
// hreg's subject mode (issue 5): every pose of a subject folder registered from the neutral
// pose, refined on the scans, and written to reg/ as one staged folder.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/reg/register_pose.h"
#include "hand/rig/rig.h"

namespace hand::reg {

/// Whether a bone's registration fails the run: no overlap left (TooFewPairs) or a trimmed
/// RMS above max_rms_mm.
bool registration_failed(const RegisterSummary& summary, double max_rms_mm);

/// The figures of one registration as transforms.json and --summary list them: rms_mm,
/// inlier_fraction, iterations, status, hypothesis, failed, and with a refinement "image".
nlohmann::json registration_figures(const RegisterSummary& summary, bool failed);
nlohmann::json registration_figures(const BoneRegistration& bone, bool failed);

struct SubjectRegisterOptions {
  RegisterOptions registration;
  ImageRefineOptions image;
  /// Refine on the scans (mri/pNN.nii.gz with seg/p00-cancellous.nii.gz) when they exist.
  bool use_image = true;
  double max_rms_mm = 0.5;      ///< a bone with a larger trimmed RMS fails (registration_failed)
  bool allow_failures = false;  ///< write reg/ despite failed bones
  int smooth = 0;               ///< Laplacian smoothing levels of the full meshes written
};

struct SubjectRegisterSummary {
  std::vector<std::string> poses;  ///< the poses registered (every pNN but p00 with meshes)
  bool image_refinement = false;   ///< the templates were built: poses refined on their scans
  /// What reg/transforms.json holds: p00 identities and every present bone of every pose,
  /// with its registration_figures().
  rig::PoseTransforms transforms;
  int registered = 0;          ///< bone registrations (present in p00 and the pose)
  int failed = 0;              ///< of those, registration_failed()
  int skipped = 0;             ///< bone-poses with a mesh missing
  int image_refine_tried = 0;  ///< bone-poses refine_pose() tried
  int image_refined = 0;       ///< and accepted
  double max_rms_mm = 0;
  std::vector<std::string> failures;  ///< "pNN/bone: RMS ... mm, inliers ...%" per failure
  bool written = false;               ///< reg/ was written (no failure, or allow_failures)
  double read_seconds = 0, register_seconds = 0, write_seconds = 0;
};

/// The subject folder's meshes in memory, like skeleton.bones (empty F: missing).
struct SubjectMeshes {
  std::vector<TriMesh> neutral;             ///< bones/p00/cancellous/
  std::vector<TriMesh> full;                ///< bones/p00/full/
  std::vector<std::vector<TriMesh>> posed;  ///< bones/POSE/cancellous/ of each pose
};

/// Reads the neutral and every pose's meshes, folders in parallel; a missing mesh is
/// warned about and left empty.
SubjectMeshes read_subject_meshes(const std::string& dir, const rig::Skeleton& skeleton,
                                  const std::vector<std::string>& poses);

/// Registers every pose of the subject at `dir` (subject::find_poses BoneMeshes, but p00):
/// register_pose() on each pose in parallel while the refinement's templates are built from
/// the neutral scan and labels, then refine_pose() on each pose's scan; the figures are
/// collected, and reg/ (transforms.json and reg/POSE/<bone>.obj, the full neutral meshes
/// moved) is written as one folder swapped in at the end, unless a bone failed and not
/// options.allow_failures. Throws hand::Error for a missing or unreadable input (naming the
/// stage that makes it) or a write that fails (reg/ then stays as it was).
SubjectRegisterSummary register_subject(const std::string& dir, const SubjectRegisterOptions& options);

}  // namespace hand::reg
