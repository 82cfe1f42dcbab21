// NRRD volumes: .nrrd with attached data, .nhdr with a "data file:"; written as .nrrd (gzip,
// LPS, as 3D Slicer writes them). 3D Slicer's segmentations (.seg.nrrd) are read with their
// layers and key/value pairs (read_nrrd_layers; segment names: lib/io/slicer_seg.cpp).
//
// The header is parsed here, not with vtkNrrdReader, because VTK 9.1's vtkNrrdReader ignores
// the orientation in "space directions" (checked: its output has an identity direction and
// spacings taken from the vectors) and ignores "space" (an LPS origin is returned as it is),
// so oblique or LPS volumes, which is what 3D Slicer writes, would land in the wrong place.
//
// Supported: dimension 3, or 4 with a first, non-spatial axis (a "none" space direction: the
// layers of a segmentation, or any list of volumes); types int8..uint64, float, double (all
// NRRD spellings); encodings raw, gzip and ascii; endian; byte skip (-1 for raw) and line
// skip; space RAS, LAS, LPS and scanner-xyz (taken as RAS; also a bare "space dimension: 3");
// space directions and space origin, else spacings with the origin at 0. World positions are
// converted to RAS.
#include <Eigen/Dense>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "volume_formats.h"

namespace fs = std::filesystem;

namespace hand::io::detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;

bool sample_from_nrrd_type(const std::string& t, Sample& s) {
  static const std::map<std::string, Sample> types = {
      {"signed char", Sample::I8},
      {"int8", Sample::I8},
      {"int8_t", Sample::I8},
      {"uchar", Sample::U8},
      {"unsigned char", Sample::U8},
      {"uint8", Sample::U8},
      {"uint8_t", Sample::U8},
      {"short", Sample::I16},
      {"short int", Sample::I16},
      {"signed short", Sample::I16},
      {"signed short int", Sample::I16},
      {"int16", Sample::I16},
      {"int16_t", Sample::I16},
      {"ushort", Sample::U16},
      {"unsigned short", Sample::U16},
      {"unsigned short int", Sample::U16},
      {"uint16", Sample::U16},
      {"uint16_t", Sample::U16},
      {"int", Sample::I32},
      {"signed int", Sample::I32},
      {"int32", Sample::I32},
      {"int32_t", Sample::I32},
      {"uint", Sample::U32},
      {"unsigned int", Sample::U32},
      {"uint32", Sample::U32},
      {"uint32_t", Sample::U32},
      {"longlong", Sample::I64},
      {"long long", Sample::I64},
      {"long long int", Sample::I64},
      {"signed long long", Sample::I64},
      {"signed long long int", Sample::I64},
      {"int64", Sample::I64},
      {"int64_t", Sample::I64},
      {"ulonglong", Sample::U64},
      {"unsigned long long", Sample::U64},
      {"unsigned long long int", Sample::U64},
      {"uint64", Sample::U64},
      {"uint64_t", Sample::U64},
      {"float", Sample::F32},
      {"double", Sample::F64}};
  auto it = types.find(t);
  if (it == types.end()) return false;
  s = it->second;
  return true;
}

/// Parses "(x,y,z)" vectors separated by blanks; "none" entries are returned as NaN vectors.
bool parse_vectors(const std::string& text, std::vector<Eigen::Vector3d>& out) {
  out.clear();
  std::size_t p = 0;
  while (true) {
    while (p < text.size() && std::isspace(static_cast<unsigned char>(text[p]))) ++p;
    if (p >= text.size()) return true;
    if (text.compare(p, 4, "none") == 0) {
      out.push_back(Eigen::Vector3d::Constant(std::nan("")));
      p += 4;
      continue;
    }
    if (text[p] != '(') return false;
    const auto close = text.find(')', p);
    if (close == std::string::npos) return false;
    std::string inner = text.substr(p + 1, close - p - 1);
    for (char& c : inner)
      if (c == ',') c = ' ';
    const std::vector<std::string> words = split_words(inner);
    if (words.size() != 3) return false;
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i)
      if (!parse_double(words[static_cast<std::size_t>(i)], v[i])) return false;
    out.push_back(v);
    p = close + 1;
  }
}

struct Header {
  std::map<std::string, std::string> fields;     ///< lower-case field name -> value
  std::map<std::string, std::string> key_values;  ///< "key:=value" lines, as written
  std::size_t data_offset = 0;                    ///< first byte after the blank line
  bool ended = false;                             ///< a blank line closed the header

