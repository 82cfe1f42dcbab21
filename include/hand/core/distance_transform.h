#pragma once
// Exact Euclidean distance transform of a binary grid [Felzenszwalb & Huttenlocher 2012].
#include <Eigen/Core>
#include <vector>

namespace hand {

/// Euclidean distance (mm) from the centre of every node of an n.x by n.y by n.z grid
/// (x fastest) to the centre of the nearest node where `feature` is non-zero; separable,
/// exact, O(#nodes). Anisotropic spacing is respected. With no feature node every distance
/// is about 1e10 (finite).
/// @param[in] n        grid size
/// @param[in] feature  n.prod() flags
/// @param[in] spacing  node spacing along x, y, z (mm, > 0)
std::vector<double> distance_transform(const Eigen::Vector3i& n, const std::vector<char>& feature,
                                       const Eigen::Vector3d& spacing);

}  // namespace hand
