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

}  // namespace hand::reg
