#pragma once
#include <cstddef>
#include <string>

#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"

namespace hand::mesh {

struct SignedDistanceSummary {
  /// Closed, manifold and consistently oriented: the sign is exact (pseudo-normals).
  bool watertight = false;
  int boundary_edges = 0, nonmanifold_edges = 0, misoriented_edges = 0;
  /// Other meshes: the widest gap (mm) the flood fill closed to find the inside.
  double closing_mm = 0;
  std::size_t inside = 0;  ///< grid points with a negative value
};

/// Signed distance (mm, negative inside) from every voxel centre of `grid` to a triangle
/// mesh: the distance to the closest point of any triangle (CGAL AABB tree), with the sign
///   - watertight meshes (closed, manifold, consistently oriented): from the angle-weighted
///     pseudo-normal of the closest feature (face, edge or vertex; Bærentzen & Aanæs 2005,
///     IEEE TVCG 11(3)), which is exact; inward-oriented meshes (negative volume) are flipped;
///   - others (holes, non-manifold or misoriented faces): inside is what a 6-connected flood
///     fill from the grid's border cannot reach through voxels farther than τ from the
///     surface (τ from 0.6 voxel, growing until an inside is left, at most `max_closing_mm`);
///     voxels within τ take the pseudo-normal's side where the closest face has no vertex on
///     a boundary or non-manifold edge (oriented as most classified voxels say), else the
///     side of the nearest classified voxel.
/// The grid's border must lie outside the mesh. Parallel (TBB), deterministic.
/// @param[in]     mesh  triangle mesh (mm, world)
/// @param[in,out] grid  geometry read; data resized and written (float mm)
/// @param[in]     what  names the mesh in errors (its file)
/// Throws hand::Error(what, ...) when the mesh has no faces, only degenerate faces, touches
/// the grid's border, or (not watertight) encloses nothing even with the widest closing.
SignedDistanceSummary signed_distance_grid(const TriMesh& mesh, Volume& grid, const std::string& what,
                                           double max_closing_mm = 2.0);

}  // namespace hand::mesh
