// VegaFEM .veg (ASCII), parsed and written here, following Vega's own reader
// (volumetricMesh.cpp, loadFromAscii):
//   *VERTICES / "<#vertices> 3 0 0" / "<i> x y z" ...          numbered from 1 (or 0)
//   *ELEMENTS / TET / "<#tets> 4 0" / "<i> v0 v1 v2 v3" ...     element numbers likewise
//   *MATERIAL <name> / "ENU, <density>, <E>, <nu>"
//   *SET <name> / comma-separated element numbers, any number of lines
//   *REGION / "<set>, <material>"
// Vega strips all blanks from *MATERIAL, *SET and *REGION lines, and knows an implicit set
// "allElements". Regions are applied in file order (a later one wins); elements in no region
// get Vega's default material (density 1000, E 1e9, nu 0.45), as in Vega.
// Units: Vega has none. We write E in Pa and density in kg/m^3 as they are in Material; a Vega
// run on this mm mesh must scale them itself.
// We write one *SET and *REGION per material (cell field "material" indexes TetMesh::materials).
// Without materials: one material per id found in "material" (default parameters), or, without
// that field either, one default Material named "defaultMaterial" on set "allElements".
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <string_view>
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

std::string without_blanks(std::string_view s) {
  std::string out;
  for (char c : s)
    if (!text::is_space(c)) out += c;
  return out;
}

bool starts_with(std::string_view s, std::string_view p) { return s.substr(0, p.size()) == p; }

// Vega's separators between numbers: blanks and commas.
constexpr std::string_view kSep = ",";

}  // namespace

