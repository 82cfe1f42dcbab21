// PLY reading and STL reading/writing through OpenMesh 9.0, fenced in by our own checks.
//
// What OpenMesh does with bad input (measured on Debian 12's 9.0.0), and what we do about it:
//  - a PLY header token it cannot parse (a non-numeric version or count): loops forever in
//    _PLYReader_::can_u_read -> the header is parsed strictly here first;
//  - ASCII PLY with a non-numeric token ("nan", "abc") or a short face line: returns success
//    with zeroed or garbage values -> the body is validated token by token first.
//  - binary PLY cut short: returns failure ("Unexpected end of file") -> reported as truncated;
//    the header is parsed here too, for a clear message on a wrong magic or format line.
//  - binary STL cut short: taken for ASCII and read as an empty mesh -> the size is checked
//    against the triangle count in the header first.
//  - ASCII STL with a non-numeric coordinate or cut short: the facet is dropped silently ->
//    validated first.
//  - face indices out of range: passed on as they are -> checked in triangulate().
// Its default importer (ImporterT) drops faces that repeat or lack a vertex and duplicates the
// vertices of faces that are not manifold, so V would no longer be the file's. We record the
// faces as read instead (RecordingImporter) and validate them ourselves; V is the file's.
// OpenMesh reads coordinates as float (BaseImporter::add_vertex takes Vec3f), so PLY and STL
// are read at float32 precision.
// OpenMesh's VectorT leaves its default-constructed coordinates uninitialised by design; GCC
// 12 then warns inside std::vector when a property grows. Not ours to fix.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/ImporterT.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "mesh_formats.h"
#include "text_scan.h"

namespace hand::io::detail {
namespace {

struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OmMesh = OpenMesh::PolyMesh_ArrayKernelT<Traits>;

// OpenMesh's message streams and reader singletons are process-wide: one call at a time, with
// omerr captured into a string (for our exception) and omlog/omout muted.
std::mutex& openmesh_mutex() {
  static std::mutex m;
  return m;
}

class OpenMeshSession {
 public:
  OpenMeshSession() : lock_(openmesh_mutex()) {
    err_to_cerr_ = omerr().disconnect(std::cerr);
    omerr().connect(err_);
    log_on_ = omlog().is_enabled();
    out_on_ = omout().is_enabled();
    omlog().disable();
    omout().disable();
  }
  ~OpenMeshSession() {
    omerr().flush();
    omerr().disconnect(err_);
    if (err_to_cerr_) omerr().connect(std::cerr);
    if (log_on_) omlog().enable();
    if (out_on_) omout().enable();
  }
  OpenMeshSession(const OpenMeshSession&) = delete;
  OpenMeshSession& operator=(const OpenMeshSession&) = delete;

  /// What OpenMesh complained about, on one line ("" when nothing).
  std::string messages() {
    omerr().flush();
    std::string s = err_.str();
    std::replace(s.begin(), s.end(), '\n', ' ');
    return std::string(text::Lines::trim(s));
  }

 private:
  std::lock_guard<std::mutex> lock_;
  std::ostringstream err_;
  bool err_to_cerr_ = false, log_on_ = true, out_on_ = true;
};

// Keeps the file's faces exactly as listed; faces get a handle without connectivity, so that
// the readers can attach per-face properties (PLY "label") to them.
class RecordingImporter : public OpenMesh::IO::ImporterT<OmMesh> {
 public:
  explicit RecordingImporter(OmMesh& mesh) : ImporterT<OmMesh>(mesh), mesh_(mesh) {}
  OpenMesh::FaceHandle add_face(const VHandles& corners) override {
    for (const auto& h : corners) indices.push_back(h.idx());
    face_start.push_back(static_cast<int>(indices.size()));
    return mesh_.new_face();
  }
  // These walk the face's halfedges, which recorded faces do not have.
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle,
                          const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle,
                          const std::vector<OpenMesh::Vec3f>&) override {}

  std::vector<int> face_start{0};
  std::vector<int> indices;

