#pragma once
#include <Eigen/Core>
#include <string>

namespace hand {

/// A triangle mesh in the library's interchange form (DESIGN.md): V #V by 3 (mm),
/// F #F by 3 vertex indices, counter-clockwise seen from outside; optional per-face
/// integer labels (e.g. crease regions), empty or #F long.
struct TriMesh {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  Eigen::VectorXi face_labels;
};

namespace io {

/// Reads .obj, .ply (ASCII or binary; an integer face property named "label" — or the
/// name given — becomes face_labels), .off, .stl (ASCII or binary). PLY and STL go through
/// OpenMesh, OBJ and OFF through our own strict parsers (OpenMesh 9.0 misreads bad OBJ/OFF
/// files silently; see lib/io/mesh_io.cpp). Polygons are fan-triangulated (labels repeat).
/// Vertex order is the file's, and V is exactly the file's vertices (also for non-manifold
/// input: nothing is duplicated or dropped) — except STL, which has no indices: corners are
/// merged by exact position, in order of first appearance, and triangles whose corners
/// coincide are dropped with a warning.
/// Precision: OBJ and OFF are read in double; PLY and STL at float32 (OpenMesh's importer).
/// Throws hand::Error naming the file (and the line, for text formats) for: missing or empty
/// file, a malformed or truncated file, no faces, non-finite coordinates, face indices out of
/// range, a face with fewer than 3 corners or a repeated corner.
TriMesh read_mesh(const std::string& path, const std::string& label_property = "label");

/// Writes by extension through a staged temporary file. PLY is written binary little endian
/// with double coordinates and keeps face_labels as an int face property "label"; the other
/// formats cannot hold labels (a warning says they were dropped). OBJ and OFF are written
/// with the shortest decimals that read back to the same doubles (an exact round trip), STL
/// binary (float32 by nature). Throws hand::Error on I/O failure or a mesh that fails
/// validate_mesh.
void write_mesh(const std::string& path, const TriMesh& mesh);
void write_mesh(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

/// True for .obj .ply .off .stl.
bool is_mesh_path(const std::string& path);

/// Checks V/F for NaN/inf and out-of-range or repeated indices in one face; throws
/// hand::Error("<what>: ...") naming the first bad vertex or face.
void validate_mesh(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what);

}  // namespace io
}  // namespace hand
