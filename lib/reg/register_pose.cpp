#include "hand/reg/register_pose.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>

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
  auto refinable = [&](std::size_t b) {
    const BoneRegistration& r = bones[b];
    return r.present && r.summary.icp.status != IcpStatus::TooFewPairs && templates[b].points.cols() > 0;
  };
  // Where the kept refinement of each bone started: ICP's result or the alternative chosen.
  std::vector<Eigen::Isometry3d> start(bones.size());
  for (std::size_t b = 0; b < bones.size(); ++b) start[b] = bones[b].transform;
  // Pass 1: every bone on its own region, from ICP's result and its alternatives. Bones in
  // parallel (TBB; nested in hreg's parallel poses, this evens out the last pose's load).
  // isolate: a thread waiting here must not pick up another of hreg's poses (and its scan).
  tbb::this_task_arena::isolate([&] {
  tbb::parallel_for(std::size_t(0), bones.size(), [&](std::size_t b) {
    if (!refinable(b)) return;
    BoneRegistration& r = bones[b];
    r.image_tried = true;
    // The best match near a hypothesis: where the refinement got to, also when that was too
    // uncertain to use as the transform (a flip is told apart all the same); else its start.
    const Eigen::Isometry3d icp_result = r.transform;
    r.transform = refine_with_image(templates[b], pose_scan, r.transform, options, &r.image);
    Eigen::Isometry3d best = r.image.accepted || r.image.too_uncertain ? r.image.found : icp_result;
    for (const RegisterCandidate& c : r.summary.alternatives) {
      ImageRefineSummary s;
      const Eigen::Isometry3d T = refine_with_image(templates[b], pose_scan, c.transform, options, &s);
      if (!(s.accepted || s.too_uncertain)) continue;
      // Both matches judged at one robust scale (each refinement's own comes from its start).
      const double scale = r.image.scale > 0 ? std::min(r.image.scale, s.scale) : s.scale;
      if (image_residual(templates[b], pose_scan, s.found, scale, options) <
          0.8 * image_residual(templates[b], pose_scan, best, scale, options)) {
        best = s.found;
        r.transform = T;
        r.image = s;
        r.summary.hypothesis = c.hypothesis + " (chosen on the scans)";
        start[b] = c.transform;
      }
    }
  });
  });
  // Pass 2: a bone whose neighbours moved with it (within together_deg and together_mm after
  // pass 1) is refined again on its region together with theirs, the voxels between them
  // included: small bones packed in a block (the carpals) gain most.
  std::vector<Eigen::Isometry3d> first(bones.size());
  std::vector<char> accepted(bones.size());
  for (std::size_t b = 0; b < bones.size(); ++b) {
    first[b] = bones[b].transform;
    accepted[b] = refinable(b) && bones[b].image.accepted;
  }
  tbb::this_task_arena::isolate([&] {
  tbb::parallel_for(std::size_t(0), bones.size(), [&](std::size_t b) {
    if (!accepted[b]) return;
    const ImageTemplate& t = templates[b];
    std::vector<int> together;
    for (Eigen::Index k = 0; k < t.neighbour.size(); ++k) {
      const int l = t.neighbour[k];
      if (!l || std::find(together.begin(), together.end(), l) != together.end()) continue;
      for (std::size_t j = 0; j < bones.size(); ++j) {
        if (j == b || templates[j].label != l || !accepted[j]) continue;
        const Eigen::Isometry3d D = first[j].inverse() * first[b];
        if (Eigen::AngleAxisd(D.linear()).angle() * 180 / 3.14159265358979323846 <= options.together_deg &&
            (D * t.centroid - t.centroid).norm() <= options.together_mm)
          together.push_back(l);
      }
    }
    if (together.empty()) return;
    // Only when the neighbours add a good share of voxels (small bones packed among others):
    // a few more voxels at a long bone's ends change nothing but the time.
    Eigen::Index own = 0, added = 0;
    for (Eigen::Index k = 0; k < t.neighbour.size(); ++k) {
      const int l = t.neighbour[k];
      own += !l;
      added += l && std::find(together.begin(), together.end(), l) != together.end();
    }
    if (added < options.together_share * own) return;
    ImageRefineSummary s;
    const Eigen::Isometry3d T = refine_with_image(t, pose_scan, first[b], options, &s, together);
    if (!s.accepted) return;
    // The change is measured, limited and reported from where pass 1 started, as for a bone
    // that pass 2 leaves alone; the residuals are this pass's (its larger region).
    s.change_deg = Eigen::AngleAxisd((T * start[b].inverse()).linear()).angle() * 180 / 3.14159265358979323846;
    s.change_mm = (T * t.centroid - start[b] * t.centroid).norm();
    if (s.change_deg > options.max_change_deg || s.change_mm > options.max_change_mm) return;
    bones[b].transform = T;
    bones[b].image = s;
  });
  });
}

void update_surface_figures(const std::vector<TriMesh>& neutral, const std::vector<TriMesh>& posed,
                            std::vector<BoneRegistration>& bones, const IcpOptions& options) {
  if (neutral.size() != bones.size() || posed.size() != bones.size())
    throw Error("update_surface_figures: " + std::to_string(neutral.size()) + " neutral and " +
                std::to_string(posed.size()) + " posed meshes for " + std::to_string(bones.size()) + " bones");
  IcpOptions o = options;
  o.max_iterations = 0;  // evaluate at the transform, do not move it
  o.coarse_points = 0;
  for (std::size_t b = 0; b < bones.size(); ++b) {
    BoneRegistration& r = bones[b];
    if (!r.present || !r.image_tried) continue;
    IcpSummary e;
    icp(neutral[b].V, IcpTarget(posed[b].V, posed[b].F), r.transform, o, &e);
    r.summary.icp.rms_mm = e.rms_mm;
    r.summary.icp.inlier_fraction = e.inlier_fraction;
    if (e.status == IcpStatus::TooFewPairs) {
      r.summary.icp.status = IcpStatus::TooFewPairs;
      r.summary.icp.message = e.message;
    }
  }
}

}  // namespace hand::reg
