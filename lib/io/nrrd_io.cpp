// NRRD volumes (.nrrd with attached data, .nhdr with a "data file:"), read only.
//
// The header is parsed here, not with vtkNrrdReader, because VTK 9.1's vtkNrrdReader ignores
// the orientation in "space directions" (checked: its output has an identity direction and
// spacings taken from the vectors) and ignores "space" (an LPS origin is returned as it is),
// so oblique or LPS volumes, which is what 3D Slicer writes, would land in the wrong place.
//
// Supported: dimension 3; types int8..uint64, float, double (all NRRD spellings); encodings
// raw, gzip and ascii; endian; byte skip (-1 for raw) and line skip; space RAS, LAS, LPS and
// scanner-xyz (taken as RAS; also a bare "space dimension: 3"); space directions and space
// origin, else spacings with the origin at 0. World positions are converted to RAS.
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

}  // namespace

Volume read_nrrd(const std::string& path) {
  const std::string bytes = read_binary_file(path);
  if (bytes.compare(0, 7, "NRRD000") != 0)
    throw Error(path, "not a NRRD file (no NRRD000x magic on the first line)");

  // Header: lines up to the first empty line (or the end of a detached header).
  std::map<std::string, std::string> fields;
  std::size_t pos = bytes.find('\n');
  if (pos == std::string::npos) throw Error(path, "NRRD header has no fields");
  ++pos;
  int line_no = 1;
  bool ended = false;
  while (pos < bytes.size()) {
    if (pos > kMaxHeaderBytes) throw Error(path, "NRRD header longer than 1 MiB (corrupt?)");
    std::size_t nl = bytes.find('\n', pos);
    const std::size_t end = (nl == std::string::npos) ? bytes.size() : nl;
    std::string line = bytes.substr(pos, end - pos);
    pos = (nl == std::string::npos) ? bytes.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      ended = true;
      break;
    }
    if (line[0] == '#') continue;
    if (line.find(":=") != std::string::npos) continue;  // key/value pairs: not ours
    const auto colon = line.find(": ");
    if (colon == std::string::npos)
      throw Error(path, "NRRD header line " + std::to_string(line_no) + " is not 'field: value'");
    fields[to_lower(trim(line.substr(0, colon)))] = trim(line.substr(colon + 2));
  }
  const std::size_t attached_offset = pos;
  auto get = [&](std::initializer_list<const char*> keys) -> const std::string* {
    for (const char* k : keys) {
      auto it = fields.find(k);
      if (it != fields.end()) return &it->second;
    }
    return nullptr;
  };
  auto require = [&](const char* key) -> const std::string& {
    const std::string* v = get({key});
    if (!v) throw Error(path, std::string("NRRD header has no '") + key + "' field");
    return *v;
  };

  long long dimension = 0;
  if (!parse_int64(require("dimension"), dimension))
    throw Error(path, "bad NRRD dimension '" + require("dimension") + "'");
  if (dimension != 3)
    throw Error(path, "NRRD dimension is " + std::to_string(dimension) +
                          "; only 3D scalar volumes are supported");
  Sample sample;
  const std::string type_text = to_lower(require("type"));
  if (!sample_from_nrrd_type(type_text, sample))
    throw Error(path, "unsupported NRRD type '" + require("type") +
                          "' (supported: signed/unsigned 8-64 bit integers, float, double)");

  Eigen::Vector3i dims;
  {
    const std::vector<std::string> words = split_words(require("sizes"));
    bool ok = words.size() == 3;
    for (std::size_t a = 0; ok && a < 3; ++a) {
      long long d;
      ok = parse_int64(words[a], d) && d > 0 && d <= (1 << 30);
      if (ok) dims[static_cast<int>(a)] = static_cast<int>(d);
    }
    if (!ok)
      throw Error(path,
                  "bad NRRD sizes '" + require("sizes") + "' (expected 3 positive integers)");
  }
  const std::size_t nvox = checked_voxel_count(path, dims, "sizes");
  const std::size_t nbytes = nvox * sample_size(sample);

  const std::string encoding = to_lower(require("encoding"));
  enum class Enc { Raw, Gzip, Ascii } enc;
  if (encoding == "raw")
    enc = Enc::Raw;
  else if (encoding == "gzip" || encoding == "gz")
    enc = Enc::Gzip;
  else if (encoding == "ascii" || encoding == "text" || encoding == "txt")
    enc = Enc::Ascii;
  else
    throw Error(path, "unsupported NRRD encoding '" + require("encoding") +
                          "' (supported: raw, gzip, ascii)");

  bool swap = false;
  if (enc != Enc::Ascii && sample_size(sample) > 1) {
    const std::string* e = get({"endian"});
    if (!e) throw Error(path, "NRRD header has no 'endian' field, needed for multi-byte types");
    const std::string endian = to_lower(*e);
    if (endian != "little" && endian != "big")
      throw Error(path, "bad NRRD endian '" + *e + "' (expected little or big)");
    swap = (endian == "little") != host_is_little_endian();
  }

  // Geometry.
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();  // columns: world step of i, j, k
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d flip(1, 1, 1);
  const std::string* space = get({"space"});
  const std::string* space_dim = get({"space dimension"});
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
  if (const std::string* sdir = get({"space directions"})) {
    if (!space && !space_dim)
      throw Error(path, "NRRD 'space directions' without a 'space' or 'space dimension' field");
    std::vector<Eigen::Vector3d> dirs;
    if (!parse_vectors(*sdir, dirs) || dirs.size() != 3)
      throw Error(path, "bad NRRD space directions '" + sdir->substr(0, 120) + "'");
    for (int a = 0; a < 3; ++a) {
      if (!dirs[static_cast<std::size_t>(a)].allFinite())
        throw Error(path, "NRRD space direction of axis " + std::to_string(a) +
                              " is 'none'; all three axes must be spatial");
      M.col(a) = dirs[static_cast<std::size_t>(a)];
    }
  } else if (const std::string* sp = get({"spacings"})) {
    const std::vector<std::string> words = split_words(*sp);
    if (words.size() != 3) throw Error(path, "bad NRRD spacings '" + *sp + "'");
    for (int a = 0; a < 3; ++a) {
      double d;
      const std::string& w = words[static_cast<std::size_t>(a)];
      if (to_lower(w) == "nan")
        d = 1;
      else if (!parse_double(w, d) || d == 0)
        throw Error(path, "bad NRRD spacings '" + *sp + "'");
      M(a, a) = d;
    }
  }
  if (const std::string* so = get({"space origin"})) {
    std::vector<Eigen::Vector3d> o;
    if (!parse_vectors(*so, o) || o.size() != 1 || !o[0].allFinite())
      throw Error(path, "bad NRRD space origin '" + so->substr(0, 120) + "'");
    origin = o[0];
  }

  // Data source.
  std::string detached;
  const std::string* source = &bytes;
  std::string data_path = path;
  std::size_t begin = attached_offset;
  if (const std::string* df = get({"data file", "datafile"})) {
    const std::vector<std::string> words = split_words(*df);
    if (words.empty() || to_lower(words[0]) == "list" || df->find('%') != std::string::npos)
      throw Error(path, "NRRD 'data file: " + *df +
                            "': only a single detached data file is supported");
    fs::path p(*df);
    data_path = (p.is_absolute() ? p : fs::path(path).parent_path() / p).string();
    std::error_code ec;
    if (!fs::exists(data_path, ec))
      throw Error(path, "the NRRD data file '" + *df + "' does not exist");
    detached = read_binary_file(data_path);
    source = &detached;
    begin = 0;
  } else if (!ended) {
    throw Error(path, extension(path) == ".nhdr"
                          ? "detached NRRD header has no 'data file' field"
                          : "no data: the NRRD header does not end with an empty line");
  }

  if (const std::string* ls = get({"line skip", "lineskip"})) {
    long long n;
    if (!parse_int64(*ls, n) || n < 0) throw Error(path, "bad NRRD line skip '" + *ls + "'");
    for (long long i = 0; i < n; ++i) {
      const auto nl = source->find('\n', begin);
      if (nl == std::string::npos)
        throw Error(data_path, "truncated: fewer lines than 'line skip' asks to skip");
      begin = nl + 1;
    }
  }
  long long byte_skip = 0;
  if (const std::string* bs = get({"byte skip", "byteskip"})) {
    if (!parse_int64(*bs, byte_skip) || byte_skip < -1)
      throw Error(path, "bad NRRD byte skip '" + *bs + "'");
    if (byte_skip == -1 && enc != Enc::Raw)
      throw Error(path, "NRRD 'byte skip: -1' is only allowed with raw encoding");
  }

  Volume v;
  v.dims = dims;
  const std::size_t available = source->size() - std::min(begin, source->size());
  const unsigned char* data = reinterpret_cast<const unsigned char*>(source->data()) +
                              std::min(begin, source->size());
  if (enc == Enc::Raw) {
    std::size_t skip = 0;
    if (byte_skip == -1)
      skip = available >= nbytes ? available - nbytes : 0;
    else
      skip = static_cast<std::size_t>(byte_skip);
    if (skip > available || available - skip < nbytes)
      throw Error(data_path, "truncated voxel data: " +
                                 std::to_string(skip > available ? 0 : available - skip) +
                                 " bytes, sizes and type need " + std::to_string(nbytes));
    decode_samples(data + skip, nvox, sample, swap, v.data);
  } else if (enc == Enc::Gzip) {
    const std::size_t skip = static_cast<std::size_t>(byte_skip);  // applies after inflating
    if (nbytes + skip > max_inflated_size(available))
      throw Error(data_path, "truncated: sizes need " + std::to_string(nbytes) +
                                 " bytes, more than " + std::to_string(available) +
                                 " compressed bytes can hold");
    const std::string raw =
        inflate_exact(data_path, "gzip voxel data", data, available, nbytes + skip);
    decode_samples(reinterpret_cast<const unsigned char*>(raw.data()) + skip, nvox, sample, swap,
                   v.data);
  } else {
    parse_ascii_samples(data_path, reinterpret_cast<const char*>(data),
                        reinterpret_cast<const char*>(data) + available, nvox, v.data);
  }
  v.kind = kind_for(sample);

  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A.topLeftCorner<3, 3>() = flip.asDiagonal() * M;
  A.topRightCorner<3, 1>() = flip.asDiagonal() * origin;
  v.set_index_to_world(A, path + " (space directions)");
  return v;
}

}  // namespace hand::io::detail
