#pragma once
#include <Eigen/Core>
#include <memory>
#include <string>

namespace hand::mesh {

/// The closest point of a triangle mesh to a query point.
struct ClosestPoint {
  int face = -1;                                       ///< index into F
  Eigen::Vector3d point = Eigen::Vector3d::Zero();     ///< on the face (mm)
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();  ///< of `point` in face's corners
  double distance = 0;                                 ///< mm
};

/// Closest-point and inside queries on one triangle mesh (a CGAL AABB tree, built once;
/// queries may run from several threads). Keeps CGAL out of the callers' translation units.
class MeshQuery {
 public:
  /// @param[in] V  #V by 3 positions (mm)
  /// @param[in] F  #F by 3 indices; degenerate faces are left out of the tree
  /// @param[in] what  names the mesh in errors
  /// Throws hand::Error for bad V/F, no faces or only degenerate faces.
  MeshQuery(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what);
  ~MeshQuery();
  MeshQuery(MeshQuery&&) noexcept;
  MeshQuery& operator=(MeshQuery&&) noexcept;

  ClosestPoint closest(const Eigen::Vector3d& p) const;
  /// Distance to the surface (mm); cheaper than closest() when only that is needed.
  double distance(const Eigen::Vector3d& p) const;
  /// Strictly inside a closed mesh (CGAL Side_of_triangle_mesh: ray parity, exact
  /// predicates); points on the surface count as outside. Meaningless for open meshes.
  bool inside(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hand::mesh
