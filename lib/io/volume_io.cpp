// read_volume / write_volume: dispatch by extension, plus the helpers the format files share.
#include "hand/io/volume_io.h"

#include <zlib.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "volume_formats.h"

namespace fs = std::filesystem;

namespace hand::io {

namespace {
const char* const kReadable = ".nii, .nii.gz, .mha, .mhd, .vti, .nrrd, .nhdr, .tif, .tiff, .png";
}

Volume read_volume(const std::string& path, const VolumeReadOptions& options) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return detail::read_stack(path, options);
  const std::string ext = extension(path);
  if (ext == ".nii" || ext == ".nii.gz") return detail::read_nifti(path);
  if (ext == ".mha" || ext == ".mhd") return detail::read_metaimage(path);
  if (ext == ".vti") return detail::read_vti(path);
  if (ext == ".nrrd" || ext == ".nhdr") return detail::read_nrrd(path);
  if (ext == ".tif" || ext == ".tiff" || ext == ".png") return detail::read_stack(path, options);
  throw Error(path, "unknown volume format '" + ext + "' (expected " + kReadable +
                        " or a folder of slices)");
}

void write_volume(const std::string& path, const Volume& volume) {
  const std::string ext = extension(path);
  if (ext != ".nii" && ext != ".nii.gz" && ext != ".mha" && ext != ".mhd" && ext != ".vti" && ext != ".nrrd")
    throw Error(path, "cannot write volumes as '" + ext +
                          "' (expected .nii, .nii.gz, .mha, .mhd, .vti or .nrrd)");
  detail::check_writable(path, volume);
  if (ext == ".nii" || ext == ".nii.gz") return detail::write_nifti(path, volume);
  if (ext == ".mha" || ext == ".mhd") return detail::write_metaimage(path, volume);
  if (ext == ".nrrd") return detail::write_nrrd(path, volume);
  return detail::write_vti(path, volume);
}

bool is_volume_path(const std::string& path) {
  const std::string ext = extension(path);
  for (const char* e : {".nii", ".nii.gz", ".mha", ".mhd", ".vti", ".nrrd", ".nhdr", ".tif",
                        ".tiff", ".png"})
    if (ext == e) return true;
  return false;
}

namespace detail {

std::size_t sample_size(Sample s) {
  switch (s) {
    case Sample::U8:
    case Sample::I8: return 1;
    case Sample::U16:
    case Sample::I16: return 2;
    case Sample::U32:
    case Sample::I32:
    case Sample::F32: return 4;
    case Sample::U64:
    case Sample::I64:
    case Sample::F64: return 8;
  }
  return 1;
}

bool sample_is_integer(Sample s) { return s != Sample::F32 && s != Sample::F64; }

const char* sample_name(Sample s) {
  switch (s) {
    case Sample::U8: return "uint8";
    case Sample::I8: return "int8";
    case Sample::U16: return "uint16";
    case Sample::I16: return "int16";
    case Sample::U32: return "uint32";
    case Sample::I32: return "int32";
    case Sample::U64: return "uint64";
    case Sample::I64: return "int64";
    case Sample::F32: return "float32";
    case Sample::F64: return "float64";
  }
  return "?";
}

bool host_is_little_endian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

std::size_t max_inflated_size(std::size_t compressed_bytes) {
  constexpr std::size_t kRatio = 1032;
  if (compressed_bytes > std::numeric_limits<std::size_t>::max() / kRatio - 4096)
    return std::numeric_limits<std::size_t>::max();
  return compressed_bytes * kRatio + 4096;
}

std::size_t checked_voxel_count(const std::string& path, const Eigen::Vector3i& dims,
                                const std::string& field) {
  for (int a = 0; a < 3; ++a)
    if (dims[a] <= 0)
      throw Error(path, field + ": size " + std::to_string(dims[a]) + " of axis " +
                            std::to_string(a) + " is not positive");
  const std::size_t n = static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) *
                        static_cast<std::size_t>(dims[2]);
  if (n > kMaxVoxels)
    throw Error(path, field + ": " + std::to_string(dims[0]) + " x " + std::to_string(dims[1]) +
                          " x " + std::to_string(dims[2]) +
                          " voxels is more than the 2^31 supported");
  return n;
}

namespace {
template <typename T>
void decode_as(const unsigned char* bytes, std::size_t n, bool swap, float* out) {
  unsigned char tmp[sizeof(T)];
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char* p = bytes + i * sizeof(T);
    if (swap) {
      for (std::size_t b = 0; b < sizeof(T); ++b) tmp[b] = p[sizeof(T) - 1 - b];
      p = tmp;
    }
    T v;
    std::memcpy(&v, p, sizeof(T));
    out[i] = static_cast<float>(v);
  }
}

template <typename T>
void encode_as(const std::vector<float>& data, std::string& out) {
  out.resize(data.size() * sizeof(T));
  char* p = out.data();
  for (std::size_t i = 0; i < data.size(); ++i) {
    T v;
    if constexpr (std::is_integral_v<T>)
      v = static_cast<T>(std::lround(data[i]));
    else
      v = static_cast<T>(data[i]);
    std::memcpy(p + i * sizeof(T), &v, sizeof(T));
  }
}
}  // namespace