  const std::string* get(std::initializer_list<const char*> keys) const {
    for (const char* k : keys) {
      auto it = fields.find(k);
      if (it != fields.end()) return &it->second;
    }
    return nullptr;
  }
  const std::string& require(const std::string& path, const char* key) const {
    const std::string* v = get({key});
    if (!v) throw Error(path, std::string("NRRD header has no '") + key + "' field");
    return *v;
  }
};

/// The header's lines up to the first empty line (or the end of a detached header).
Header parse_header(const std::string& path, const std::string& bytes) {
  if (bytes.compare(0, 7, "NRRD000") != 0)
    throw Error(path, "not a NRRD file (no NRRD000x magic on the first line)");
  Header h;
  std::size_t pos = bytes.find('\n');
  if (pos == std::string::npos) throw Error(path, "NRRD header has no fields");
  ++pos;
  int line_no = 1;
  while (pos < bytes.size()) {
    if (pos > kMaxHeaderBytes) throw Error(path, "NRRD header longer than 1 MiB (corrupt?)");
    std::size_t nl = bytes.find('\n', pos);
    const std::size_t end = (nl == std::string::npos) ? bytes.size() : nl;
    std::string line = bytes.substr(pos, end - pos);
    pos = (nl == std::string::npos) ? bytes.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      h.ended = true;
      break;
    }
    if (line[0] == '#') continue;
    if (const auto kv = line.find(":="); kv != std::string::npos) {
      h.key_values[line.substr(0, kv)] = line.substr(kv + 2);
      continue;
    }
    const auto colon = line.find(": ");
    if (colon == std::string::npos)
      throw Error(path, "NRRD header line " + std::to_string(line_no) + " is not 'field: value'");
    h.fields[to_lower(trim(line.substr(0, colon)))] = trim(line.substr(colon + 2));
  }
  h.data_offset = pos;
  return h;
}

enum class Encoding { Raw, Gzip, Ascii };

/// What the samples are and how they are stored.
struct Layout {
  int dimension = 3;        ///< 3, or 4 with a list axis first
  int layers = 1;           ///< the size of a 4D file's first (non-spatial) axis, else 1
  Eigen::Vector3i dims;     ///< the spatial axes
  Sample sample = Sample::U8;
  Encoding encoding = Encoding::Raw;
  bool swap = false;        ///< byte order differs from the host's
};

Layout parse_layout(const std::string& path, const Header& h) {
  Layout l;
  long long dimension = 0;
  if (!parse_int64(h.require(path, "dimension"), dimension))
    throw Error(path, "bad NRRD dimension '" + h.require(path, "dimension") + "'");
  if (dimension != 3 && dimension != 4)
    throw Error(path, "NRRD dimension is " + std::to_string(dimension) +
                          "; only 3D volumes (or 4D lists of them) are supported");
  if (!sample_from_nrrd_type(to_lower(h.require(path, "type")), l.sample))
    throw Error(path, "unsupported NRRD type '" + h.require(path, "type") +
                          "' (supported: signed/unsigned 8-64 bit integers, float, double)");
  const std::vector<std::string> words = split_words(h.require(path, "sizes"));
  bool ok = words.size() == static_cast<std::size_t>(dimension);
  std::vector<long long> sizes(words.size());
  for (std::size_t a = 0; ok && a < words.size(); ++a)
    ok = parse_int64(words[a], sizes[a]) && sizes[a] > 0 && sizes[a] <= (1 << 30);
  if (!ok)
    throw Error(path, "bad NRRD sizes '" + h.require(path, "sizes") + "' (expected " +
                          std::to_string(dimension) + " positive integers)");
  l.dimension = static_cast<int>(dimension);
  const std::size_t first = dimension == 4 ? 1 : 0;
  if (dimension == 4) {
    if (sizes[0] > 256) throw Error(path, "NRRD list axis of " + std::to_string(sizes[0]) + " volumes (at most 256)");
    l.layers = static_cast<int>(sizes[0]);
  }
  for (int a = 0; a < 3; ++a) l.dims[a] = static_cast<int>(sizes[first + static_cast<std::size_t>(a)]);

  const std::string encoding = to_lower(h.require(path, "encoding"));
  if (encoding == "raw")
    l.encoding = Encoding::Raw;
  else if (encoding == "gzip" || encoding == "gz")
    l.encoding = Encoding::Gzip;
  else if (encoding == "ascii" || encoding == "text" || encoding == "txt")
    l.encoding = Encoding::Ascii;
  else
    throw Error(path, "unsupported NRRD encoding '" + h.require(path, "encoding") +
                          "' (supported: raw, gzip, ascii)");
  if (l.encoding != Encoding::Ascii && sample_size(l.sample) > 1) {
    const std::string* e = h.get({"endian"});
    if (!e) throw Error(path, "NRRD header has no 'endian' field, needed for multi-byte types");
    const std::string endian = to_lower(*e);
    if (endian != "little" && endian != "big")
      throw Error(path, "bad NRRD endian '" + *e + "' (expected little or big)");
    l.swap = (endian == "little") != host_is_little_endian();
  }
  return l;
}