TetMesh read_veg(const std::string& path) {
  const std::string data = read_text_file(path);
  text::Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  auto next = [&](const char* after) {
    if (!text::next_data_line(lines, line))
      throw Error(path, std::string("truncated: the file ends after ") + after);
    return line;
  };

  TetMesh m;
  bool have_vertices = false, have_elements = false;
  int vbase = 1, ebase = 1;
  struct Region {
    std::string set, material;
    int line;
  };
  std::vector<Region> regions;
  std::map<std::string, std::vector<int>> sets;  // element numbers as written
  std::map<std::string, int> material_index;
  bool pending = false;  // `line` holds an unconsumed keyword line
  for (;;) {
    if (!pending && !text::next_data_line(lines, line)) break;
    pending = false;
    if (line.front() != '*')
      throw Error(path, at_line(lines.line()) + "expected a *KEYWORD, found " + quoted(line));
    if (starts_with(line, "*INCLUDE")) {
      throw Error(path, at_line(lines.line()) + "*INCLUDE is not supported");
    } else if (starts_with(line, "*VERTICES")) {
      int n;
      text::split(next("*VERTICES"), tok, kSep);
      if (tok.empty() || !text::to_int(tok[0], n) || n < 0)
        throw Error(path, at_line(lines.line()) + "expected '<#vertices> 3 0 0'");
      m.V.resize(n, 3);
      for (int i = 0; i < n; ++i) {
        text::split(next("*VERTICES"), tok, kSep);
        int id;
        if (tok.size() < 4 || !text::to_int(tok[0], id))
          throw Error(path, at_line(lines.line()) + log::str("expected vertex ", i + vbase,
                                                             " as 'index x y z'"));
        if (i == 0) vbase = id == 0 ? 0 : 1;
        if (id != i + vbase)
          throw Error(path, at_line(lines.line()) +
                                log::str("vertex number ", id, ", expected ", i + vbase,
                                         " (truncated vertex list?)"));
        for (int k = 0; k < 3; ++k) {
          double x;
          if (!text::to_double(tok[1 + k], x))
            throw Error(path, at_line(lines.line()) + "coordinate " + quoted(tok[1 + k]) +
                                  " is not a finite number");
          m.V(i, k) = x;
        }
      }
      have_vertices = true;
    } else if (starts_with(line, "*ELEMENTS")) {
      if (!have_vertices) throw Error(path, "*ELEMENTS before *VERTICES");
      const std::string type = without_blanks(next("*ELEMENTS"));
      if (!starts_with(type, "TET"))  // as Vega, which also takes "TETS"
        throw Error(path, at_line(lines.line()) + "element type " + quoted(type) +
                              " is not supported (only TET)");
      int n;
      text::split(next("*ELEMENTS"), tok, kSep);
      if (tok.empty() || !text::to_int(tok[0], n) || n < 0)
        throw Error(path, at_line(lines.line()) + "expected '<#elements> 4 0'");
      m.T.resize(n, 4);
      for (int t = 0; t < n; ++t) {
        text::split(next("*ELEMENTS"), tok, kSep);
        int id;
        if (tok.size() < 5 || !text::to_int(tok[0], id))
          throw Error(path, at_line(lines.line()) + "expected 'index v0 v1 v2 v3'");
        if (t == 0) ebase = id == 0 ? 0 : 1;
        if (id != t + ebase)
          throw Error(path, at_line(lines.line()) +
                                log::str("element number ", id, ", expected ", t + ebase,
                                         " (truncated element list?)"));
        for (int k = 0; k < 4; ++k) {
          int v;
          if (!text::to_int(tok[1 + k], v))
            throw Error(path, at_line(lines.line()) + "vertex index " + quoted(tok[1 + k]) +
                                  " is not an integer");
          if (v - vbase < 0 || v - vbase >= m.V.rows())
            throw Error(path, at_line(lines.line()) +
                                  log::str("vertex index ", v, " is out of range (", m.V.rows(),
                                           " vertices numbered from ", vbase, ")"));
          m.T(t, k) = v - vbase;
        }
      }
      have_elements = true;
    } else if (starts_with(line, "*MATERIAL")) {
      Material mat;
      mat.name = without_blanks(line.substr(9));
      const int at = lines.line();
      const std::string spec = without_blanks(next("*MATERIAL"));
      text::split(spec, tok, kSep);
      if (tok.empty() || tok[0] != "ENU")
        throw Error(path, at_line(lines.line()) + "material '" + mat.name + "' is " +
                              quoted(tok.empty() ? std::string_view(spec) : tok[0]) +
                              "; only ENU materials are supported");
      if (tok.size() < 4 || !text::to_double(tok[1], mat.density) ||
          !text::to_double(tok[2], mat.youngs_pa) || !text::to_double(tok[3], mat.poisson))
        throw Error(path, at_line(lines.line()) + "expected 'ENU, density, E, nu'");
      if (!(mat.density > 0 && mat.youngs_pa > 0 && mat.poisson > -1 && mat.poisson < 0.5))
        throw Error(path, at_line(lines.line()) + "material '" + mat.name +
                              "' needs density > 0, E > 0 and -1 < nu < 0.5 (as Vega does)");
      if (!material_index.emplace(mat.name, static_cast<int>(m.materials.size())).second)
        throw Error(path, at_line(at) + "material '" + mat.name + "' is defined twice");
      m.materials.push_back(mat);
    } else if (starts_with(line, "*SET")) {
      const std::string name = without_blanks(line.substr(4));
      std::vector<int>& members = sets[name];
      // Members until the next keyword line.
      while (text::next_data_line(lines, line)) {
        if (line.front() == '*') {
          pending = true;
          break;
        }
        text::split(line, tok, kSep);
        for (std::string_view t : tok) {
          int e;
          if (!text::to_int(t, e))
            throw Error(path, at_line(lines.line()) + "set member " + quoted(t) +
                                  " is not an element number");
          members.push_back(e);
        }
      }
    } else if (starts_with(line, "*REGION")) {
      const std::string spec = without_blanks(next("*REGION"));
      const auto comma = spec.find(',');
      if (comma == std::string::npos)
        throw Error(path, at_line(lines.line()) + "expected '<set>, <material>'");
      regions.push_back({spec.substr(0, comma), spec.substr(comma + 1), lines.line()});
    } else {
      throw Error(path, at_line(lines.line()) + "unknown keyword " + quoted(line));
    }
  }
  if (!have_vertices) throw Error(path, "no *VERTICES section (not a .veg file?)");
  if (!have_elements) throw Error(path, "no *ELEMENTS section");

  const int nt = static_cast<int>(m.T.rows());
  std::vector<int> mat(nt, -1);
  for (const Region& r : regions) {
    auto mi = material_index.find(r.material);
    if (mi == material_index.end())
      throw Error(path, at_line(r.line) + "region names material '" + r.material +
                            "', which is not defined");
    auto si = sets.find(r.set);
    if (si == sets.end()) {
      if (r.set != "allElements")
        throw Error(path, at_line(r.line) + "region names set '" + r.set +
                              "', which is not defined");
      std::fill(mat.begin(), mat.end(), mi->second);
      continue;
    }
    for (int e : si->second) {
      if (e - ebase < 0 || e - ebase >= nt)
        throw Error(path, log::str("set '", r.set, "' lists element ", e, ", out of range (", nt,
                                   " elements numbered from ", ebase, ")"));
      mat[e - ebase] = mi->second;
    }
  }
  const auto unassigned = std::count(mat.begin(), mat.end(), -1);
  if (unassigned > 0) {
    Material vega_default;
    vega_default.name = "defaultMaterial";
    vega_default.density = 1000;
    vega_default.youngs_pa = 1e9;
    vega_default.poisson = 0.45;
    const int id = static_cast<int>(m.materials.size());
    m.materials.push_back(vega_default);
    std::replace(mat.begin(), mat.end(), -1, id);
    if (!regions.empty())
      log::warn(log::str(path, ": ", unassigned, " elements are in no region; they get Vega's ",
                         "default material (E 1e9, nu 0.45)"));
  }
  Eigen::MatrixXd f(nt, 1);
  for (int t = 0; t < nt; ++t) f(t, 0) = mat[t];
  m.cell_data["material"] = Field{f, true};
  return m;
}