 private:
  OmMesh& mesh_;
};

PolygonSoup to_soup(const OmMesh& mesh, const RecordingImporter& rec) {
  PolygonSoup soup;
  soup.xyz.resize(3 * mesh.n_vertices());
  for (std::size_t i = 0; i < mesh.n_vertices(); ++i) {
    const auto& p = mesh.point(OpenMesh::VertexHandle(static_cast<int>(i)));
    for (int k = 0; k < 3; ++k) soup.xyz[3 * i + k] = p[k];
  }
  soup.face_start = rec.face_start;
  soup.indices = rec.indices;
  return soup;
}

bool read_with_openmesh(const std::string& path, RecordingImporter& rec,
                        OpenMesh::IO::Options opt, std::string& messages) {
  OpenMeshSession session;
  bool ok = false;
  try {
    ok = OpenMesh::IO::IOManager().read(path, rec, opt);
  } catch (const std::exception& e) {
    messages = e.what();
    return false;
  }
  messages = session.messages();
  return ok;
}

std::string file_bytes(const std::string& path) { return read_text_file(path); }

// ---------------------------------------------------------------------------------------------
// PLY header

struct PlyProperty {
  std::string name, type, count_type;  // count_type non-empty for lists
  bool list() const { return !count_type.empty(); }
};
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> props;
  const PlyProperty* find(const std::string& n) const {
    for (const auto& p : props)
      if (p.name == n) return &p;
    return nullptr;
  }
};
struct PlyHeader {
  std::string format;  // ascii, binary_little_endian, binary_big_endian
  std::vector<PlyElement> elements;
  std::size_t body = 0;  // byte offset of the data
  const PlyElement* find(const std::string& n) const {
    for (const auto& e : elements)
      if (e.name == n) return &e;
    return nullptr;
  }
};

int ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" ||
      t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}
bool ply_type_is_real(const std::string& t) {
  return t == "float" || t == "float32" || t == "double" || t == "float64";
}

