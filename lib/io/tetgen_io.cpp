// TetGen .node/.ele, parsed here: TetGen's own loaders exit the process on a bad file.
//   .node: "<#points> 3 <#attributes> <0|1 boundary marker>", then "<i> x y z [attr..] [marker]"
//   .ele:  "<#tets> <4|10> <#attributes>", then "<i> n0 n1 n2 n3 [n4..n9] [attr..]"
// '#' starts a comment. Numbering starts at 0 or 1, as the first point of the .node file says;
// the .ele file uses the same base. We write 0-based (as `tetgen -z`), and the cell field
// "material" as the one element attribute. On reading, one integral element attribute becomes
// "material"; other attributes become "element_attributes" / "node_attributes" (Float64) and
// boundary markers "boundary_marker" (integer). Second-order tets keep their 4 corners.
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

// The first data line of a TetGen file: at least `min_values` non-negative integers.
std::vector<int> header(text::Lines& lines, const std::string& file, int min_values,
                        const char* layout) {
  std::string_view line;
  if (!text::next_data_line(lines, line)) throw Error(file, "no header line");
  std::vector<std::string_view> tok;
  text::split(line, tok);
  std::vector<int> v;
  for (std::string_view t : tok) {
    int x;
    if (!text::to_int(t, x) || x < 0)
      throw Error(file, at_line(lines.line()) + "header value " + quoted(t) +
                            " is not a count; expected '" + layout + "'");
    v.push_back(x);
  }
  if (static_cast<int>(v.size()) < min_values)
    throw Error(file, at_line(lines.line()) + "header needs '" + layout + "'");
  return v;
}

}  // namespace

