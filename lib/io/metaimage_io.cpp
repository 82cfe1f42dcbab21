// MetaImage volumes: .mha (header + data in one file) and .mhd (header + a .raw/.zraw file).
//
// The header is parsed and written here rather than through vtkMetaImageReader/Writer,
// because VTK 9.1's MetaImage classes drop the orientation: the reader sets only SPACING and
// ORIGIN on its output (checked: a TransformMatrix of a 90 degree rotation reads back as an
// identity DirectionMatrix), does not convert LPS, and the writer writes no TransformMatrix,
// so an oblique scan would come back axis-aligned. The format is a few lines of text.
//
// Conventions (as ITK's MetaImageIO, the reference writer):
// - World coordinates on disk are LPS; ours are RAS, so x and y of the origin and of every
//   direction vector change sign: W_ras = diag(-1, -1, 1) W_lps.
// - TransformMatrix lists the direction matrix column by column: its first three numbers
//   are the world direction of the i axis, then j, then k (itk::MetaImageIO reads
//   transformMatrix[ii * N + jj] as component jj of the direction of axis ii).
// - Without a BinaryData field the data is ASCII (MetaIO's default).
// - AnatomicalOrientation is informative only and ignored, as ITK does.
#include <Eigen/Dense>
#include <cctype>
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

bool sample_from_element_type(const std::string& t, Sample& s) {
  static const std::map<std::string, Sample> types = {
      {"MET_UCHAR", Sample::U8},      {"MET_CHAR", Sample::I8},
      {"MET_USHORT", Sample::U16},    {"MET_SHORT", Sample::I16},
      {"MET_UINT", Sample::U32},      {"MET_INT", Sample::I32},
      {"MET_ULONG", Sample::U32},     {"MET_LONG", Sample::I32},  // MetaIO longs are 4 bytes
      {"MET_ULONG_LONG", Sample::U64}, {"MET_LONG_LONG", Sample::I64},
      {"MET_FLOAT", Sample::F32},     {"MET_DOUBLE", Sample::F64}};
  auto it = types.find(t);
  if (it == types.end()) return false;
  s = it->second;
  return true;
}

const char* element_type(Sample s) {
  switch (s) {
    case Sample::U8: return "MET_UCHAR";
    case Sample::I8: return "MET_CHAR";
    case Sample::U16: return "MET_USHORT";
    case Sample::I16: return "MET_SHORT";
    case Sample::U32: return "MET_UINT";
    case Sample::I32: return "MET_INT";
    case Sample::U64: return "MET_ULONG_LONG";
    case Sample::I64: return "MET_LONG_LONG";
    case Sample::F32: return "MET_FLOAT";
    case Sample::F64: return "MET_DOUBLE";
  }
  return "MET_FLOAT";
}

struct Header {
  std::map<std::string, std::string> fields;  // lower-case key -> value
  std::map<std::string, std::string> names;   // lower-case key -> key as written
  std::size_t data_offset = 0;                // where LOCAL data starts

  const std::string* get(std::initializer_list<const char*> keys) const {
    for (const char* k : keys) {
      auto it = fields.find(k);
      if (it != fields.end()) return &it->second;
    }
    return nullptr;
  }
};

Header parse_header(const std::string& path, const std::string& bytes) {
  Header h;
  std::size_t pos = 0;
  int line_no = 0;
  while (true) {
    if (pos >= bytes.size())
      throw Error(path, "no ElementDataFile line: not a complete MetaImage header");
    if (pos > kMaxHeaderBytes)
      throw Error(path, "no ElementDataFile line in the first MiB: not a MetaImage header");
    std::size_t nl = bytes.find('\n', pos);
    const std::size_t end = (nl == std::string::npos) ? bytes.size() : nl;
    std::string line = bytes.substr(pos, end - pos);
    ++line_no;
    pos = (nl == std::string::npos) ? bytes.size() : nl + 1;
    line = trim(line);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    const std::string key = trim(line.substr(0, eq == std::string::npos ? 0 : eq));
    bool key_ok = !key.empty();
    for (char c : key)
      if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_') key_ok = false;
    if (eq == std::string::npos || !key_ok)
      throw Error(path, "line " + std::to_string(line_no) +
                            " is not 'Key = Value': not a MetaImage header");
    const std::string lower = to_lower(key);
    h.fields[lower] = trim(line.substr(eq + 1));
    h.names[lower] = key;
    if (lower == "elementdatafile") {
      h.data_offset = pos;
      return h;
    }
  }
}

std::vector<double> numbers(const std::string& path, const Header& h, const char* key,
                            std::size_t count) {
  const std::string& value = h.fields.at(key);
  const std::vector<std::string> words = split_words(value);
  std::vector<double> out;
  for (const std::string& w : words) {
    double d;
    if (!parse_double(w, d)) {
      out.clear();
      break;
    }
    out.push_back(d);
  }
  if (out.size() != count)
    throw Error(path, "bad " + h.names.at(key) + " '" + value.substr(0, 80) + "' (expected " +
                          std::to_string(count) + " numbers)");
  return out;
}

