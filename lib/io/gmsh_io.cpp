// Gmsh 2.2 ASCII .msh ("gmsh -format msh22"), parsed here.
// Writing: $MeshFormat 2.2 0 8, $PhysicalNames (3D, one per material, when there are
// materials), $Nodes (ids 1..#V), $Elements (type 4 with two tags: physical and elementary
// entity, both material id + 1, because Gmsh reserves 0 for "no physical group"; 1 for all when
// there is no "material" field).
// Reading: only 4-node tetrahedra (type 4) are kept; other elements (points, lines, triangles,
// ...) are skipped; node ids may be any distinct positive numbers. The physical tag becomes
// "material" = tag - 1, unless no tet has one (no tags or all 0). $PhysicalNames are not read
// back (a name alone is not a material).
#include <map>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "tet_formats.h"
#include "text_scan.h"

namespace hand::io::detail {
namespace {

using text::at_line;
using text::quoted;

bool is_volume_type(int type) {
  switch (type) {
    case 4: case 5: case 6: case 7: case 11: case 12: case 13: case 14: case 17: case 18:
    case 19: case 29: case 30: case 31: case 92: case 93:
      return true;
    default:
      return false;
  }
}

}  // namespace

TetMesh read_gmsh(const std::string& path) {
  const std::string data = read_text_file(path);
  text::Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  auto next = [&](const char* inside) {
    if (!text::next_data_line(lines, line, '\0'))
      throw Error(path, std::string("truncated: the file ends inside ") + inside);
    return line;
  };
  auto expect_end = [&](const char* section) {
    const std::string end = std::string("$End") + section;
    if (next(section) != end)
      throw Error(path, at_line(lines.line()) + "expected " + end + ", found " + quoted(line));
  };
  auto count = [&](const char* section) {
    int n;
    if (!text::to_int(next(section), n) || n < 0)
      throw Error(path, at_line(lines.line()) + "expected the number of entries in $" + section);
    return n;
  };

  bool have_format = false, have_nodes = false, have_elements = false;
  std::unordered_map<int, int> node_index;
  std::vector<double> xyz;
  std::vector<int> tets, physical;  // 4 per tet; physical tag or -1 when untagged
  std::map<int, int> skipped;       // element type -> count
  while (text::next_data_line(lines, line, '\0')) {
    if (line == "$MeshFormat") {
      text::split(next("$MeshFormat"), tok);
      double version;
      int file_type;
      if (tok.size() < 2 || !text::to_double(tok[0], version) || !text::to_int(tok[1], file_type))
        throw Error(path, at_line(lines.line()) + "malformed $MeshFormat line");
      if (version < 2.0 || version >= 3.0)
        throw Error(path, "Gmsh format version " + std::string(tok[0]) +
                              " is not supported; save as version 2.2 ASCII (gmsh -format msh22)");
      if (file_type != 0)
        throw Error(path, "binary Gmsh files are not supported; save as ASCII (version 2.2)");
      expect_end("MeshFormat");
      have_format = true;
    } else if (line == "$Nodes") {
      if (!have_format) throw Error(path, "$Nodes before $MeshFormat (not a Gmsh 2 file?)");
      const int n = count("Nodes");
      xyz.reserve(3 * static_cast<std::size_t>(n));
      node_index.reserve(static_cast<std::size_t>(n));
      for (int i = 0; i < n; ++i) {
        text::split(next("$Nodes"), tok);
        int id;
        if (tok.size() < 4 || !text::to_int(tok[0], id))
          throw Error(path, at_line(lines.line()) + "expected 'node-id x y z'");
        if (!node_index.emplace(id, i).second)
          throw Error(path, at_line(lines.line()) + log::str("node id ", id, " appears twice"));
        for (int k = 1; k <= 3; ++k) {
          double x;
          if (!text::to_double(tok[k], x))
            throw Error(path, at_line(lines.line()) + "coordinate " + quoted(tok[k]) +
                                  " is not a finite number");
          xyz.push_back(x);
        }
      }
      expect_end("Nodes");
      have_nodes = true;
    } else if (line == "$Elements") {
      if (!have_nodes) throw Error(path, "$Elements before $Nodes");
      const int n = count("Elements");
      for (int e = 0; e < n; ++e) {
        text::split(next("$Elements"), tok);
        int id, type, ntags;
        if (tok.size() < 3 || !text::to_int(tok[0], id) || !text::to_int(tok[1], type) ||
            !text::to_int(tok[2], ntags) || ntags < 0)
          throw Error(path, at_line(lines.line()) +
                                "expected 'element-id type number-of-tags tags... nodes...'");
        if (type != 4) {
          ++skipped[type];
          continue;
        }
        if (tok.size() < static_cast<std::size_t>(3 + ntags + 4))
          throw Error(path, at_line(lines.line()) + "tetrahedron with too few values");
        int phys = -1;
        if (ntags >= 1 && (!text::to_int(tok[3], phys) || phys < 0))
          throw Error(path, at_line(lines.line()) + "physical tag " + quoted(tok[3]) +
                                " is not a non-negative integer");
        for (int k = 0; k < 4; ++k) {
          int node;
          std::string_view t = tok[3 + ntags + k];
          if (!text::to_int(t, node))
            throw Error(path,
                        at_line(lines.line()) + "node id " + quoted(t) + " is not an integer");
          auto it = node_index.find(node);
          if (it == node_index.end())
            throw Error(path, at_line(lines.line()) +
                                  log::str("node id ", node, " of element ", id,
                                           " is not in $Nodes"));
          tets.push_back(it->second);
        }
        physical.push_back(phys);
      }
      expect_end("Elements");
      have_elements = true;
    } else if (line == "$NOD" || line == "$ELM") {
      throw Error(path, "Gmsh 1 format is not supported; save as version 2.2 ASCII");
    } else if (line.front() == '$') {
      // A section we do not use ($PhysicalNames, $NodeData, $Comments, ...): skip it whole.
      const std::string name(line.substr(1));
      const std::string end = "$End" + name;
      const int start = lines.line();
      bool closed = false;
      while (text::next_data_line(lines, line, '\0'))
        if (line == end) {
          closed = true;
          break;
        }
      if (!closed) throw Error(path, at_line(start) + "section $" + name + " is never closed");
    } else {
      throw Error(path, at_line(lines.line()) + "unexpected " + quoted(line) +
                            " outside any $Section (not a Gmsh file?)");
    }
  }
  if (!have_format) throw Error(path, "no $MeshFormat section (not a Gmsh file?)");
  if (!have_nodes || !have_elements) throw Error(path, "no $Nodes or no $Elements section");
  int other = 0;
  std::string other_volume;
  for (auto [type, n] : skipped) {
    other += n;
    if (is_volume_type(type)) other_volume += log::str(" type ", type, " (", n, ")");
  }
  if (tets.empty())
    throw Error(path, log::str("contains no tetrahedra (Gmsh element type 4); it has ", other,
                               " elements of other types"));
  if (!other_volume.empty())
    log::warn(path + ": skipped volume elements that are not 4-node tetrahedra:" + other_volume);

  TetMesh m;
  const int nv = static_cast<int>(xyz.size() / 3), nt = static_cast<int>(physical.size());
  m.V.resize(nv, 3);
  for (int i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k) m.V(i, k) = xyz[3 * i + k];
  m.T.resize(nt, 4);
  for (int t = 0; t < nt; ++t)
    for (int k = 0; k < 4; ++k) m.T(t, k) = tets[4 * t + k];
  int tagged = 0;
  for (int p : physical) tagged += p > 0;
  if (tagged > 0) {
    Eigen::MatrixXd mat(nt, 1);
    for (int t = 0; t < nt; ++t) {
      if (physical[t] <= 0)
        throw Error(path, log::str("tetrahedron ", t, " has no physical group while ", tagged,
                                   " others have one"));
      mat(t, 0) = physical[t] - 1;
    }
    m.cell_data["material"] = Field{mat, true};
  }
  return m;
}

void write_gmsh(const std::string& path, const TetMesh& m) {
  const std::vector<int> mat = material_ids(m, path);
  for (std::size_t t = 0; t < mat.size(); ++t)
    if (mat[t] < 0)
      throw Error(path, log::str("tet ", t, " has material ", mat[t],
                                 "; Gmsh physical groups need material ids >= 0"));
  warn_dropped(m, path, false);
  std::string s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
  if (!m.materials.empty()) {
    s += log::str("$PhysicalNames\n", m.materials.size(), "\n");
    for (std::size_t i = 0; i < m.materials.size(); ++i) {
      std::string name = m.materials[i].name;
      if (name.empty()) name = log::str("material", i);
      for (char& c : name)
        if (c == '"' || c == '\n' || c == '\r') c = '_';
      s += log::str("3 ", i + 1, " \"", name, "\"\n");
    }
    s += "$EndPhysicalNames\n";
  }
  s += log::str("$Nodes\n", m.V.rows(), "\n");
  s.reserve(s.size() + static_cast<std::size_t>(m.V.rows()) * 64 +
            static_cast<std::size_t>(m.T.rows()) * 48);
  text::append_numbered_rows(s, m.V);
  s += log::str("$EndNodes\n$Elements\n", m.T.rows(), "\n");
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    const long long tag = mat.empty() ? 1 : static_cast<long long>(mat[t]) + 1;
    text::append_number(s, static_cast<long long>(t + 1));
    s += " 4 2 ";
    text::append_number(s, tag);
    s += ' ';
    text::append_number(s, tag);
    for (int k = 0; k < 4; ++k) {
      s += ' ';
      text::append_number(s, m.T(t, k) + 1);
    }
    s += '\n';
  }
  s += "$EndElements\n";
  write_text_file(path, s);
}

}  // namespace hand::io::detail
