#pragma once
#include <vector>

#include "hand/io/volume.h"

namespace hand {

/// Separable Gaussian blur of a volume's values with a standard deviation of sigma_mm in
/// world units along every axis (sigma_mm / spacing voxels per axis; the kernel is cut at
/// 3 sigma and normalised), edges clamped. sigma_mm <= 0: the values unchanged.
std::vector<float> gaussian_blur(const Volume& v, double sigma_mm);
/// The same with its own sigma (mm) along each grid axis; an axis with sigma <= 0 is left alone.
std::vector<float> gaussian_blur(const Volume& v, const Eigen::Vector3d& sigma_mm);

}  // namespace hand