bool truth(const std::string& path, const Header& h, const char* key, bool fallback) {
  auto it = h.fields.find(key);
  if (it == h.fields.end()) return fallback;
  const std::string v = to_lower(it->second);
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  throw Error(path, "bad " + h.names.at(key) + " '" + it->second + "' (expected True or False)");
}

// LPS <-> RAS: negate the x and y rows.
Eigen::Matrix4d flip_xy(Eigen::Matrix4d A) {
  A.row(0) *= -1;
  A.row(1) *= -1;
  return A;
}

}  // namespace

Volume read_metaimage(const std::string& path) {
  const std::string bytes = read_binary_file(path);
  const Header h = parse_header(path, bytes);

  if (const std::string* t = h.get({"objecttype"}); t && to_lower(*t) != "image")
    throw Error(path, "ObjectType is '" + *t + "', expected Image");
  if (!h.get({"ndims"})) throw Error(path, "no NDims field: not a MetaImage header");
  long long ndims = 0;
  if (!parse_int64(*h.get({"ndims"}), ndims) || ndims < 1)
    throw Error(path, "bad NDims '" + *h.get({"ndims"}) + "'");
  if (ndims != 3)
    throw Error(path, "NDims is " + std::to_string(ndims) + "; only 3D images are supported");

  if (!h.get({"dimsize"})) throw Error(path, "no DimSize field");
  Eigen::Vector3i dims;
  {
    const std::vector<std::string> words = split_words(*h.get({"dimsize"}));
    bool ok = words.size() == 3;
    for (std::size_t a = 0; ok && a < 3; ++a) {
      long long d;
      ok = parse_int64(words[a], d) && d > 0 && d <= (1 << 30);
      if (ok) dims[static_cast<int>(a)] = static_cast<int>(d);
    }
    if (!ok)
      throw Error(path, "bad DimSize '" + h.get({"dimsize"})->substr(0, 80) +
                            "' (expected 3 positive integers)");
  }
  const std::size_t nvox = checked_voxel_count(path, dims, "DimSize");

  Eigen::Vector3d spacing(1, 1, 1), origin(0, 0, 0);
  Eigen::Matrix3d direction = Eigen::Matrix3d::Identity();
  if (h.get({"elementspacing"})) {
    auto s = numbers(path, h, "elementspacing", 3);
    spacing = Eigen::Vector3d(s[0], s[1], s[2]);
  } else if (h.get({"elementsize"})) {
    auto s = numbers(path, h, "elementsize", 3);
    spacing = Eigen::Vector3d(s[0], s[1], s[2]);
  }
  for (const char* key : {"offset", "origin", "position"})
    if (h.fields.count(key)) {
      auto o = numbers(path, h, key, 3);
      origin = Eigen::Vector3d(o[0], o[1], o[2]);
      break;
    }
  for (const char* key : {"transformmatrix", "orientation", "rotation"})
    if (h.fields.count(key)) {
      auto m = numbers(path, h, key, 9);
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) direction(r, c) = m[static_cast<std::size_t>(3 * c + r)];
      break;
    }

  if (const std::string* ch = h.get({"elementnumberofchannels"})) {
    long long n;
    if (!parse_int64(*ch, n) || n != 1)
      throw Error(path, "ElementNumberOfChannels is '" + *ch + "'; only 1 channel is supported");
  }
  const std::string* type_text = h.get({"elementtype"});
  if (!type_text) throw Error(path, "no ElementType field");
  Sample sample;
  if (!sample_from_element_type(*type_text, sample))
    throw Error(path, "unsupported ElementType '" + *type_text +
                          "' (supported: MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, "
                          "MET_INT, MET_FLOAT, MET_DOUBLE and the 64-bit integers)");
  const bool binary = truth(path, h, "binarydata", false);
  const bool msb = h.fields.count("binarydatabyteordermsb")
                       ? truth(path, h, "binarydatabyteordermsb", false)
                       : truth(path, h, "elementbyteordermsb", false);
  const bool compressed = truth(path, h, "compresseddata", false);
  const bool swap = msb == host_is_little_endian();

  // Where the data bytes are.
  const std::string data_name = h.fields.at("elementdatafile");
  std::string external;  // holds a separate data file's bytes
  const std::string* source = &bytes;
  std::string data_path = path;
  std::size_t begin = h.data_offset;
  if (data_name.empty()) throw Error(path, "ElementDataFile is empty");
  if (to_lower(data_name) != "local") {
    const std::string first = split_words(data_name).empty() ? "" : split_words(data_name)[0];
    if (to_lower(first) == "list" || data_name.find('%') != std::string::npos)
      throw Error(path, "ElementDataFile '" + data_name +
                            "': file lists and patterns are not supported, only LOCAL or one "
                            "data file");
    data_path = (fs::path(path).parent_path() / data_name).string();
    std::error_code ec;
    if (!fs::exists(data_path, ec))
      throw Error(path, "the data file '" + data_name + "' (ElementDataFile) does not exist");
    external = read_binary_file(data_path);
    source = &external;
    begin = 0;
    if (const std::string* hs = h.get({"headersize"})) {
      long long skip;
      if (!parse_int64(*hs, skip) || skip < -1)
        throw Error(path, "bad HeaderSize '" + *hs + "'");
      const std::size_t need = nvox * sample_size(sample);
      if (skip == -1 && binary && !compressed)
        begin = external.size() >= need ? external.size() - need : 0;
      else if (skip > 0)
        begin = static_cast<std::size_t>(skip);
    }
  }
  if (begin > source->size()) begin = source->size();
  const unsigned char* data = reinterpret_cast<const unsigned char*>(source->data()) + begin;
  std::size_t available = source->size() - begin;

  Volume v;
  v.dims = dims;
  const std::size_t nbytes = nvox * sample_size(sample);
  if (!binary) {
    parse_ascii_samples(data_path, reinterpret_cast<const char*>(data),
                        reinterpret_cast<const char*>(data) + available, nvox, v.data);
  } else if (compressed) {
    if (const std::string* cs = h.get({"compresseddatasize"})) {
      long long n;
      if (parse_int64(*cs, n) && n > 0 && static_cast<std::size_t>(n) < available)
        available = static_cast<std::size_t>(n);
    }
    if (nbytes > max_inflated_size(available))
      throw Error(data_path, "truncated: DimSize needs " + std::to_string(nbytes) +
                                 " bytes, more than " + std::to_string(available) +
                                 " compressed bytes can hold");
    const std::string raw =
        inflate_exact(data_path, "compressed voxel data", data, available, nbytes);
    decode_samples(reinterpret_cast<const unsigned char*>(raw.data()), nvox, sample, swap, v.data);
  } else {
    if (available < nbytes)
      throw Error(data_path, "truncated voxel data: " + std::to_string(available) +
                                 " bytes, DimSize and ElementType need " + std::to_string(nbytes));
    decode_samples(data, nvox, sample, swap, v.data);
  }
  v.kind = kind_for(sample);

  Eigen::Matrix4d lps = Eigen::Matrix4d::Identity();
  lps.topLeftCorner<3, 3>() = direction * spacing.asDiagonal();
  lps.topRightCorner<3, 1>() = origin;
  v.set_index_to_world(flip_xy(lps), path + " (TransformMatrix/ElementSpacing)");
  return v;
}

