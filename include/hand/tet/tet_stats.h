#pragma once
#include <Eigen/Core>

namespace hand::tet {

/// Radius ratio 3 r_in / R_circ of a tetrahedron: 1 for the regular one, 0 when flat.
double radius_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d);

/// Signed volume det[b-a, c-a, d-a] / 6 (positive for a positively oriented tet).
double signed_volume(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                     const Eigen::Vector3d& d);

/// Smallest of the six dihedral angles (degrees); 0 for a flat tet.
double min_dihedral_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                          const Eigen::Vector3d& d);

/// Circumradius over shortest edge (TetGen's -q measure): 0.61 for the regular tet,
/// infinite when flat.
double radius_edge_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                         const Eigen::Vector3d& d);

struct TetStats {
  int vertices = 0, tets = 0;
  int unreferenced_vertices = 0;
  int inverted = 0;         ///< signed volume < 0
  int degenerate = 0;       ///< |volume| tiny against the edge length cubed
  int boundary_faces = 0;   ///< faces of one tet only
  int nonmanifold_faces = 0;///< faces of three or more tets
  double volume = 0;        ///< mm³, sum of signed volumes
  double min_volume = 0, max_volume = 0;
  double min_radius_ratio = 0, mean_radius_ratio = 0;
  int worst_tet = -1;       ///< index of the tet with the smallest radius ratio
  double min_dihedral_deg = 0;  ///< smallest dihedral angle of any tet
  double max_radius_edge = 0;   ///< largest circumradius / shortest edge
  int dihedral_below_5deg = 0, dihedral_below_10deg = 0;  ///< tets whose smallest dihedral is under
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
};

/// @param[in] V #V by 3 positions (mm)
/// @param[in] T #T by 4 indices (in range)
TetStats tet_stats(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T);

}  // namespace hand::tet
