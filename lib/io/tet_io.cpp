// Tet-mesh I/O front end: format dispatch and the checks every format shares. The readers do
// not reorient: a tet with det[v1-v0, v2-v0, v3-v0] <= 0 is read as it is (hinfo reports it).
#include "hand/io/tet_io.h"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "tet_formats.h"

namespace hand::io {
namespace detail {

void validate_tet_mesh(const TetMesh& m, const std::string& path, bool reading) {
  if (m.V.rows() > 0 && m.V.cols() != 3)
    throw Error(path, log::str("vertices must be #V by 3, got ", m.V.rows(), " by ", m.V.cols()));
  if (m.T.rows() > 0 && m.T.cols() != 4)
    throw Error(path, log::str("tets must be #T by 4, got ", m.T.rows(), " by ", m.T.cols()));
  if (reading && m.T.rows() == 0) throw Error(path, "the file has no tetrahedra");
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    if (!m.V.row(i).allFinite())
      throw Error(path, log::str("vertex ", i, " has a non-finite coordinate (", m.V(i, 0), ", ",
                                 m.V(i, 1), ", ", m.V(i, 2), ")"));
  for (Eigen::Index t = 0; t < m.T.rows(); ++t)
    for (int k = 0; k < 4; ++k)
      if (m.T(t, k) < 0 || m.T(t, k) >= m.V.rows())
        throw Error(path, log::str("tet ", t, " refers to vertex ", m.T(t, k), " but there are ",
                                   m.V.rows(), " vertices"));
  auto check_fields = [&](const std::map<std::string, Field>& fields, Eigen::Index n,
                          const char* kind) {
    for (const auto& [name, f] : fields) {
      if (name.empty()) throw Error(path, log::str("a ", kind, " field has no name"));
      if (f.values.rows() != n || f.values.cols() < 1)
        throw Error(path, log::str(kind, " field '", name, "' is ", f.values.rows(), " by ",
                                   f.values.cols(), ", expected ", n, " rows"));
      if (!f.integer) continue;
      for (Eigen::Index i = 0; i < f.values.size(); ++i) {
        const double v = f.values.data()[i];
        if (!(v == std::floor(v)) || std::fabs(v) > 2147483647.0)
          throw Error(path, log::str(kind, " field '", name, "' is integer but holds ", v));
      }
    }
  };
  check_fields(m.point_data, m.V.rows(), "point");
  check_fields(m.cell_data, m.T.rows(), "cell");
}

std::vector<int> material_ids(const TetMesh& m, const std::string& path) {
  auto it = m.cell_data.find("material");
  if (it == m.cell_data.end()) return {};
  const Eigen::MatrixXd& v = it->second.values;
  if (v.rows() != m.T.rows() || v.cols() != 1)
    throw Error(path, log::str("cell field 'material' is ", v.rows(), " by ", v.cols(),
                               ", expected ", m.T.rows(), " by 1"));
  std::vector<int> ids(v.rows());
  for (Eigen::Index t = 0; t < v.rows(); ++t) {
    if (!(v(t, 0) == std::floor(v(t, 0))) || std::fabs(v(t, 0)) > 2147483647.0)
      throw Error(path, log::str("cell field 'material' of tet ", t, " is ", v(t, 0),
                                 ", not an integer"));
    ids[t] = static_cast<int>(v(t, 0));
  }
  return ids;
}

void warn_dropped(const TetMesh& m, const std::string& path, bool keeps_materials) {
  std::string dropped;
  for (const auto& kv : m.point_data) dropped += " point:" + kv.first;
  for (const auto& kv : m.cell_data)
    if (kv.first != "material") dropped += " cell:" + kv.first;
  if (!keeps_materials && !m.materials.empty()) dropped += " materials";
  if (!dropped.empty())
    log::warn(path + ": " + extension(path) + " cannot hold, and drops:" + dropped);
}

std::string sibling(const std::string& path, const std::string& lower_ext) {
  std::filesystem::path p(path);
  const std::string old = p.extension().string();
  bool upper = !old.empty();
  for (char c : old)
    if (std::islower(static_cast<unsigned char>(c))) upper = false;
  std::string ext = lower_ext;
  if (upper)
    for (char& c : ext) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return p.replace_extension(ext).string();
}

}  // namespace detail

bool is_tet_path(const std::string& path) {
  const std::string e = extension(path);
  return e == ".vtu" || e == ".node" || e == ".ele" || e == ".msh" || e == ".veg";
}

TetMesh read_tet_mesh(const std::string& path) {
  const std::string e = extension(path);
  TetMesh m;
  if (e == ".vtu")
    m = detail::read_vtu(path);
  else if (e == ".node" || e == ".ele")
    m = detail::read_tetgen(path);
  else if (e == ".msh")
    m = detail::read_gmsh(path);
  else if (e == ".veg")
    m = detail::read_veg(path);
  else
    throw Error(path, "not a tet mesh file name (expected .vtu, .node, .ele, .msh or .veg)");
  detail::validate_tet_mesh(m, path, true);
  return m;
}

void write_tet_mesh(const std::string& path, const TetMesh& mesh) {
  const std::string e = extension(path);
  if (!is_tet_path(path))
    throw Error(path, "not a tet mesh file name (expected .vtu, .node, .ele, .msh or .veg)");
  detail::validate_tet_mesh(mesh, path, false);
  if (e == ".vtu")
    detail::write_vtu(path, mesh);
  else if (e == ".node" || e == ".ele")
    detail::write_tetgen(path, mesh);
  else if (e == ".msh")
    detail::write_gmsh(path, mesh);
  else
    detail::write_veg(path, mesh);
}

}  // namespace hand::io
