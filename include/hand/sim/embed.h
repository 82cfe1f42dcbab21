#pragma once
// A surface carried by a tet mesh: every point gets a tet and barycentric coordinates once
// (PAPER.md section 5: the skin, or any denser mesh such as an 11M-triangle scan, embedded
// in the simulation mesh), then each frame's positions are one weighted sum per point.
#include <Eigen/Core>

namespace hand::sim {

/// Per point: the tet that holds it and its 4 barycentric coordinates (summing to 1).
/// A point outside the tets (a skin remeshed 0.03 mm away, a scan slightly larger) gets the
/// tet of the closest boundary face, with coordinates extrapolated from that tet, so it keeps
/// its offset to the surface as the tet moves.
struct Embedding {
  Eigen::VectorXi tet;           ///< #P
  Eigen::MatrixX4d barycentric;  ///< #P by 4
  int outside = 0;               ///< points in no tet (up to 1e-9 in barycentric coordinates)
  double max_outside_mm = 0;     ///< the farthest of them from the tet mesh's boundary
};

/// Embeds points in a tet mesh: a uniform grid over the tets' bounding boxes finds the tets
/// that may hold a point; a CGAL AABB tree of the boundary faces serves the points outside.
/// TBB-parallel over points.
/// @param[in] V  #V by 3 rest positions (mm)
/// @param[in] T  #T by 4 tets
/// @param[in] P  #P by 3 points (mm), in the rest frame of V
/// Throws hand::Error for an empty mesh or non-finite points.
Embedding embed_points(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T, const Eigen::MatrixXd& P);

/// The embedded points at deformed positions X: P_i = sum_k b_ik X(T(t_i, k)).
/// @param[in] X  #V by 3 deformed positions
/// @return       #P by 3
Eigen::MatrixXd deform_embedded(const Embedding& e, const Eigen::MatrixXi& T, const Eigen::MatrixXd& X);

/// The triangles on the boundary of a tet mesh (faces of exactly one tet), oriented outward
/// from their tet, and for each the tet it belongs to.
/// @param[out] owner  #F tet of each face
/// @return            #F by 3 vertex indices into V
Eigen::MatrixXi boundary_faces(const Eigen::MatrixXi& T, Eigen::VectorXi* owner = nullptr);

}  // namespace hand::sim