/// The world (RAS) of the spatial axes: index -> world.
Eigen::Matrix4d parse_geometry(const std::string& path, const Header& h, int dimension) {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();  // columns: world step of i, j, k
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d flip(1, 1, 1);
  const std::string* space = h.get({"space"});
  const std::string* space_dim = h.get({"space dimension"});
  if (space) {
    const std::string s = to_lower(*space);
    if (s == "right-anterior-superior" || s == "ras" || s == "scanner-xyz") {
    } else if (s == "left-anterior-superior" || s == "las") {
      flip = Eigen::Vector3d(-1, 1, 1);
    } else if (s == "left-posterior-superior" || s == "lps") {
      flip = Eigen::Vector3d(-1, -1, 1);
    } else {
      throw Error(path, "unsupported NRRD space '" + *space +
                            "' (supported: right-anterior-superior, left-anterior-superior, "
                            "left-posterior-superior, scanner-xyz)");
    }
  } else if (space_dim) {
    long long sd;
    if (!parse_int64(*space_dim, sd) || sd != 3)
      throw Error(path, "NRRD space dimension is '" + *space_dim + "'; only 3 is supported");
  }
  const std::size_t first = dimension == 4 ? 1 : 0;
  if (dimension == 4 && !h.get({"space directions"})) {
    // Without space directions only the kinds or a NaN spacing say which axis is the list.
    const std::vector<std::string> kinds = split_words(h.get({"kinds"}) ? *h.get({"kinds"}) : "");
    const std::vector<std::string> spacings = split_words(h.get({"spacings"}) ? *h.get({"spacings"}) : "");
    const bool listed = (!kinds.empty() && to_lower(kinds[0]) != "domain" && to_lower(kinds[0]) != "space" &&
                         to_lower(kinds[0]) != "time") ||
                        (!spacings.empty() && to_lower(spacings[0]) == "nan");
    if (!listed)
      throw Error(path, "4D NRRD whose first axis is not marked as a list (kinds, a 'none' space direction or a NaN "
                        "spacing): only a list of volumes along the first axis is supported");
  }
  if (const std::string* sdir = h.get({"space directions"})) {
    if (!space && !space_dim)
      throw Error(path, "NRRD 'space directions' without a 'space' or 'space dimension' field");
    std::vector<Eigen::Vector3d> dirs;
    if (!parse_vectors(*sdir, dirs) || dirs.size() != static_cast<std::size_t>(dimension))
      throw Error(path, "bad NRRD space directions '" + sdir->substr(0, 120) + "'");
    if (dimension == 4 && dirs[0].allFinite())
      throw Error(path, "4D NRRD: the first axis has a space direction; only a non-spatial first axis (none) is supported");
    for (int a = 0; a < 3; ++a) {
      if (!dirs[first + static_cast<std::size_t>(a)].allFinite())
        throw Error(path, "NRRD space direction of axis " + std::to_string(first + static_cast<std::size_t>(a)) +
                              " is 'none'; the three volume axes must be spatial");
      M.col(a) = dirs[first + static_cast<std::size_t>(a)];
    }
  } else if (const std::string* sp = h.get({"spacings"})) {
    const std::vector<std::string> words = split_words(*sp);
    if (words.size() != static_cast<std::size_t>(dimension)) throw Error(path, "bad NRRD spacings '" + *sp + "'");
    for (int a = 0; a < 3; ++a) {
      double d;
      const std::string& w = words[first + static_cast<std::size_t>(a)];
      if (to_lower(w) == "nan")
        d = 1;
      else if (!parse_double(w, d) || d == 0)
        throw Error(path, "bad NRRD spacings '" + *sp + "'");
      M(a, a) = d;
    }
  }
  if (const std::string* so = h.get({"space origin"})) {
    std::vector<Eigen::Vector3d> o;
    if (!parse_vectors(*so, o) || o.size() != 1 || !o[0].allFinite())
      throw Error(path, "bad NRRD space origin '" + so->substr(0, 120) + "'");
    origin = o[0];
  }
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A.topLeftCorner<3, 3>() = flip.asDiagonal() * M;
  A.topRightCorner<3, 1>() = flip.asDiagonal() * origin;
  return A;
}

