#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "hand/io/volume.h"
#include "raster.h"
#include "scene.h"

namespace hand::phantom {

struct SeedStats {
  std::size_t bone_voxels = 0, background_voxels = 0;
  int bone_strokes = 0, background_strokes = 0;
  int bones_without_seeds = 0;
  double fraction = 0;  ///< seeded voxels / all voxels
};

/// ITK-SNAP-style seed map for one pose: 0 unlabeled, 1 background, bone label ids.
/// Deterministic for a given seed.
Volume make_seeds(const Scene& scene, const PoseImages& images, const std::vector<int>& labels,
                  std::uint64_t seed, SeedStats* stats = nullptr);

}  // namespace hand::phantom
