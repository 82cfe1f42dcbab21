#pragma once
// Private interface between the tet-mesh front end (tet_io.cpp) and the per-format files.
#include <string>
#include <vector>

#include "hand/io/tet_io.h"

namespace hand::io::detail {

/// Shapes, finite coordinates, indices in range, field sizes, integral integer fields; throws
/// hand::Error naming `path`. `reading`: also requires at least one tet.
void validate_tet_mesh(const TetMesh& mesh, const std::string& path, bool reading);

/// Per-tet material ids from cell field "material" (one integral column), or empty when the
/// field is absent; throws when it is malformed.
std::vector<int> material_ids(const TetMesh& mesh, const std::string& path);

/// Warns about what a format cannot hold: point fields, cell fields other than "material",
/// and (unless `keeps_materials`) the material table.
void warn_dropped(const TetMesh& mesh, const std::string& path, bool keeps_materials);

/// `path` with its extension replaced, keeping upper case when the original was upper case.
std::string sibling(const std::string& path, const std::string& lower_ext);

TetMesh read_vtu(const std::string& path);
void write_vtu(const std::string& path, const TetMesh& mesh);
TetMesh read_tetgen(const std::string& path);
void write_tetgen(const std::string& path, const TetMesh& mesh);
TetMesh read_gmsh(const std::string& path);
void write_gmsh(const std::string& path, const TetMesh& mesh);
TetMesh read_veg(const std::string& path);
void write_veg(const std::string& path, const TetMesh& mesh);

}  // namespace hand::io::detail
