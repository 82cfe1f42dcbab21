#include "hand/reg/register_pose.h"

#include "hand/core/error.h"

namespace hand::reg {

std::vector<BoneRegistration> register_pose(const rig::Skeleton& skeleton,
                                            const std::vector<TriMesh>& neutral,
                                            const std::vector<TriMesh>& posed,
                                            const RegisterOptions& options,
                                            const Eigen::Isometry3d& root_initial) {
  const std::size_t nb = skeleton.bones.size();
  if (neutral.size() != nb || posed.size() != nb)
    throw Error("register_pose: " + std::to_string(neutral.size()) + " neutral and " +
                std::to_string(posed.size()) + " posed meshes for " + std::to_string(nb) +
                " bones of skeleton '" + skeleton.name + "'");
  std::vector<BoneRegistration> out(nb);
  std::vector<Eigen::Isometry3d> start(nb, root_initial);
  for (int b : skeleton.topological_order()) {
    const int p = skeleton.bones[b].parent;
    Eigen::Isometry3d init = root_initial;
    if (p >= 0)
      init = out[p].present && out[p].summary.icp.status != IcpStatus::TooFewPairs
                 ? out[p].transform
                 : start[p];
    start[b] = init;
    BoneRegistration& r = out[b];
    if (neutral[b].F.rows() == 0 || posed[b].F.rows() == 0) continue;
    IcpTarget target(posed[b].V, posed[b].F);
    r.transform = register_rigid(neutral[b].V, target, init, options, &r.summary);
    r.present = true;
  }
  return out;
}

void refine_pose(const std::vector<ImageTemplate>& templates, const Volume& pose_scan,
                 std::vector<BoneRegistration>& bones, const ImageRefineOptions& options) {
  if (templates.size() != bones.size())
    throw Error("refine_pose: " + std::to_string(templates.size()) + " templates for " +
                std::to_string(bones.size()) + " bones");
  for (std::size_t b = 0; b < bones.size(); ++b) {
    BoneRegistration& r = bones[b];
    if (!r.present || r.summary.icp.status == IcpStatus::TooFewPairs || templates[b].points.cols() == 0)
      continue;
    r.image_tried = true;
    // The residual of the transform each refinement returns.
    auto residual = [](const ImageRefineSummary& s) { return s.accepted ? s.residual_final : s.residual_initial; };
    r.transform = refine_with_image(templates[b], pose_scan, r.transform, options, &r.image);
    for (const RegisterCandidate& c : r.summary.alternatives) {
      ImageRefineSummary s;
      const Eigen::Isometry3d T = refine_with_image(templates[b], pose_scan, c.transform, options, &s);
      if (s.accepted && s.residual_final < 0.8 * residual(r.image)) {
        r.transform = T;
        r.image = s;
        r.summary.hypothesis = c.hypothesis + " (chosen on the scans)";
      }
    }
  }
}

}  // namespace hand::reg
