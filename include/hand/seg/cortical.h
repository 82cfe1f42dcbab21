#pragma once
// Full bones (cancellous core + dark cortical shell) of the neutral pose, the paper's second
// segmentation step: a 3D watershed [Meyer 1992] of the gradient magnitude in a band around
// the cancellous regions; the dark basins touching a bone's cancellous region are its cortex.
#include <string>

#include "hand/io/volume.h"

namespace hand::seg {

struct CorticalOptions {
  double band_mm = 2.5;        ///< the watershed runs within this of any cancellous voxel
  double max_cortex_mm = 1.2;  ///< cortex kept within this of its bone's cancellous region (measured best on the phantom)
  /// ... and, farther out up to dark_cortex_mm, the voxels of a cortical basin darker than
  /// dark_fraction times the bone's threshold: the shafts' cortex is thicker (1.2 mm plus the
  /// partial-volume layer) than the ends'. On the 12-pose 0.5 mm demo phantom: mean full-bone
  /// Dice 0.937 -> 0.958, worst bone above 2000 voxels 0.901 -> 0.942 (a plain cap of 1.4 or
  /// 1.6 mm instead loses: 0.927, 0.915, as the bright tissue outside the ends joins).
  double dark_cortex_mm = 1.5;
  double dark_fraction = 0.6;
  double sigma_mm = 0.5;       ///< Gaussian smoothing before the gradient
  int levels = 256;            ///< quantisation of the gradient for the flooding queue
  int grow_passes = 2;         ///< passes of growing into dark voxels next to the bone
};

struct CorticalSummary {
  int basins = 0, cortical_basins = 0;
  std::size_t band_voxels = 0, cortical_voxels = 0;
  double seconds = 0;
};

/// @param[in] mri         intensities (the volume segmented)
/// @param[in] cancellous  cancellous label map on the same grid (bone label ids, 0 elsewhere)
/// Returns the full-bone label map: every bone's cancellous voxels plus its cortex. Throws
/// hand::Error when the grids differ or there is no cancellous voxel.
///
/// 1. Distances d(v) to the nearest cancellous voxel and its bone n(v) (26-neighbour
///    Dijkstra, mm), up to band_mm: the band.
/// 2. Gradient magnitude of the Gaussian-smoothed volume in the band.
/// 3. Watershed by flooding from the regional minima with a bucket queue: every band voxel
///    belongs to one basin.
/// 4. Per bone b, Otsu's threshold T_b of the intensities of its band separates the dark shell
///    from the tissue around it. A basin is cortical for b when it touches b's cancellous
///    region and most of its voxels are below T_b; its voxels with n(v) = b and
///    d(v) <= max_cortex_mm join b, and those with d(v) <= dark_cortex_mm that are darker
///    than dark_fraction T_b.
/// 5. Partial-volume voxels of the shell's outer edge: band voxels below T_b next to b join
///    it (two passes), then a closing pass (a voxel with at least 4 of its 6 neighbours in b).
Volume segment_full(const Volume& mri, const Volume& cancellous, const CorticalOptions& options = {},
                    CorticalSummary* summary = nullptr);

}  // namespace hand::seg
