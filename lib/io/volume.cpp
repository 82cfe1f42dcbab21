#include "hand/io/volume.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "hand/core/error.h"

namespace hand {

Volume::Volume(const Eigen::Vector3i& d, const Eigen::Vector3d& s, float value)
    : dims(d), spacing(s) {
  data.assign(size(), value);
}

Eigen::Matrix4d Volume::index_to_world() const {
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A.topLeftCorner<3, 3>() = direction * spacing.asDiagonal();
  A.topRightCorner<3, 1>() = origin;
  return A;
}

void Volume::set_index_to_world(const Eigen::Matrix4d& affine, const std::string& what) {
  Eigen::Matrix3d M = affine.topLeftCorner<3, 3>();
  Eigen::Vector3d s;
  for (int c = 0; c < 3; ++c) {
    s[c] = M.col(c).norm();
    if (!(s[c] > 0) || !std::isfinite(s[c]))
      throw Error(what, "voxel-to-world matrix has a zero or non-finite column " + std::to_string(c));
  }
  if (std::abs(M.determinant()) < 1e-12 * s.prod())
    throw Error(what, "voxel-to-world matrix is singular");
  spacing = s;
  for (int c = 0; c < 3; ++c) direction.col(c) = M.col(c) / s[c];
  origin = affine.topRightCorner<3, 1>();
}

Eigen::Vector3d Volume::world(const Eigen::Vector3d& ijk) const {
  return origin + direction * (spacing.asDiagonal() * ijk);
}

Eigen::Vector3d Volume::continuous_index(const Eigen::Vector3d& xyz) const {
  Eigen::Matrix3d M = direction * spacing.asDiagonal();
  return M.partialPivLu().solve(xyz - origin);
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> Volume::world_bounds() const {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int c = 0; c < 8; ++c) {
    Eigen::Vector3d ijk((c & 1) ? dims.x() - 1 : 0, (c & 2) ? dims.y() - 1 : 0,
                        (c & 4) ? dims.z() - 1 : 0);
    Eigen::Vector3d w = world(ijk);
    lo = lo.cwiseMin(w);
    hi = hi.cwiseMax(w);
  }
  return {lo, hi};
}

bool Volume::same_grid(const Volume& other, double tol_mm) const {
  if (dims != other.dims) return false;
  for (int c = 0; c < 8; ++c) {
    Eigen::Vector3d ijk((c & 1) ? dims.x() - 1 : 0, (c & 2) ? dims.y() - 1 : 0,
                        (c & 4) ? dims.z() - 1 : 0);
    if ((world(ijk) - other.world(ijk)).norm() > tol_mm) return false;
  }
  return true;
}

}  // namespace hand
