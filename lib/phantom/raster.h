#pragma once
// Imaging the synthetic hand: partial-volume sampling, bias field, Rician noise, and the
// truth label maps on the same grid.
#include <cstdint>

#include "hand/io/volume.h"
#include "scene.h"

namespace hand::phantom {

/// Nominal PD-weighted intensities per tissue (fat = 1000).
float tissue_intensity(int tissue);

struct RasterOptions {
  double noise = 0.03;     ///< Rician sigma / fat intensity
  double bias = 0.2;       ///< bias field amplitude
  int supersample = 3;     ///< per axis, at voxels near a tissue boundary
  std::uint64_t seed = 1;  ///< noise and bias field
};

struct PoseImages {
  Volume mri;         ///< intensities
  Volume cancellous;  ///< bone label ids of the cancellous cores at voxel centres
  Volume full;        ///< bone label ids of the whole bones
  Volume tissue;      ///< Tissue ids
  double supersampled_fraction = 0;
};

/// A grid with axes `direction` (orthonormal columns) and isotropic `voxel` that holds the
/// whole hand of `scene` with a margin.
Volume pose_grid(const Scene& scene, double voxel, const Eigen::Matrix3d& direction, double margin_mm = 3.0);

/// Images `scene` on `grid` (its geometry only). Bone label ids from `labels` (per bone).
/// Deterministic for a given seed, whatever the number of threads.
PoseImages rasterise(const Scene& scene, const Volume& grid, const std::vector<int>& labels,
                     const RasterOptions& options);

/// splitmix64: the counter-based generator behind the noise (no shared state between threads).
std::uint64_t mix64(std::uint64_t x);

}  // namespace hand::phantom