PlyHeader parse_ply_header(const std::string& path, const std::string& data) {
  if (data.compare(0, 3, "ply") != 0 || (data.size() > 3 && data[3] != '\n' && data[3] != '\r'))
    throw Error(path, "not a PLY file (it does not start with the line 'ply')");
  PlyHeader h;
  text::Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  lines.next(line);
  bool ended = false;
  while (lines.next(line)) {
    text::split(line, tok);
    if (tok.empty()) continue;
    auto bad = [&](const std::string& what) {
      return Error(path, "PLY header " + text::at_line(lines.line()) + what);
    };
    if (tok[0] == "end_header") {
      ended = true;
      h.body = std::min(lines.offset(), data.size());
      break;
    } else if (tok[0] == "format") {
      double version;
      if (tok.size() != 3 || !text::to_double(tok[2], version))
        throw bad("expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      h.format = std::string(tok[1]);
      if (h.format != "ascii" && h.format != "binary_little_endian" &&
          h.format != "binary_big_endian")
        throw bad("unknown format " + text::quoted(tok[1]));
    } else if (tok[0] == "element") {
      int c = -1;
      if (tok.size() != 3 || !text::to_int(tok[2], c) || c < 0)
        throw bad("expected 'element <name> <count>'");
      PlyElement e;
      e.name = std::string(tok[1]);
      e.count = c;
      h.elements.push_back(e);
    } else if (tok[0] == "property") {
      if (h.elements.empty()) throw bad("property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.count_type = std::string(tok[2]);
        p.type = std::string(tok[3]);
        p.name = std::string(tok[4]);
        if (ply_type_size(p.count_type) == 0 || ply_type_is_real(p.count_type))
          throw bad("list count type " + text::quoted(tok[2]) + " is not an integer type");
      } else if (tok.size() == 3 && tok[1] != "list") {
        p.type = std::string(tok[1]);
        p.name = std::string(tok[2]);
      } else {
        throw bad("malformed property line");
      }
      if (ply_type_size(p.type) == 0) throw bad("unknown property type " + text::quoted(p.type));
      h.elements.back().props.push_back(p);
    } else if (tok[0] != "comment" && tok[0] != "obj_info") {
      throw bad("unexpected " + text::quoted(tok[0]));
    }
  }
  if (!ended) throw Error(path, "PLY header has no 'end_header' line (truncated?)");
  if (h.format.empty()) throw Error(path, "PLY header has no 'format' line");
  const PlyElement* v = h.find("vertex");
  if (!v || !v->find("x") || !v->find("y") || !v->find("z"))
    throw Error(path, "PLY file has no vertex element with x, y and z");
  const PlyElement* f = h.find("face");
  if (!f || f->count == 0) throw Error(path, "the file has no faces (a triangle mesh is expected)");
  const PlyProperty* vi = f->find("vertex_indices");
  if (!vi) vi = f->find("vertex_index");
  if (!vi || !vi->list())
    throw Error(path, "PLY face element has no 'vertex_indices' list");
  return h;
}

// A cheap lower bound on the body size; a binary file below it is certainly truncated.
void check_ply_binary_size(const std::string& path, const PlyHeader& h, std::size_t size) {
  long double need = 0;
  for (const auto& e : h.elements) {
    long double row = 0;
    for (const auto& p : e.props) {
      if (p.list())
        row += ply_type_size(p.count_type) +
               ((p.name == "vertex_indices" || p.name == "vertex_index") ? 3 : 0) *
                   ply_type_size(p.type);
      else
        row += ply_type_size(p.type);
    }
    need += row * static_cast<long double>(e.count);
  }
  const std::size_t have = size - h.body;
  if (static_cast<long double>(have) < need) {
    const PlyElement* v = h.find("vertex");
    const PlyElement* f = h.find("face");
    throw Error(path, log::str("truncated binary PLY: the header declares ", v->count,
                               " vertices and ", f->count, " faces, which need at least ",
                               static_cast<long long>(need), " bytes of data, but the file has ",
                               have));
  }
}

// ASCII PLY: every value must be a number of its declared kind, and the body must hold all
// the elements the header declares. Returns the values of face property `label` (scalar)
// when there is one: OpenMesh 9.0 reads ASCII char/uchar custom properties as characters
// ("7" -> 55), so labels of ASCII files are taken from this pass instead.
std::vector<int> check_ply_ascii_body(const std::string& path, const std::string& data,
                                      const PlyHeader& h, const std::string& label) {
  std::vector<int> labels;
  std::string_view body(data);
  body.remove_prefix(h.body);
  text::Lines lines(body);
  std::string_view line;
  std::vector<std::string_view> tok;
  std::size_t ti = 0;
  const int header_lines = static_cast<int>(std::count(data.begin(), data.begin() + h.body, '\n'));
  auto next = [&](const PlyElement& e, long long item) -> std::string_view {
    while (ti >= tok.size()) {
      if (!lines.next(line))
        throw Error(path, log::str("truncated: the data ends in ", e.name, " ", item, " of ",
                                   e.count));
      text::split(line, tok);
      ti = 0;
    }
    return tok[ti++];
  };
  auto check = [&](std::string_view t, const std::string& type, const PlyElement& e,
                   long long item, const std::string& prop) {
    bool ok;
    if (ply_type_is_real(type)) {
      double d;
      ok = text::to_double(t, d);
    } else {
      int i;
      ok = text::to_int(t, i);
    }
    if (!ok)
      throw Error(path, log::str(text::at_line(header_lines + lines.line()), text::quoted(t),
                                 " is not ",
                                 ply_type_is_real(type) ? "a finite number" : "an integer",
                                 " (", e.name, " ", item, ", property ", prop, ")"));
    return t;
  };
  for (const auto& e : h.elements) {
    const bool faces = e.name == "face";
    for (long long item = 0; item < e.count; ++item)
      for (const auto& p : e.props) {
        if (!p.list()) {
          std::string_view t = check(next(e, item), p.type, e, item, p.name);
          if (faces && !label.empty() && p.name == label) {
            int v = 0;
            text::to_int(t, v);
            labels.push_back(v);
          }
          continue;
        }
        std::string_view c = check(next(e, item), p.count_type, e, item, p.name);
        int n = 0;
        text::to_int(c, n);
        if (n < 0)
          throw Error(path, log::str(text::at_line(header_lines + lines.line()),
                                     "negative list length (", e.name, " ", item, ")"));
        for (int k = 0; k < n; ++k) check(next(e, item), p.type, e, item, p.name);
      }
  }
  return labels;
}

template <typename T>
bool copy_int_property(const OmMesh& mesh, const OpenMesh::BaseProperty* prop,
                       std::vector<int>& out) {
  auto* p = dynamic_cast<const OpenMesh::PropertyT<T>*>(prop);
  if (!p) return false;
  out.resize(mesh.n_faces());
  for (std::size_t i = 0; i < mesh.n_faces(); ++i) out[i] = static_cast<int>((*p)[i]);
  return true;
}

std::vector<int> face_labels(const std::string& path, const OmMesh& mesh, const std::string& name) {
  std::vector<int> out;
  for (auto it = mesh.fprops_begin(); it != mesh.fprops_end(); ++it) {
    const OpenMesh::BaseProperty* prop = *it;
    if (!prop || prop->name() != name) continue;
    if (copy_int_property<int>(mesh, prop, out) || copy_int_property<unsigned>(mesh, prop, out) ||
        copy_int_property<short>(mesh, prop, out) ||
        copy_int_property<unsigned short>(mesh, prop, out) ||
        copy_int_property<signed char>(mesh, prop, out) ||
        copy_int_property<unsigned char>(mesh, prop, out) ||
        copy_int_property<char>(mesh, prop, out))
      return out;
    throw Error(path, "face property '" + name + "' could not be read as integers");
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// STL

// ASCII STL grammar check; returns the number of facets.
long long check_stl_ascii(const std::string& path, const std::string& data) {
  text::Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  std::size_t ti = 0;
  auto next = [&](const char* expecting) -> std::string_view {
    while (ti >= tok.size()) {
      if (!lines.next(line))
        throw Error(path, std::string("truncated ASCII STL: the file ends where '") + expecting +
                              "' was expected");
      text::split(line, tok);
      ti = 0;
    }
    return tok[ti++];
  };
  auto expect = [&](const char* word) {
    std::string_view t = next(word);
    if (t != word)
      throw Error(path, text::at_line(lines.line()) + "expected '" + word + "', found " +
                            text::quoted(t));
  };
  auto number = [&](const char* what) {
    std::string_view t = next(what);
    double d;
    if (!text::to_double(t, d))
      throw Error(path, text::at_line(lines.line()) + std::string(what) + " " + text::quoted(t) +
                            " is not a finite number");
  };
  expect("solid");
  tok.clear();  // the rest of the first line is the solid's name
  long long facets = 0;
  for (;;) {
    std::string_view t = next("facet");
    if (t == "endsolid") {
      // Several solids may follow one another (OpenMesh reads them all).
      tok.clear();
      std::string_view more;
      do {
        if (!lines.next(more)) return facets;
        text::split(more, tok);
      } while (tok.empty());
      ti = 0;
      expect("solid");
      tok.clear();
      continue;
    }
    if (t != "facet")
      throw Error(path, text::at_line(lines.line()) + "expected 'facet' or 'endsolid', found " +
                            text::quoted(t));
    expect("normal");
    for (int k = 0; k < 3; ++k) number("normal component");
    expect("outer");
    expect("loop");
    for (int c = 0; c < 3; ++c) {
      expect("vertex");
      for (int k = 0; k < 3; ++k) number("vertex coordinate");
    }
    expect("endloop");
    expect("endfacet");
    ++facets;
  }
  return facets;
}

std::uint32_t u32_le(const std::string& d, std::size_t at) {
  return static_cast<std::uint32_t>(static_cast<unsigned char>(d[at])) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 1])) << 8 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 2])) << 16 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(d[at + 3])) << 24;
}

