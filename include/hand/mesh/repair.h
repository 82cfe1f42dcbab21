#pragma once
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"

namespace hand::mesh {

struct RepairOptions {
  double max_hole_mm = 40;  ///< holes whose border is shorter are filled (refined, triangulated)
};

/// What repair_surface did.
struct RepairSummary {
  int input_faces = 0, output_faces = 0;
  int soup_fixes = 0;           ///< duplicate points, duplicate or degenerate faces removed
  bool reoriented = false;      ///< faces flipped to a consistent orientation
  int stitched = 0;             ///< border edge pairs stitched together
  int holes_filled = 0, holes_left = 0;
  double largest_hole_left_mm = 0;  ///< border length of the largest hole not filled
  int components = 0, components_dropped = 0;
  bool changed() const {
    return soup_fixes || reoriented || stitched || holes_filled || components_dropped;
  }
};

/// Repairs a scanned surface meant to be closed (CGAL Polygon Mesh Processing): the faces as
/// a polygon soup with duplicate points, duplicate and degenerate faces removed, oriented
/// consistently (non-manifold vertices split), stitched, holes shorter than max_hole_mm
/// triangulated and refined, then of the closed components the one enclosing most of
/// `inside` (else the largest) kept and oriented outward. Face labels follow the nearest
/// input face. The result may still be open (holes_left): the caller decides.
/// Throws hand::Error(what, ...) when nothing of the mesh survives.
TriMesh repair_surface(const TriMesh& in, const std::vector<Eigen::Vector3d>& inside, const RepairOptions& options,
                       const std::string& what, RepairSummary* summary = nullptr);

}  // namespace hand::mesh