void write_metaimage(const std::string& path, const Volume& volume) {
  const Sample sample = storage_sample(path, volume);
  const bool detached = extension(path) == ".mhd";
  const Eigen::Matrix4d lps = flip_xy(volume.index_to_world());
  Eigen::Matrix3d direction = lps.topLeftCorner<3, 3>();
  for (int c = 0; c < 3; ++c) direction.col(c) /= volume.spacing[c];
  const Eigen::Vector3d origin = lps.topRightCorner<3, 1>();

  auto triple = [](const Eigen::Vector3d& x) {
    return format_double(x[0]) + " " + format_double(x[1]) + " " + format_double(x[2]);
  };
  std::string header;
  header += "ObjectType = Image\nNDims = 3\nBinaryData = True\n";
  header += std::string("BinaryDataByteOrderMSB = ") +
            (host_is_little_endian() ? "False" : "True") + "\n";
  header += "CompressedData = False\n";
  header += "TransformMatrix = " + triple(direction.col(0)) + " " + triple(direction.col(1)) +
            " " + triple(direction.col(2)) + "\n";
  header += "Offset = " + triple(origin) + "\n";
  header += "CenterOfRotation = 0 0 0\n";
  header += "ElementSpacing = " + triple(volume.spacing) + "\n";
  header += "DimSize = " + std::to_string(volume.dims.x()) + " " +
            std::to_string(volume.dims.y()) + " " + std::to_string(volume.dims.z()) + "\n";
  header += std::string("ElementType = ") + element_type(sample) + "\n";

  const std::string data = encode_samples(volume, sample);
  if (!detached) {
    header += "ElementDataFile = LOCAL\n";
    StagedFile out(path);
    write_bytes(out.temp(), header + data, path);
    out.commit();
    return;
  }
  const fs::path p(path);
  const std::string raw_name = p.stem().string() + ".raw";
  const std::string raw_path = (p.parent_path() / raw_name).string();
  header += "ElementDataFile = " + raw_name + "\n";
  StagedFile raw_out(raw_path);
  StagedFile header_out(path);
  write_bytes(raw_out.temp(), data, raw_path);
  write_bytes(header_out.temp(), header, path);
  raw_out.commit();  // data first: a header never points at a missing data file
  header_out.commit();
}

}  // namespace hand::io::detail