TetMesh read_tetgen(const std::string& path) {
  const std::string node_path = sibling(path, ".node");
  const std::string ele_path = sibling(path, ".ele");
  TetMesh m;
  std::vector<std::string_view> tok;
  std::string_view line;

  const std::string node_text = read_text_file(node_path);
  text::Lines nl(node_text);
  std::vector<int> h = header(nl, node_path, 2, "#points 3 #attributes #markers");
  const int np = h[0], dim = h[1], nattr = h.size() > 2 ? h[2] : 0, nbm = h.size() > 3 ? h[3] : 0;
  if (dim != 3) throw Error(node_path, log::str("points are ", dim, "-dimensional, expected 3"));
  if (nbm > 1) throw Error(node_path, "boundary marker count must be 0 or 1");
  m.V.resize(np, 3);
  Eigen::MatrixXd attr(np, nattr), marker(np, nbm);
  int base = 0;
  for (int i = 0; i < np; ++i) {
    if (!text::next_data_line(nl, line))
      throw Error(node_path, log::str("truncated: the header declares ", np,
                                      " points but the file ends after ", i));
    text::split(line, tok);
    if (static_cast<int>(tok.size()) < 4 + nattr + nbm)
      throw Error(node_path, at_line(nl.line()) + log::str("expected ", 4 + nattr + nbm,
                                                           " values, found ", tok.size()));
    int id;
    if (!text::to_int(tok[0], id))
      throw Error(node_path, at_line(nl.line()) + "point number " + quoted(tok[0]) +
                                 " is not an integer");
    if (i == 0) {
      if (id != 0 && id != 1)
        throw Error(node_path, at_line(nl.line()) + "the first point must be numbered 0 or 1");
      base = id;
    } else if (id != base + i) {
      throw Error(node_path, at_line(nl.line()) +
                                 log::str("point number ", id, ", expected ", base + i,
                                          " (points must be numbered consecutively)"));
    }
    for (int k = 0; k < 3 + nattr + nbm; ++k) {
      double x;
      if (!text::to_double(tok[1 + k], x))
        throw Error(node_path, at_line(nl.line()) + "value " + quoted(tok[1 + k]) +
                                   " is not a finite number");
      if (k < 3)
        m.V(i, k) = x;
      else if (k < 3 + nattr)
        attr(i, k - 3) = x;
      else
        marker(i, 0) = x;
    }
  }
  if (nattr > 0) m.point_data["node_attributes"] = Field{attr, false};
  if (nbm > 0) m.point_data["boundary_marker"] = Field{marker, true};

  const std::string ele_text = read_text_file(ele_path);
  text::Lines el(ele_text);
  h = header(el, ele_path, 2, "#tets 4 #attributes");
  const int nt = h[0], npt = h[1], neattr = h.size() > 2 ? h[2] : 0;
  if (npt != 4 && npt != 10)
    throw Error(ele_path, log::str("tets have ", npt, " nodes, expected 4 (or 10)"));
  m.T.resize(nt, 4);
  Eigen::MatrixXd eattr(nt, neattr);
  int ebase = 0;
  for (int t = 0; t < nt; ++t) {
    if (!text::next_data_line(el, line))
      throw Error(ele_path, log::str("truncated: the header declares ", nt,
                                     " tets but the file ends after ", t));
    text::split(line, tok);
    if (static_cast<int>(tok.size()) < 1 + npt + neattr)
      throw Error(ele_path, at_line(el.line()) + log::str("expected ", 1 + npt + neattr,
                                                          " values, found ", tok.size()));
    int id;
    if (!text::to_int(tok[0], id))
      throw Error(ele_path, at_line(el.line()) + "tet number " + quoted(tok[0]) +
                                " is not an integer");
    if (t == 0)
      ebase = id;
    else if (id != ebase + t)
      throw Error(ele_path, at_line(el.line()) +
                                log::str("tet number ", id, ", expected ", ebase + t,
                                         " (tets must be numbered consecutively)"));
    for (int k = 0; k < 4; ++k) {
      int v;
      if (!text::to_int(tok[1 + k], v))
        throw Error(ele_path, at_line(el.line()) + "node index " + quoted(tok[1 + k]) +
                                  " is not an integer");
      if (v - base < 0 || v - base >= np)
        throw Error(ele_path, at_line(el.line()) +
                                  log::str("node index ", v, " is out of range (", node_path,
                                           " numbers its ", np, " points from ", base, ")"));
      m.T(t, k) = v - base;
    }
    for (int k = 0; k < neattr; ++k) {
      double x;
      if (!text::to_double(tok[1 + npt + k], x))
        throw Error(ele_path, at_line(el.line()) + "attribute " + quoted(tok[1 + npt + k]) +
                                  " is not a finite number");
      eattr(t, k) = x;
    }
  }
  if (neattr == 1 && (eattr.array() == eattr.array().floor()).all() &&
      (eattr.array().abs() <= 2147483647.0).all())
    m.cell_data["material"] = Field{eattr, true};
  else if (neattr > 0)
    m.cell_data["element_attributes"] = Field{eattr, false};
  return m;
}

void write_tetgen(const std::string& path, const TetMesh& m) {
  const std::string node_path = sibling(path, ".node");
  const std::string ele_path = sibling(path, ".ele");
  const std::vector<int> mat = material_ids(m, path);
  warn_dropped(m, path, false);

  std::string node = log::str("# mrihand tet mesh, mm, 0-based\n", m.V.rows(), " 3 0 0\n");
  node.reserve(node.size() + static_cast<std::size_t>(m.V.rows()) * 64);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    text::append_number(node, static_cast<long long>(i));
    for (int k = 0; k < 3; ++k) {
      node += ' ';
      text::append_number(node, m.V(i, k));
    }
    node += '\n';
  }
  std::string ele = log::str(m.T.rows(), " 4 ", mat.empty() ? 0 : 1, "\n");
  ele.reserve(ele.size() + static_cast<std::size_t>(m.T.rows()) * 40);
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    text::append_number(ele, static_cast<long long>(t));
    for (int k = 0; k < 4; ++k) {
      ele += ' ';
      text::append_number(ele, m.T(t, k));
    }
    if (!mat.empty()) {
      ele += ' ';
      text::append_number(ele, mat[t]);
    }
    ele += '\n';
  }
  // Both files are complete before either is moved into place.
  StagedFile node_out(node_path), ele_out(ele_path);
  write_bytes(node_out.temp(), node, node_path);
  write_bytes(ele_out.temp(), ele, ele_path);
  node_out.commit();
  ele_out.commit();
}

}  // namespace hand::io::detail
