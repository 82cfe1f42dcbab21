// Triangle-mesh I/O front end: format dispatch, validation, triangulation, and our own OBJ and
// OFF readers and OBJ/OFF/PLY writers. PLY reading and STL go through OpenMesh
// (mesh_openmesh.cpp).
//
// Why OBJ and OFF are not read through OpenMesh 9.0 (measured on Debian 12's 9.0.0):
//  - its OBJ reader skips vertex lines it cannot parse ("v nan 0 0", "v 1e400 0 0") without a
//    message, which shifts every later index, and silently drops faces that repeat a vertex;
//  - its OFF reader returns success with uninitialised coordinates and indices after a
//    non-numeric token ("nan", "abc") or when the file is truncated;
//  - both parse coordinates as float.
// Validating first would mean parsing the file completely, so these two simple formats are
// parsed here, strictly and in double precision. Likewise every OpenMesh 9.0 writer converts
// points to float (BaseExporter::point() returns Vec3f), so OBJ, OFF and PLY are written here
// with the shortest decimal (or binary double) that reads back to the same double.
#include "hand/io/mesh_io.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "mesh_formats.h"
#include "text_scan.h"

namespace hand::io {
namespace {

using detail::PolygonSoup;
using text::at_line;
using text::quoted;

std::string vertex_text(const Eigen::MatrixXd& V, Eigen::Index i) {
  return log::str("(", V(i, 0), ", ", V(i, 1), ", ", V(i, 2), ")");
}

// ---------------------------------------------------------------------------------------------
// OBJ: "v x y z [w | r g b]" and "f i[/t[/n]] ..." with 1-based or negative (relative)
// indices; every other statement (vt, vn, g, o, s, usemtl, mtllib, l, p, ...) is ignored.

PolygonSoup read_obj(const std::string& path) {
  const std::string data = read_text_file(path);
  PolygonSoup soup;
  soup.index_base = 1;
  soup.face_line.reserve(data.size() / 32);
  soup.xyz.reserve(data.size() / 16);
  text::Lines lines(data);
  std::string_view line;
  std::string joined;  // for lines continued with a trailing backslash
  std::vector<std::string_view> tok;
  while (lines.next(line)) {
    const int line_no = lines.line();
    if (!line.empty() && line.back() == '\\') {
      joined.assign(line.substr(0, line.size() - 1));
      std::string_view more;
      while (lines.next(more)) {
        bool again = !more.empty() && more.back() == '\\';
        joined += ' ';
        joined.append(more.substr(0, more.size() - (again ? 1 : 0)));
        if (!again) break;
      }
      line = joined;
    }
    std::string_view t = text::Lines::trim(line);
    if (t == "v" || t == "f")
      throw Error(path, at_line(line_no) + quoted(t) + " statement without values");
    if (t.size() < 2 || !text::is_space(t[1]) || (t[0] != 'v' && t[0] != 'f')) continue;
    text::split(t.substr(2), tok);
    if (t[0] == 'v') {
      if (tok.size() < 3)
        throw Error(path, at_line(line_no) + "vertex has " + std::to_string(tok.size()) +
                              " coordinates, expected 3");
      for (int k = 0; k < 3; ++k) {
        double x;
        if (!text::to_double(tok[k], x))
          throw Error(path, at_line(line_no) + "vertex coordinate " + quoted(tok[k]) +
                                " is not a finite number");
        soup.xyz.push_back(x);
      }
    } else {
      const int nv = soup.n_vertices();
      for (std::string_view c : tok) {
        std::string_view head = c.substr(0, c.find('/'));
        int idx;
        if (!text::to_int(head, idx))
          throw Error(path, at_line(line_no) + "face corner " + quoted(c) +
                                " does not start with a vertex index");
        if (idx == 0)
          throw Error(path, at_line(line_no) + "face index 0 is invalid (OBJ indices start at 1)");
        if (idx < 0 && nv + idx < 0)
          throw Error(path, at_line(line_no) + "relative face index " + std::to_string(idx) +
                                " points before the first vertex (" + std::to_string(nv) +
                                " vertices so far)");
        soup.indices.push_back(idx > 0 ? idx - 1 : nv + idx);
      }
      soup.add_face_end();
      soup.face_line.push_back(line_no);
    }
  }
  return soup;
}

void write_obj(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  std::string s;
  s.reserve(static_cast<std::size_t>(V.rows()) * 64 + static_cast<std::size_t>(F.rows()) * 24);
  s += log::str("# mrihand: ", V.rows(), " vertices, ", F.rows(), " faces (mm)\n");
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    s += 'v';
    for (int k = 0; k < 3; ++k) {
      s += ' ';
      text::append_number(s, V(i, k));
    }
    s += '\n';
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    s += 'f';
    for (int k = 0; k < 3; ++k) {
      s += ' ';
      text::append_number(s, F(f, k) + 1);
    }
    s += '\n';
  }
  write_text_file(path, s);
}

// ---------------------------------------------------------------------------------------------
// OFF (Geomview): optional "[ST][C][N]OFF" keyword, "nv nf ne", one vertex per line (extra
// normal/colour/texture values ignored), one face per line "n i0 .. in-1 [colour]". '#'
// starts a comment.

PolygonSoup read_off(const std::string& path) {
  const std::string data = read_text_file(path);
  text::Lines lines(data);
  std::vector<std::string_view> tok;
  auto next = [&](std::string_view& out) { return text::next_data_line(lines, out); };
  std::string_view line;
  if (!next(line)) throw Error(path, "no OFF header");
  text::split(line, tok);
  std::size_t first = 0;
  std::string_view key = tok[0];
  if (key.size() >= 3 && key.substr(key.size() - 3) == "OFF") {
    std::string_view prefix = key.substr(0, key.size() - 3);
    if (prefix.find('4') != std::string_view::npos || prefix.find('n') != std::string_view::npos)
      throw Error(path, "OFF variant " + quoted(key) + " (4D or n-dimensional) is not supported");
    for (char c : prefix)
      if (c != 'S' && c != 'T' && c != 'C' && c != 'N')
        throw Error(path, "unknown OFF header keyword " + quoted(key));
    first = 1;
    if (tok.size() > 1 && tok[1] == "BINARY")
      throw Error(path, "binary OFF is not supported; write it as ASCII OFF, OBJ or PLY");
    if (tok.size() == 1) {
      if (!next(line)) throw Error(path, "OFF header has no vertex and face counts");
      text::split(line, tok);
      first = 0;
    }
  }
  int nv = -1, nf = -1;
  if (tok.size() < first + 2 || !text::to_int(tok[first], nv) ||
      !text::to_int(tok[first + 1], nf) || nv < 0 || nf < 0)
    throw Error(path, at_line(lines.line()) + "expected the counts 'vertices faces edges'");
  PolygonSoup soup;
  soup.xyz.reserve(3 * static_cast<std::size_t>(nv));
  soup.indices.reserve(3 * static_cast<std::size_t>(nf));
  for (int i = 0; i < nv; ++i) {
    if (!next(line))
      throw Error(path, "truncated: the header declares " + std::to_string(nv) +
                            " vertices but the file ends after " + std::to_string(i));
    text::split(line, tok);
    if (tok.size() < 3)
      throw Error(path, at_line(lines.line()) + "vertex has " + std::to_string(tok.size()) +
                            " values, expected at least 3");
    for (int k = 0; k < 3; ++k) {
      double x;
      if (!text::to_double(tok[k], x))
        throw Error(path, at_line(lines.line()) + "vertex coordinate " + quoted(tok[k]) +
                              " is not a finite number");
      soup.xyz.push_back(x);
    }
  }
  for (int f = 0; f < nf; ++f) {
    if (!next(line))
      throw Error(path, "truncated: the header declares " + std::to_string(nf) +
                            " faces but the file ends after " + std::to_string(f));
    text::split(line, tok);
    int n;
    if (!text::to_int(tok[0], n) || n < 0)
      throw Error(path, at_line(lines.line()) + "face does not start with its corner count");
    if (tok.size() < static_cast<std::size_t>(n) + 1)
      throw Error(path, at_line(lines.line()) + "face declares " + std::to_string(n) +
                            " corners but lists " + std::to_string(tok.size() - 1));
    for (int k = 1; k <= n; ++k) {
      int idx;
      if (!text::to_int(tok[k], idx))
        throw Error(path, at_line(lines.line()) + "face index " + quoted(tok[k]) +
                              " is not an integer");
      soup.indices.push_back(idx);
    }
    soup.add_face_end();
    soup.face_line.push_back(lines.line());
  }
  return soup;
}

void write_off(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  std::string s;
  s.reserve(static_cast<std::size_t>(V.rows()) * 64 + static_cast<std::size_t>(F.rows()) * 24);
  s += log::str("OFF\n", V.rows(), " ", F.rows(), " 0\n");
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (k) s += ' ';
      text::append_number(s, V(i, k));
    }
    s += '\n';
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    s += '3';
    for (int k = 0; k < 3; ++k) {
      s += ' ';
      text::append_number(s, F(f, k));
    }
    s += '\n';
  }
  write_text_file(path, s);
}

