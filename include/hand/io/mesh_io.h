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
/// name given — becomes face_labels), .off, .stl (ASCII or binary) through OpenMesh.
/// Vertex order is the file's. Throws hand::Error naming the file for: missing or empty
/// file, a file OpenMesh cannot parse, no faces, non-finite coordinates, face indices out
/// of range, non-triangular faces that cannot be triangulated.
TriMesh read_mesh(const std::string& path, const std::string& label_property = "label");

/// Writes by extension through a staged temporary file. PLY is written binary and keeps
/// face_labels as an int face property "label"; the other formats cannot hold labels (a
/// warning says they were dropped). Throws hand::Error on I/O failure or a mesh whose
/// indices are out of range.
void write_mesh(const std::string& path, const TriMesh& mesh);
void write_mesh(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

/// True for .obj .ply .off .stl.
bool is_mesh_path(const std::string& path);

/// Checks V/F for NaN/inf and out-of-range or repeated indices in one face; throws
/// hand::Error("<what>: ...") naming the first bad vertex or face.
void validate_mesh(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what);

}  // namespace io
}  // namespace hand
