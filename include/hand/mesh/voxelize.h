#pragma once
#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"

namespace hand::mesh {

/// Marks the voxels of `grid` whose centres lie inside a closed triangle mesh: sets them to
/// `label` (other voxels are left as they are). Inside is decided by CGAL's
/// Side_of_triangle_mesh on an AABB tree, only within the mesh's bounding box. Throws
/// hand::Error when the mesh is not closed (its inside would be undefined).
/// @param[in]     mesh   closed, consistently oriented triangle mesh (mm, world)
/// @param[in,out] grid   label volume: geometry read, voxels written
/// @return number of voxels set
std::size_t voxelize(const TriMesh& mesh, Volume& grid, float label = 1.f);

/// Dice coefficient 2|A∩B| / (|A|+|B|) of the voxels equal to `label_a` in a and `label_b`
/// in b (same dims); 1 when both are empty.
double dice(const Volume& a, float label_a, const Volume& b, float label_b);

}  // namespace hand::mesh