// ---------------------------------------------------------------------------------------------
// PLY, written here because OpenMesh 9.0's PLY writer declares x, y, z as float. Binary little
// endian, double coordinates, int "label" face property when there are labels.

bool host_is_little_endian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

template <typename T>
void put_le(std::string& s, T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (!host_is_little_endian())
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(reinterpret_cast<const char*>(b), sizeof(T));
}

void write_ply(const std::string& path, const TriMesh& m) {
  const bool labels = m.face_labels.size() > 0;
  std::string s = log::str("ply\nformat binary_little_endian 1.0\ncomment mrihand (mm)\n",
                           "element vertex ", m.V.rows(),
                           "\nproperty double x\nproperty double y\nproperty double z\n",
                           "element face ", m.F.rows(),
                           "\nproperty list uchar int vertex_indices\n",
                           labels ? "property int label\n" : "", "end_header\n");
  s.reserve(s.size() + static_cast<std::size_t>(m.V.rows()) * 24 +
            static_cast<std::size_t>(m.F.rows()) * 17);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    for (int k = 0; k < 3; ++k) put_le<double>(s, m.V(i, k));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    s += static_cast<char>(3);
    for (int k = 0; k < 3; ++k) put_le<std::int32_t>(s, m.F(f, k));
    if (labels) put_le<std::int32_t>(s, m.face_labels[f]);
  }
  write_text_file(path, s);
}

}  // namespace