void write_veg(const std::string& path, const TetMesh& m) {
  std::vector<int> mat = material_ids(m, path);
  std::vector<Material> materials = m.materials;
  if (materials.empty()) {
    const int top = mat.empty() ? 0 : *std::max_element(mat.begin(), mat.end());
    for (int i = 0; i <= top; ++i) materials.push_back(Material{});
    if (mat.empty()) materials[0].name = "defaultMaterial";
  }
  if (mat.empty()) mat.assign(static_cast<std::size_t>(m.T.rows()), 0);
  for (std::size_t t = 0; t < mat.size(); ++t)
    if (mat[t] < 0 || mat[t] >= static_cast<int>(materials.size()))
      throw Error(path, log::str("tet ", t, " has material ", mat[t], " but there are ",
                                 materials.size(), " materials"));
  // Names as Vega will read them: no blanks, no commas, unique, not empty.
  std::set<std::string> used;
  std::vector<std::string> names;
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const Material& x = materials[i];
    if (!(x.density > 0 && x.youngs_pa > 0 && x.poisson > -1 && x.poisson < 0.5))
      throw Error(path, log::str("material ", i, " ('", x.name, "') has density ", x.density,
                                 ", E ", x.youngs_pa, ", nu ", x.poisson,
                                 "; Vega needs density > 0, E > 0, -1 < nu < 0.5"));
    std::string n;
    for (char c : x.name) n += (text::is_space(c) || c == ',' || c == '\n') ? '_' : c;
    if (n.empty()) n = log::str("material", i);
    while (!used.insert(n).second) n += log::str("_", i);
    names.push_back(n);
  }
  warn_dropped(m, path, true);

  std::string s = "# mrihand tet mesh: coordinates in mm, E in Pa, density in kg/m^3\n";
  s += log::str("*VERTICES\n", m.V.rows(), " 3 0 0\n");
  s.reserve(s.size() + static_cast<std::size_t>(m.V.rows()) * 64 +
            static_cast<std::size_t>(m.T.rows()) * 48);
  text::append_numbered_rows(s, m.V);
  s += log::str("\n*ELEMENTS\nTET\n", m.T.rows(), " 4 0\n");
  text::append_numbered_rows(s, m.T, 1);  // Vega's indices are 1-based
  for (std::size_t i = 0; i < materials.size(); ++i) {
    s += "\n*MATERIAL " + names[i] + "\nENU, ";
    text::append_number(s, materials[i].density);
    s += ", ";
    text::append_number(s, materials[i].youngs_pa);
    s += ", ";
    text::append_number(s, materials[i].poisson);
    s += '\n';
  }
  const bool single = materials.size() == 1;
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const std::string set = single ? std::string("allElements") : names[i] + "Elements";
    s += "\n*SET " + set + "\n";
    int on_line = 0;
    for (std::size_t t = 0; t < mat.size(); ++t) {
      if (mat[t] != static_cast<int>(i)) continue;
      text::append_number(s, static_cast<long long>(t + 1));
      s += ++on_line == 10 ? ",\n" : ", ";
      if (on_line == 10) on_line = 0;
    }
    if (on_line) s += '\n';
  }
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const std::string set = single ? std::string("allElements") : names[i] + "Elements";
    s += "\n*REGION\n" + set + ", " + names[i] + "\n";
  }
  write_text_file(path, s);
}

}  // namespace hand::io::detail
