#include "hand/skin/skin_animation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "hand/core/format.h"
#include "hand/core/progress.h"
#include "hand/io/csv.h"
#include "hand/io/output.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/sim/contact.h"
#include "hand/sim/embed.h"
#include "hand/skin/lbs.h"

namespace hand::skin {
namespace fs = std::filesystem;

namespace {

// The surface's weights: harmonic on the tets (rigid groups merged), carried to the surface.
SkinWeights surface_weights(const sim::SimInputs& in, const TriMesh& surface, int influences, SkinningReport& r) {
  const std::vector<int> group = rigid_bone_of(in.skeleton);
  std::vector<BoneConstraint> c = in.constraints;
  for (BoneConstraint& b : c) b.bone = group[static_cast<std::size_t>(b.bone)];
  WeightOptions all;
  all.max_influences = 0;
  const SkinWeights tet = harmonic_bone_weights(in.mesh.V, in.mesh.T, c, static_cast<int>(in.skeleton.bones.size()),
                                                all, &r.weights);
  const sim::Embedding e = sim::embed_points(in.mesh.V, in.mesh.T, surface.V);
  WeightOptions keep;
  keep.max_influences = influences;
  const SkinWeights kept = interpolate_weights(tet, in.mesh.T, e.tet, e.barycentric, keep);
  return kept;
}

}  // namespace

std::vector<std::string> skinning_csv_header() {
  return {"frame", "name", "volume_mm3", "volume_change_percent", "max_penetration_mm", "penetrating_vertices",
          "seconds"};
}

SkinningReport skin_animation(const sim::SimInputs& in, const rig::Animation& anim, const TriMesh& surface,
                              const std::string& out, int influences, bool replace) {
  SkinningReport r;
  const SkinWeights W = surface_weights(in, surface, influences, r);
  const sim::BoneCollider bones(in.inner, static_cast<int>(in.skeleton.bones.size()),
                                std::vector<char>(static_cast<std::size_t>(surface.V.rows()), 1), surface.V);
  const double neutral = mesh::mesh_stats(surface.V, surface.F).volume;
  const std::vector<std::string> names = sim::frame_names(anim);
  io::StagedFolder staged(out, replace ? io::StagedFolder::Mode::Replace : io::StagedFolder::Mode::Merge);
  io::CsvTable table;
  table.header = skinning_csv_header();
  std::vector<double> seconds;
  Progress progress("hskin frames", anim.frames.size());
  for (std::size_t f = 0; f < anim.frames.size(); ++f) {
    Timer t;
    const std::vector<rig::Rigid> B = rig::neutral_kinematics(in.skeleton, in.rig, anim.frames[f]);
    const Eigen::MatrixXd P = lbs(surface.V, W, B);
    io::write_mesh(staged.file(names[f] + ".obj"), P, surface.F);
    const double volume = mesh::mesh_stats(P, surface.F).volume, change = 100 * (volume / neutral - 1);
    std::vector<sim::PlanePenalty> found;
    const sim::ContactReport c = bones.detect(P, B, 1.0, found);
    seconds.push_back(t.seconds());
    table.rows.push_back({std::to_string(f), names[f], fixed(volume, 1), fixed(change, 3), fixed(c.max_depth_mm, 3),
                          std::to_string(c.contacts), fixed(seconds.back(), 3)});
    if (std::abs(change) > std::abs(r.max_volume_change_percent)) r.max_volume_change_percent = change;
    r.max_penetration_mm = std::max(r.max_penetration_mm, c.max_depth_mm);
    progress.advance();
  }
  progress.finish();
  io::write_csv(staged.file("frames.csv"), table);
  staged.commit();
  std::sort(seconds.begin(), seconds.end());
  r.seconds_per_frame = seconds[seconds.size() / 2];
  r.rows = table.rows;
  return r;
}

}  // namespace hand::skin