// ---------------------------------------------------------------------------------------------

namespace detail {

TriMesh triangulate(const PolygonSoup& soup, const std::string& path) {
  const int nv = soup.n_vertices();
  const int nf = soup.n_faces();
  const bool lines = static_cast<int>(soup.face_line.size()) == nf;
  auto where = [&](int f) {
    return lines ? at_line(soup.face_line[f]) : "face " + std::to_string(f) + ": ";
  };
  for (int i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(soup.xyz[3 * i + k]))
        throw Error(path, "vertex " + std::to_string(i) + " has a non-finite coordinate");
  if (nf == 0) throw Error(path, "the file has no faces (a triangle mesh is expected)");
  int n_tris = 0;
  for (int f = 0; f < nf; ++f) {
    const int b = soup.face_start[f], e = soup.face_start[f + 1];
    if (e - b < 3)
      throw Error(path, where(f) + "face has " + std::to_string(e - b) +
                            " corners, at least 3 are needed");
    for (int c = b; c < e; ++c) {
      const int v = soup.indices[c];
      if (v < 0 || v >= nv)
        throw Error(path, where(f) + "face index " + std::to_string(v + soup.index_base) +
                              " is out of range (the file has " + std::to_string(nv) +
                              " vertices)");
      for (int d = b; d < c; ++d)
        if (soup.indices[d] == v)
          throw Error(path,
                      where(f) + "face repeats vertex " + std::to_string(v + soup.index_base));
    }
    n_tris += e - b - 2;
  }
  TriMesh m;
  m.V.resize(nv, 3);
  for (int i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k) m.V(i, k) = soup.xyz[3 * i + k];
  m.F.resize(n_tris, 3);
  const bool labels = static_cast<int>(soup.labels.size()) == nf;
  if (labels) m.face_labels.resize(n_tris);
  int t = 0;
  for (int f = 0; f < nf; ++f) {
    const int b = soup.face_start[f], e = soup.face_start[f + 1];
    // A fan: exact for triangles and convex polygons, which is what mesh files hold in practice.
    for (int c = b + 1; c + 1 < e; ++c, ++t) {
      m.F.row(t) << soup.indices[b], soup.indices[c], soup.indices[c + 1];
      if (labels) m.face_labels[t] = soup.labels[f];
    }
  }
  return m;
}

}  // namespace detail

