#pragma once
// hskin's run: linear blend skinning of a surface through the frames of an animation with
// harmonic bone weights from htet's tets (the paper's baseline, its Fig. 17).
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/rig/anim.h"
#include "hand/sim/simulate.h"
#include "hand/skin/skin_weights.h"

namespace hand::skin {

struct SkinningReport {
  std::vector<std::vector<std::string>> rows;  ///< frames.csv (skinning_csv_header)
  WeightSummary weights;                       ///< of the tet weights
  double max_volume_change_percent = 0;        ///< over the frames, signed value of the largest |change|
  double max_penetration_mm = 0;               ///< deepest surface vertex inside a bone
  double seconds_per_frame = 0;                ///< median
};

/// Skins `surface` (in the neutral frame of the tets) through every frame of `anim` and writes
/// NAME.obj per frame (sim::frame_names) and frames.csv into `out` (staged: all or nothing).
/// Bones without a joint of their own are merged into the bone that moves them (rigid_bone_of)
/// before the weights are truncated to `influences` per point (0: all).
SkinningReport skin_animation(const sim::SimInputs& in, const rig::Animation& anim, const TriMesh& surface,
                              const std::string& out, int influences, bool replace);

std::vector<std::string> skinning_csv_header();

}  // namespace hand::skin
