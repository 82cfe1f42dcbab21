#pragma once
// Seed strokes drawn in 3D Slicer: a segmentation (.seg.nrrd) made into hseg's seed map.
#include <string>

#include "hand/io/volume.h"
#include "hand/io/volume_io.h"
#include "hand/rig/skeleton.h"

namespace hand::seg {

/// What seeds_from_slicer did with the segmentation's voxels.
struct SlicerSeedReport {
  std::size_t voxels = 0;       ///< seed voxels written
  std::size_t overlapping = 0;  ///< voxels two segments of different labels claim: left unlabeled
  std::size_t outside = 0;      ///< segment voxels outside the scan: dropped
};

/// The seed map (0 unlabeled, 1 background, bone label ids) on the grid of `mri` from a 3D
/// Slicer segmentation read from `path`. Each segment's name is a bone of `skeleton` (any case:
/// "mc1", "Capitate") or "background" (also "bg"); Slicer's own label values do not matter.
/// The segmentation may be cropped to its segments (as Slicer saves it) but must lie on the
/// scan's voxel grid: the same spacing and directions, an origin a whole number of voxels
/// away. Voxels two segments claim with different labels are left unlabeled, voxels outside
/// the scan are dropped (both counted in `report`). Throws hand::Error(path, ...) for a
/// segment that names no bone, two segments with one bone's name, or another grid.
Volume seeds_from_slicer(const io::SlicerSegmentation& segmentation, const rig::Skeleton& skeleton,
                         const Volume& mri, const std::string& path, SlicerSeedReport* report = nullptr);

}  // namespace hand::seg