/// The bytes that hold the samples (the file's own after its header, or the detached data
/// file's) and where they start, after any line skip.
struct Source {
  std::string detached;
  const std::string* bytes = nullptr;
  std::string path;
  std::size_t begin = 0;
};

void locate_data(const std::string& path, const std::string& bytes, const Header& h, Source& src) {
  src.bytes = &bytes;
  src.path = path;
  src.begin = h.data_offset;
  if (const std::string* df = h.get({"data file", "datafile"})) {
    const std::vector<std::string> words = split_words(*df);
    if (words.empty() || to_lower(words[0]) == "list" || df->find('%') != std::string::npos)
      throw Error(path, "NRRD 'data file: " + *df + "': only a single detached data file is supported");
    fs::path p(*df);
    src.path = (p.is_absolute() ? p : fs::path(path).parent_path() / p).string();
    std::error_code ec;
    if (!fs::exists(src.path, ec)) throw Error(path, "the NRRD data file '" + *df + "' does not exist");
    src.detached = read_binary_file(src.path);
    src.bytes = &src.detached;
    src.begin = 0;
  } else if (!h.ended) {
    throw Error(path, extension(path) == ".nhdr" ? "detached NRRD header has no 'data file' field"
                                                 : "no data: the NRRD header does not end with an empty line");
  }
  if (const std::string* ls = h.get({"line skip", "lineskip"})) {
    long long n;
    if (!parse_int64(*ls, n) || n < 0) throw Error(path, "bad NRRD line skip '" + *ls + "'");
    for (long long i = 0; i < n; ++i) {
      const auto nl = src.bytes->find('\n', src.begin);
      if (nl == std::string::npos) throw Error(src.path, "truncated: fewer lines than 'line skip' asks to skip");
      src.begin = nl + 1;
    }
  }
}

/// Every sample of the file (layers fastest, then x, y, z), decoded to float.
std::vector<float> read_samples(const std::string& path, const Header& h, const Layout& l, const Source& src) {
  long long byte_skip = 0;
  if (const std::string* bs = h.get({"byte skip", "byteskip"})) {
    if (!parse_int64(*bs, byte_skip) || byte_skip < -1) throw Error(path, "bad NRRD byte skip '" + *bs + "'");
    if (byte_skip == -1 && l.encoding != Encoding::Raw)
      throw Error(path, "NRRD 'byte skip: -1' is only allowed with raw encoding");
  }
  const std::size_t nvox = checked_voxel_count(path, l.dims, "sizes");
  if (nvox * static_cast<std::size_t>(l.layers) > kMaxVoxels)
    throw Error(path, "sizes: " + std::to_string(l.layers) + " volumes of " + std::to_string(nvox) +
                          " voxels are more than the 2^31 supported");
  const std::size_t n = nvox * static_cast<std::size_t>(l.layers);
  const std::size_t nbytes = n * sample_size(l.sample);
  const std::size_t available = src.bytes->size() - std::min(src.begin, src.bytes->size());
  const unsigned char* data =
      reinterpret_cast<const unsigned char*>(src.bytes->data()) + std::min(src.begin, src.bytes->size());
  std::vector<float> out;
  if (l.encoding == Encoding::Raw) {
    const std::size_t skip = byte_skip == -1 ? (available >= nbytes ? available - nbytes : 0)
                                             : static_cast<std::size_t>(byte_skip);
    if (skip > available || available - skip < nbytes)
      throw Error(src.path, "truncated voxel data: " + std::to_string(skip > available ? 0 : available - skip) +
                                " bytes, sizes and type need " + std::to_string(nbytes));
    decode_samples(data + skip, n, l.sample, l.swap, out);
  } else if (l.encoding == Encoding::Gzip) {
    const std::size_t skip = static_cast<std::size_t>(byte_skip);  // applies after inflating
    if (nbytes + skip > max_inflated_size(available))
      throw Error(src.path, "truncated: sizes need " + std::to_string(nbytes) + " bytes, more than " +
                                std::to_string(available) + " compressed bytes can hold");
    const std::string raw = inflate_exact(src.path, "gzip voxel data", data, available, nbytes + skip);
    decode_samples(reinterpret_cast<const unsigned char*>(raw.data()) + skip, n, l.sample, l.swap, out);
  } else {
    parse_ascii_samples(src.path, reinterpret_cast<const char*>(data),
                        reinterpret_cast<const char*>(data) + available, n, out);
  }
  return out;
}