void decode_samples(const unsigned char* bytes, std::size_t n, Sample s, bool swap,
                    std::vector<float>& out) {
  out.resize(n);
  decode_samples(bytes, n, s, swap, out.data());
}

void decode_samples(const unsigned char* bytes, std::size_t n, Sample s, bool swap, float* o) {
  switch (s) {
    case Sample::U8: return decode_as<std::uint8_t>(bytes, n, false, o);
    case Sample::I8: return decode_as<std::int8_t>(bytes, n, false, o);
    case Sample::U16: return decode_as<std::uint16_t>(bytes, n, swap, o);
    case Sample::I16: return decode_as<std::int16_t>(bytes, n, swap, o);
    case Sample::U32: return decode_as<std::uint32_t>(bytes, n, swap, o);
    case Sample::I32: return decode_as<std::int32_t>(bytes, n, swap, o);
    case Sample::U64: return decode_as<std::uint64_t>(bytes, n, swap, o);
    case Sample::I64: return decode_as<std::int64_t>(bytes, n, swap, o);
    case Sample::F32: return decode_as<float>(bytes, n, swap, o);
    case Sample::F64: return decode_as<double>(bytes, n, swap, o);
  }
}

Sample storage_sample(const std::string& path, const Volume& volume) {
  if (volume.kind == VoxelKind::Intensity) return Sample::F32;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (std::size_t i = 0; i < volume.data.size(); ++i) {
    const float v = volume.data[i];
    if (!std::isfinite(v) || v != std::round(v))
      throw Error(path, "label map has a non-integer value " + std::to_string(v) + " at voxel " +
                            std::to_string(i));
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  if (lo >= 0 && hi <= 255) return Sample::U8;
  if (lo >= -32768 && hi <= 32767) return Sample::I16;
  if (lo >= -2147483648.0f && hi < 2147483648.0f) return Sample::I32;
  throw Error(path, "label values do not fit in int32");
}

std::string encode_samples(const Volume& volume, Sample s) {
  std::string out;
  switch (s) {
    case Sample::U8: encode_as<std::uint8_t>(volume.data, out); break;
    case Sample::I8: encode_as<std::int8_t>(volume.data, out); break;
    case Sample::U16: encode_as<std::uint16_t>(volume.data, out); break;
    case Sample::I16: encode_as<std::int16_t>(volume.data, out); break;
    case Sample::U32: encode_as<std::uint32_t>(volume.data, out); break;
    case Sample::I32: encode_as<std::int32_t>(volume.data, out); break;
    case Sample::U64: encode_as<std::uint64_t>(volume.data, out); break;
    case Sample::I64: encode_as<std::int64_t>(volume.data, out); break;
    case Sample::F32: encode_as<float>(volume.data, out); break;
    case Sample::F64: encode_as<double>(volume.data, out); break;
  }
  return out;
}

void check_writable(const std::string& path, const Volume& v) {
  if ((v.dims.array() <= 0).any())
    throw Error(path, "cannot write an empty volume (dims " + std::to_string(v.dims.x()) + " x " +
                          std::to_string(v.dims.y()) + " x " + std::to_string(v.dims.z()) + ")");
  if (v.data.size() != v.size())
    throw Error(path, "cannot write: volume holds " + std::to_string(v.data.size()) +
                          " voxels but its dims need " + std::to_string(v.size()));
  if (!v.spacing.allFinite() || (v.spacing.array() <= 0).any())
    throw Error(path, "cannot write: spacing must be positive and finite");
  if (!v.origin.allFinite()) throw Error(path, "cannot write: origin is not finite");
  if (!v.direction.allFinite() || std::abs(v.direction.determinant()) < 1e-12)
    throw Error(path, "cannot write: direction matrix is singular or not finite");
}

std::string inflate_exact(const std::string& path, const std::string& what,
                          const unsigned char* data, std::size_t size, std::size_t expected) {
  std::string out(expected, '\0');
  z_stream zs;
  std::memset(&zs, 0, sizeof(zs));
  if (inflateInit2(&zs, 15 + 32) != Z_OK) throw Error(path, what + ": cannot start zlib");
  std::size_t in_pos = 0, out_pos = 0;
  constexpr std::size_t kChunk = std::size_t(1) << 30;  // z_stream counts are 32-bit
  int rc = Z_OK;
  while (out_pos < expected) {
    if (zs.avail_in == 0) {
      if (in_pos >= size) break;
      const std::size_t n = std::min(kChunk, size - in_pos);
      zs.next_in = const_cast<unsigned char*>(data + in_pos);
      zs.avail_in = static_cast<uInt>(n);
      in_pos += n;
    }
    const std::size_t n_out = std::min(kChunk, expected - out_pos);
    zs.next_out = reinterpret_cast<unsigned char*>(out.data() + out_pos);
    zs.avail_out = static_cast<uInt>(n_out);
    rc = inflate(&zs, Z_NO_FLUSH);
    out_pos += n_out - zs.avail_out;
    if (rc == Z_STREAM_END) {
      // Concatenated gzip members are one stream to gunzip; keep going if more follows.
      if (out_pos < expected && (zs.avail_in > 0 || in_pos < size)) {
        if (inflateReset(&zs) != Z_OK) break;
        continue;
      }
      break;
    }
    if (rc != Z_OK && rc != Z_BUF_ERROR) break;
    if (rc == Z_BUF_ERROR && zs.avail_in == 0 && in_pos >= size) break;
  }
  const std::string msg = zs.msg ? zs.msg : "";
  inflateEnd(&zs);
  if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR)
    throw Error(path, what + ": corrupt compressed data" + (msg.empty() ? "" : " (" + msg + ")"));
  if (out_pos < expected)
    throw Error(path, what + ": truncated: decompressed " + std::to_string(out_pos) +
                          " bytes, expected " + std::to_string(expected));
  return out;
}

