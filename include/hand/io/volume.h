#pragma once
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

namespace hand {

/// What the voxels mean; decides the on-disk type (float32 for intensities, the smallest
/// integer type that holds the labels for label maps).
enum class VoxelKind { Intensity, Label };

/// A 3D image on a regular grid in world space (mm, RAS as in NIfTI).
///
/// Voxel (i, j, k) has its centre at  world = origin + direction * diag(spacing) * (i, j, k)^T.
/// Voxels are stored x fastest: data[i + dims.x * (j + dims.y * k)]. Labels are stored as
/// floats too (exact for any label id below 2^24), so one type serves intensities and labels.
struct Volume {
  Eigen::Vector3i dims{0, 0, 0};
  Eigen::Vector3d spacing{1, 1, 1};  ///< mm, > 0
  Eigen::Vector3d origin{0, 0, 0};   ///< world position of the centre of voxel (0, 0, 0)
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();  ///< columns: unit world axes of i, j, k
  VoxelKind kind = VoxelKind::Intensity;
  std::vector<float> data;

  Volume() = default;
  /// Allocates dims, filled with `value`.
  Volume(const Eigen::Vector3i& dims, const Eigen::Vector3d& spacing, float value = 0.f);

  std::size_t size() const {
    return static_cast<std::size_t>(dims.x()) * dims.y() * dims.z();
  }
  bool empty() const { return size() == 0; }
  std::size_t index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) + static_cast<std::size_t>(dims.x()) *
                                             (static_cast<std::size_t>(j) +
                                              static_cast<std::size_t>(dims.y()) * k);
  }
  bool contains(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < dims.x() && j < dims.y() && k < dims.z();
  }
  float& at(int i, int j, int k) { return data[index(i, j, k)]; }
  float at(int i, int j, int k) const { return data[index(i, j, k)]; }

  /// 4x4 affine voxel index -> world (mm).
  Eigen::Matrix4d index_to_world() const;
  /// Sets origin, spacing and direction from a voxel -> world affine; throws hand::Error
  /// (with `what` naming the source) when a column is zero. A non-orthogonal 3x3 part is
  /// kept exactly as given: direction columns are normalised, not orthogonalised.
  void set_index_to_world(const Eigen::Matrix4d& affine, const std::string& what = "affine");
  Eigen::Vector3d world(const Eigen::Vector3d& ijk) const;
  Eigen::Vector3d world(int i, int j, int k) const { return world(Eigen::Vector3d(i, j, k)); }
  /// Continuous voxel coordinates of a world point.
  Eigen::Vector3d continuous_index(const Eigen::Vector3d& xyz) const;
  /// World axis-aligned bounds of the voxel centres: (min, max).
  std::pair<Eigen::Vector3d, Eigen::Vector3d> world_bounds() const;
  /// Same dims and the same index->world map within `tol_mm` at the grid corners.
  bool same_grid(const Volume& other, double tol_mm = 1e-3) const;
};

}  // namespace hand
