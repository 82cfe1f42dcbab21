#pragma once
#include <Eigen/Core>

#include "hand/io/tet_io.h"

namespace hand::tet {

struct TetgenOptions {
  double radius_edge = 1.5;       ///< -q bound on circumradius / shortest edge
  double min_dihedral_deg = 12;   ///< -q bound on the dihedral angles
  double max_volume_mm3 = 0;      ///< -a (0: none)
  bool keep_surface = true;       ///< -Y: no Steiner points on the input triangles
};

struct TetgenSummary {
  int input_vertices = 0, input_faces = 0, holes = 0;
  int vertices = 0, tets = 0;
  double seconds = 0;
  std::string switches;
};

/// Constrained Delaunay tetrahedralization of a closed piecewise-linear complex of
/// triangles with refinement of the interior (TetGen 1.5, library mode): the space inside
/// the outer surface, less the regions that contain a hole point. Output tets are oriented
/// positively; the input vertices come first, in order (with keep_surface, the boundary of
/// the result is exactly the input triangles).
/// @param[in] V      #V by 3 (mm)
/// @param[in] F      #F by 3 triangles; they must not intersect each other (check first)
/// @param[in] holes  #H by 3 points, one inside each region to leave out
/// @param[in] sizes  #V wanted edge length near each vertex (TetGen -m), or empty
/// Throws hand::Error with TetGen's reason when it fails (never exits the process).
TetMesh tetrahedralize(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::MatrixXd& holes,
                       const Eigen::VectorXd& sizes, const TetgenOptions& options,
                       TetgenSummary* summary = nullptr);

}  // namespace hand::tet
