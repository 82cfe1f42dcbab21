#pragma once
#include <Eigen/Core>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace hand {

/// A per-point or per-cell field of a tet mesh: #n by components. `integer` fields are
/// written as Int32 arrays (material ids, bone ids), the others as Float64.
struct Field {
  Eigen::MatrixXd values;
  bool integer = false;
};

/// An isotropic material; the simulation converts Pa to N/mm² when it reads it.
struct Material {
  std::string name;
  double density = 1000.0;    ///< kg/m³
  double youngs_pa = 12000.0; ///< Pa
  double poisson = 0.495;
};

/// A tetrahedral mesh: V #V by 3 (mm), T #T by 4 vertex indices, positively oriented
/// (det[v1-v0, v2-v0, v3-v0] > 0). Cell field "material" (integer, index into materials)
/// is what htet writes and the .veg / .msh writers use for regions.
struct TetMesh {
  Eigen::MatrixXd V;
  Eigen::MatrixXi T;
  std::map<std::string, Field> point_data;
  std::map<std::string, Field> cell_data;
  std::vector<Material> materials;
};

namespace io {

/// Reads by extension:
///   .vtu          VTK XML unstructured grid (tetra cells only; point and cell data kept)
///   .node / .ele  TetGen (either name; the sibling with the other extension is read too;
///                 the element attribute becomes cell field "material"; 0- or 1-based)
///   .msh          Gmsh 2.2 ASCII (tetrahedra, type 4; physical tag -> "material")
///   .veg          VegaFEM (*VERTICES, *ELEMENTS TET, *MATERIAL ENU, *SET, *REGION)
/// Throws hand::Error naming the file and the problem (missing, empty, truncated, bad
/// header, non-finite coordinate, index out of range, non-tet cells).
TetMesh read_tet_mesh(const std::string& path);

/// Writes by extension (.vtu, .node (writes .node and .ele), .msh, .veg) through staged
/// temporary files. Throws hand::Error.
void write_tet_mesh(const std::string& path, const TetMesh& mesh);

/// True for .vtu .node .ele .msh .veg.
bool is_tet_path(const std::string& path);

/// A ParaView collection: (time, dataset path relative to the .pvd's folder).
using PvdEntries = std::vector<std::pair<double, std::string>>;
void write_pvd(const std::string& path, const PvdEntries& entries);
PvdEntries read_pvd(const std::string& path);

}  // namespace io
}  // namespace hand