bool is_mesh_path(const std::string& path) {
  const std::string e = extension(path);
  return e == ".obj" || e == ".ply" || e == ".off" || e == ".stl";
}

void validate_mesh(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const std::string& what) {
  if (V.rows() > 0 && V.cols() != 3)
    throw Error(what, log::str("vertices must be #V by 3, got ", V.rows(), " by ", V.cols()));
  if (F.rows() > 0 && F.cols() != 3)
    throw Error(what, log::str("faces must be #F by 3, got ", F.rows(), " by ", F.cols()));
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (!V.row(i).allFinite())
      throw Error(what, log::str("vertex ", i, " has a non-finite coordinate ", vertex_text(V, i)));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = F(f, k);
      if (v < 0 || v >= V.rows())
        throw Error(what, log::str("face ", f, " refers to vertex ", v, " but there are ",
                                   V.rows(), " vertices"));
      for (int j = 0; j < k; ++j)
        if (F(f, j) == v)
          throw Error(what, log::str("face ", f, " repeats vertex ", v, " (", F(f, 0), ", ",
                                     F(f, 1), ", ", F(f, 2), ")"));
    }
}

TriMesh read_mesh(const std::string& path, const std::string& label_property) {
  const std::string ext = extension(path);
  if (!is_mesh_path(path))
    throw Error(path, "not a triangle mesh file name (expected .obj, .ply, .off or .stl)");
  require_readable_file(path);
  PolygonSoup soup;
  if (ext == ".obj") {
    soup = read_obj(path);
  } else if (ext == ".off") {
    soup = read_off(path);
  } else if (ext == ".ply") {
    soup = detail::read_ply(path, label_property);
  } else {
    soup = detail::read_stl(path);
  }
  return detail::triangulate(soup, path);
}

void write_mesh(const std::string& path, const TriMesh& mesh) {
  const std::string ext = extension(path);
  if (!is_mesh_path(path))
    throw Error(path, "not a triangle mesh file name (expected .obj, .ply, .off or .stl)");
  validate_mesh(mesh.V, mesh.F, path);
  if (mesh.face_labels.size() != 0 && mesh.face_labels.size() != mesh.F.rows())
    throw Error(path, log::str("face_labels has ", mesh.face_labels.size(), " entries for ",
                               mesh.F.rows(), " faces"));
  if (mesh.face_labels.size() && ext != ".ply")
    log::warn(path + ": face labels dropped (" + ext + " cannot hold them; .ply can)");
  if (ext == ".obj") {
    write_obj(path, mesh.V, mesh.F);
  } else if (ext == ".off") {
    write_off(path, mesh.V, mesh.F);
  } else if (ext == ".ply") {
    write_ply(path, mesh);
  } else {
    StagedFile out(path);
    detail::write_stl(out.temp(), path, mesh.V, mesh.F);
    out.commit();
  }
}

void write_mesh(const std::string& path, const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  TriMesh m;
  m.V = V;
  m.F = F;
  write_mesh(path, m);
}

}  // namespace hand::io