bool starts_with_solid(const std::string& d) {
  std::size_t i = 0;
  while (i < d.size() && std::isspace(static_cast<unsigned char>(d[i]))) ++i;
  return d.compare(i, 5, "solid") == 0;
}

bool looks_binary(const std::string& d) {
  const std::size_t n = std::min<std::size_t>(d.size(), 4096);
  for (std::size_t i = 0; i < n; ++i) {
    unsigned char c = static_cast<unsigned char>(d[i]);
    if (c == 0 || (c < 32 && c != '\n' && c != '\r' && c != '\t')) return true;
  }
  return false;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

PolygonSoup read_ply(const std::string& path, const std::string& label_property) {
  const std::string data = file_bytes(path);
  const PlyHeader h = parse_ply_header(path, data);
  const PlyElement* fe = h.find("face");
  const PlyProperty* label = label_property.empty() ? nullptr : fe->find(label_property);
  if (label && (label->list() || ply_type_is_real(label->type)))
    throw Error(path, "face property '" + label_property + "' is " +
                          (label->list() ? "a list" : label->type) + ", not an integer");
  const bool ascii = h.format == "ascii";
  std::vector<int> ascii_labels;
  if (ascii)
    ascii_labels = check_ply_ascii_body(path, data, h, label ? label_property : std::string());
  else
    check_ply_binary_size(path, h, data.size());

  OmMesh mesh;
  RecordingImporter rec(mesh);
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Default;
  if (label && !ascii) opt += OpenMesh::IO::Options::Custom;
  std::string messages;
  if (!read_with_openmesh(path, rec, opt, messages)) {
    if (messages.find("nexpected end of file") != std::string::npos)
      throw Error(path, "truncated PLY: unexpected end of file");
    throw Error(path, "OpenMesh could not read this PLY file" +
                          (messages.empty() ? std::string() : ": " + messages));
  }
  const long long nv = h.find("vertex")->count;
  PolygonSoup soup = to_soup(mesh, rec);
  if (soup.n_vertices() != nv || soup.n_faces() != fe->count)
    throw Error(path, log::str("OpenMesh read ", soup.n_vertices(), " of ", nv, " vertices and ",
                               soup.n_faces(), " of ", fe->count, " faces",
                               messages.empty() ? "" : ": ", messages));
  if (label) {
    soup.labels = ascii ? ascii_labels : face_labels(path, mesh, label_property);
    if (static_cast<int>(soup.labels.size()) != soup.n_faces())
      throw Error(path, "face property '" + label_property + "' was not read");
  }
  return soup;
}

PolygonSoup read_stl(const std::string& path) {
  const std::string data = file_bytes(path);
  const std::size_t size = data.size();
  long long facets = -1;
  const bool sized_binary = size >= 84 && 84 + 50ull * u32_le(data, 80) == size;
  if (!sized_binary) {
    if (starts_with_solid(data) && !looks_binary(data)) {
      facets = check_stl_ascii(path, data);
    } else if (size < 84) {
      throw Error(path, log::str("truncated binary STL: ", size,
                                 " bytes, less than its 84-byte header"));
    } else {
      const unsigned long long n = u32_le(data, 80), need = 84 + 50ull * n;
      throw Error(path, log::str(size < need ? "truncated binary STL: " : "corrupt binary STL: ",
                                 "the header declares ", n, " triangles (", need,
                                 " bytes) but the file has ", size, " bytes"));
    }
  } else {
    facets = u32_le(data, 80);
  }
  if (facets == 0) throw Error(path, "the file has no faces (a triangle mesh is expected)");

  OmMesh mesh;
  RecordingImporter rec(mesh);
  std::string messages;
  if (!read_with_openmesh(path, rec, OpenMesh::IO::Options::Default, messages))
    throw Error(path, "OpenMesh could not read this STL file" +
                          (messages.empty() ? std::string() : ": " + messages));
  PolygonSoup soup = to_soup(mesh, rec);
  if (soup.n_faces() != facets)
    throw Error(path, log::str("OpenMesh read ", soup.n_faces(), " of ", facets, " triangles",
                               messages.empty() ? "" : ": ", messages));
  // STL stores corners by position, merged on reading: a triangle with two equal corners has no
  // area and no valid connectivity. Drop such triangles rather than rejecting the file.
  PolygonSoup kept;
  kept.xyz = std::move(soup.xyz);
  int dropped = 0;
  for (int f = 0; f < soup.n_faces(); ++f) {
    const int* c = &soup.indices[soup.face_start[f]];
    const int n = soup.face_start[f + 1] - soup.face_start[f];
    if (n == 3 && (c[0] == c[1] || c[1] == c[2] || c[0] == c[2])) {
      ++dropped;
      continue;
    }
    kept.indices.insert(kept.indices.end(), c, c + n);
    kept.add_face_end();
  }
  if (dropped)
    log::warn(log::str(path, ": dropped ", dropped,
                       " degenerate triangles (two corners at the same position)"));
  return kept;
}

void write_stl(const std::string& temp, const std::string& path, const Eigen::MatrixXd& V,
               const Eigen::MatrixXi& F) {
  OmMesh mesh;
  mesh.reserve(V.rows(), 3 * F.rows(), F.rows());
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    mesh.add_vertex(OmMesh::Point(V(i, 0), V(i, 1), V(i, 2)));
  std::vector<OpenMesh::VertexHandle> corners(3);
  std::string messages;
  bool ok = false;
  {
    OpenMeshSession session;
    for (Eigen::Index f = 0; f < F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) corners[k] = OpenMesh::VertexHandle(F(f, k));
      if (mesh.add_face(corners).is_valid()) continue;
      // Not manifold with what is there already: STL has no connectivity, so give the
      // triangle corners of its own.
      for (int k = 0; k < 3; ++k) {
        const OmMesh::Point p = mesh.point(corners[k]);  // a copy: add_vertex may reallocate
        corners[k] = mesh.add_vertex(p);
      }
      mesh.add_face(corners);
    }
    if (static_cast<Eigen::Index>(mesh.n_faces()) != F.rows())
      throw Error(path, log::str("internal: OpenMesh kept ", mesh.n_faces(), " of ", F.rows(),
                                 " triangles"));
    try {
      ok = OpenMesh::IO::write_mesh(mesh, temp, OpenMesh::IO::Options::Binary);
    } catch (const std::exception& e) {
      messages = e.what();
    }
    if (messages.empty()) messages = session.messages();
  }
  std::error_code ec;
  if (!ok || !std::filesystem::is_regular_file(temp, ec))
    throw Error(path, "writing the STL file failed" +
                          (messages.empty() ? std::string() : ": " + messages));
}

}  // namespace hand::io::detail