/// NRRD's name of a type: the sized integer names, "float" and "double".
const char* nrrd_type(Sample s) {
  return s == Sample::F32 ? "float" : s == Sample::F64 ? "double" : sample_name(s);
}

}  // namespace

NrrdLayers read_nrrd_layers(const std::string& path, int max_layers) {
  const std::string bytes = read_binary_file(path);
  const Header h = parse_header(path, bytes);
  const Layout l = parse_layout(path, h);
  const Eigen::Matrix4d A = parse_geometry(path, h, l.dimension);
  Source src;
  locate_data(path, bytes, h, src);
  if (l.layers > max_layers)
    throw Error(path, "a 4D NRRD of " + std::to_string(l.layers) +
                          " volumes, where one volume is expected (a segmentation with overlapping segments: "
                          "give it to hseg as seeds)");
  std::vector<float> all = read_samples(path, h, l, src);
  NrrdLayers out;
  out.key_values = h.key_values;
  const std::size_t nvox = all.size() / static_cast<std::size_t>(l.layers);
  for (int k = 0; k < l.layers; ++k) {
    Volume v;
    v.dims = l.dims;
    v.kind = kind_for(l.sample);
    v.set_index_to_world(A, path + " (space directions)");
    if (l.layers == 1) {
      v.data = std::move(all);  // one copy of the voxels, not two
    } else {
      v.data.resize(nvox);
      for (std::size_t i = 0; i < nvox; ++i) v.data[i] = all[i * static_cast<std::size_t>(l.layers) + static_cast<std::size_t>(k)];
    }
    out.layers.push_back(std::move(v));
  }
  return out;
}

std::map<std::string, std::string> read_nrrd_key_values(const std::string& path) {
  return parse_header(path, read_binary_file(path)).key_values;
}

Volume read_nrrd(const std::string& path) { return std::move(read_nrrd_layers(path, 1).layers[0]); }

void write_nrrd(const std::string& path, const Volume& volume) {
  const Sample sample = storage_sample(path, volume);
  // LPS, as 3D Slicer and ITK write NRRD: flip x and y of the RAS index -> world map.
  Eigen::Matrix4d A = volume.index_to_world();
  A.row(0) *= -1;
  A.row(1) *= -1;
  auto vec = [](const Eigen::Vector3d& x) {
    return "(" + format_double(x[0]) + "," + format_double(x[1]) + "," + format_double(x[2]) + ")";
  };
  std::string header = "NRRD0004\n# Complete NRRD file format specification at:\n"
                       "# http://teem.sourceforge.net/nrrd/format.html\n";
  header += std::string("type: ") + nrrd_type(sample) + "\ndimension: 3\nspace: left-posterior-superior\n";
  header += "sizes: " + std::to_string(volume.dims.x()) + " " + std::to_string(volume.dims.y()) + " " +
            std::to_string(volume.dims.z()) + "\n";
  header += "space directions: " + vec(A.block<3, 1>(0, 0)) + " " + vec(A.block<3, 1>(0, 1)) + " " +
            vec(A.block<3, 1>(0, 2)) + "\n";
  header += "kinds: domain domain domain\n";
  header += std::string("endian: ") + (host_is_little_endian() ? "little" : "big") + "\n";
  header += "encoding: gzip\nspace origin: " + vec(A.block<3, 1>(0, 3)) + "\n\n";
  StagedFile out(path);
  write_bytes(out.temp(), header + deflate_zlib(path, encode_samples(volume, sample), true), path);
  out.commit();
}

}  // namespace hand::io::detail
