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
///   .vtu          VTK XML unstructured grid (tetra cells only; point and cell data kept;
///                 the material table from the field data our writer puts there)
///   .node / .ele  TetGen (either name; the sibling with the other extension is read too;
///                 one integral element attribute becomes cell field "material", other
///                 attributes "element_attributes"/"node_attributes", boundary markers
///                 point field "boundary_marker"; 0- or 1-based)
///   .msh          Gmsh 2.2 ASCII (tetrahedra, type 4; other element types skipped; node ids
///                 mapped; physical tag p -> "material" p - 1)
///   .veg          VegaFEM (*VERTICES, *ELEMENTS TET, *MATERIAL ENU, *SET, *REGION): materials
///                 and per-tet "material"; elements in no region get Vega's default material
/// Tets are not reoriented (det <= 0 is read as it is). Throws hand::Error naming the file
/// and the problem (missing, empty, truncated, bad header, non-finite coordinate, index out
/// of range, non-tet cells, no tets).
TetMesh read_tet_mesh(const std::string& path);

/// Writes by extension through staged temporary files, coordinates exactly (VTU Float64,
/// text formats with the shortest round-trip decimals):
///   .vtu   everything (fields, materials in the field data)
///   .node  writes .node and .ele (as does .ele), 0-based, "material" as element attribute
///   .msh   physical = elementary tag = material + 1 (1 without "material"); material names
///          as $PhysicalNames
///   .veg   one *SET and *REGION per material; E in Pa and density in kg/m³ as given (Vega has
///          no units); without materials one default Material per material id (or one
///          "defaultMaterial" on "allElements")
/// What a format cannot hold is dropped with a warning. Throws hand::Error.
void write_tet_mesh(const std::string& path, const TetMesh& mesh);

/// True for .vtu .node .ele .msh .veg.
bool is_tet_path(const std::string& path);

/// A ParaView collection: (time, dataset path relative to the .pvd's folder).
using PvdEntries = std::vector<std::pair<double, std::string>>;
void write_pvd(const std::string& path, const PvdEntries& entries);
PvdEntries read_pvd(const std::string& path);

}  // namespace io
}  // namespace hand
