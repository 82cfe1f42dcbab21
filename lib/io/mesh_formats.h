#pragma once
// Private interface between the triangle-mesh front end (mesh_io.cpp) and the readers and
// writers behind it; the OpenMesh-backed ones live in mesh_openmesh.cpp so that OpenMesh's
// headers are compiled in one file only.
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"

namespace hand::io::detail {

/// Polygons as read from a file, before validation and triangulation.
struct PolygonSoup {
  std::vector<double> xyz;          ///< 3 per vertex
  std::vector<int> face_start{0};   ///< polygon f is indices[face_start[f] .. face_start[f+1])
  std::vector<int> indices;         ///< 0-based
  std::vector<int> labels;          ///< empty or one per polygon
  std::vector<int> face_line;       ///< empty or the source line of each polygon (text formats)
  int index_base = 0;               ///< how the file numbers vertices, for messages (OBJ: 1)

  int n_vertices() const { return static_cast<int>(xyz.size() / 3); }
  int n_faces() const { return static_cast<int>(face_start.size()) - 1; }
  void add_face_end() { face_start.push_back(static_cast<int>(indices.size())); }
};

/// Checks every polygon (at least 3 corners, indices in range, no corner repeated) and every
/// coordinate (finite), then fan-triangulates; throws hand::Error naming `path`, and the line
/// (text formats) or the face number. Requires at least one face.
TriMesh triangulate(const PolygonSoup& soup, const std::string& path);

/// Through OpenMesh, after our own checks of the header and (ASCII) body.
PolygonSoup read_ply(const std::string& path, const std::string& label_property);
PolygonSoup read_stl(const std::string& path);
/// Binary STL through OpenMesh into `temp` (a staged file whose final name is `path`).
void write_stl(const std::string& temp, const std::string& path, const Eigen::MatrixXd& V,
               const Eigen::MatrixXi& F);

}  // namespace hand::io::detail