std::string deflate_zlib(const std::string& path, const std::string& data, bool gzip) {
  z_stream zs;
  std::memset(&zs, 0, sizeof(zs));
  // windowBits 15, +16 for a gzip header and trailer instead of zlib's.
  if (deflateInit2(&zs, Z_DEFAULT_COMPRESSION, Z_DEFLATED, gzip ? 15 + 16 : 15, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    throw Error(path, "cannot start zlib");
  std::string out;
  constexpr std::size_t kChunk = std::size_t(1) << 30;
  std::size_t in_pos = 0;
  std::vector<unsigned char> buf(1 << 20);
  int rc = Z_OK;
  do {
    if (zs.avail_in == 0 && in_pos < data.size()) {
      const std::size_t n = std::min(kChunk, data.size() - in_pos);
      zs.next_in = reinterpret_cast<unsigned char*>(const_cast<char*>(data.data() + in_pos));
      zs.avail_in = static_cast<uInt>(n);
      in_pos += n;
    }
    const int flush = (in_pos >= data.size()) ? Z_FINISH : Z_NO_FLUSH;
    zs.next_out = buf.data();
    zs.avail_out = static_cast<uInt>(buf.size());
    rc = deflate(&zs, flush);
    if (rc == Z_STREAM_ERROR) break;
    out.append(reinterpret_cast<char*>(buf.data()), buf.size() - zs.avail_out);
  } while (rc != Z_STREAM_END);
  deflateEnd(&zs);
  if (rc != Z_STREAM_END) throw Error(path, "compression failed");
  return out;
}

void parse_ascii_samples(const std::string& path, const char* begin, const char* end,
                         std::size_t count, std::vector<float>& out) {
  // Every value takes at least one character and one separator: reject before allocating.
  const std::size_t size = static_cast<std::size_t>(end - begin);
  if (count > 0 && size < 2 * count - 1)
    throw Error(path, "truncated: ASCII data of " + std::to_string(size) +
                          " characters cannot hold the " + std::to_string(count) +
                          " values needed");
  out.resize(count);
  const char* p = begin;
  std::string token;
  for (std::size_t i = 0; i < count; ++i) {
    while (p < end && (std::isspace(static_cast<unsigned char>(*p)) || *p == ',')) ++p;
    if (p >= end)
      throw Error(path, "ASCII data holds only " + std::to_string(i) + " values, expected " +
                            std::to_string(count));
    const char* q = p;
    while (q < end && !std::isspace(static_cast<unsigned char>(*q)) && *q != ',') ++q;
    token.assign(p, q);
    char* stop = nullptr;
    errno = 0;
    const double v = std::strtod(token.c_str(), &stop);
    if (stop == token.c_str() || *stop != '\0')
      throw Error(path, "ASCII data value " + std::to_string(i) + " '" + token.substr(0, 40) +
                            "' is not a number");
    out[i] = static_cast<float>(v);
    p = q;
  }
}

bool parse_double(const std::string& token, double& value) {
  if (token.empty()) return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtod(token.c_str(), &end);
  return end != token.c_str() && *end == '\0' && std::isfinite(value);
}

bool parse_int64(const std::string& token, long long& value) {
  if (token.empty()) return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtoll(token.c_str(), &end, 10);
  return end != token.c_str() && *end == '\0' && errno != ERANGE;
}

std::vector<std::string> split_words(const std::string& text) {
  std::vector<std::string> words;
  std::istringstream s(text);
  std::string w;
  while (s >> w) words.push_back(w);
  return words;
}

std::string trim(const std::string& text) {
  std::size_t b = 0, e = text.size();
  while (b < e && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(text[e - 1]))) --e;
  return text.substr(b, e - b);
}

std::string to_lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

std::string format_double(double v) {
  if (v == 0) return "0";  // also -0
  char buf[40];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

std::string read_binary_file(const std::string& path) {
  require_readable_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path, "cannot open for reading");
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) throw Error(path, "cannot read: " + ec.message());
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::size_t>(in.gcount()) != bytes.size()) throw Error(path, "read error");
  return bytes;
}

}  // namespace detail
}  // namespace hand::io
