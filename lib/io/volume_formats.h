#pragma once
// Private to lib/io: the per-format volume readers and writers behind read_volume /
// write_volume, and the small helpers they share (sample types, byte decoding, inflating,
// header number parsing). No third-party headers here.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "hand/io/volume.h"
#include "hand/io/volume_io.h"

namespace hand::io::detail {

// ---- per-format entry points (one .cpp each) ----
Volume read_nifti(const std::string& path);
void write_nifti(const std::string& path, const Volume& volume);
Volume read_metaimage(const std::string& path);
void write_metaimage(const std::string& path, const Volume& volume);
Volume read_vti(const std::string& path);
void write_vti(const std::string& path, const Volume& volume);
Volume read_nrrd(const std::string& path);
/// A NRRD file's volumes (one, or a 4D file's list along its first axis) and its key/value
/// pairs ("key:=value" lines).
struct NrrdLayers {
  std::vector<Volume> layers;
  std::map<std::string, std::string> key_values;
};
/// Throws hand::Error before reading the data when the file holds more than `max_layers`.
NrrdLayers read_nrrd_layers(const std::string& path, int max_layers = 256);
/// The key/value pairs of a NRRD header ("key:=value" lines), without reading its data.
std::map<std::string, std::string> read_nrrd_key_values(const std::string& path);
void write_nrrd(const std::string& path, const Volume& volume);
Volume read_stack(const std::string& path, const VolumeReadOptions& options);

// ---- sample types ----
enum class Sample { U8, I8, U16, I16, U32, I32, U64, I64, F32, F64 };
std::size_t sample_size(Sample s);
bool sample_is_integer(Sample s);
const char* sample_name(Sample s);

/// True on little-endian hosts (every platform we build on, but checked, not assumed).
bool host_is_little_endian();

/// Largest voxel count any reader accepts, so that a corrupt header cannot ask for a huge
/// allocation: 2^31 voxels (8 GiB as floats).
constexpr std::size_t kMaxVoxels = std::size_t(1) << 31;
/// zlib/gzip cannot expand data more than about 1032:1, so a compressed payload of C bytes
/// holds at most this many bytes; used to reject headers that claim more than the file has.
std::size_t max_inflated_size(std::size_t compressed_bytes);

/// Checks dims are positive and the product is at most kMaxVoxels; returns the product.
/// Throws hand::Error(path, "<field> ...").
std::size_t checked_voxel_count(const std::string& path, const Eigen::Vector3i& dims,
                                const std::string& field);

/// Decodes `n` samples of type `s` starting at `bytes` (byte-swapped when `swap`) into
/// `out` (resized to n).
void decode_samples(const unsigned char* bytes, std::size_t n, Sample s, bool swap,
                    std::vector<float>& out);
/// The same into out[0..n) (e.g. a part of a volume being streamed in).
void decode_samples(const unsigned char* bytes, std::size_t n, Sample s, bool swap, float* out);

/// The on-disk type write_volume uses: float32 for intensities; for labels uint8 when all
/// labels are in [0, 255], else int16 when they fit, else int32. Throws hand::Error(path,...)
/// when a label is not an integer or does not fit in int32.
Sample storage_sample(const std::string& path, const Volume& volume);
/// Volume voxels encoded as `s` in host byte order.
std::string encode_samples(const Volume& volume, Sample s);

/// Throws hand::Error(path, ...) unless the volume can be written: positive dims, data of
/// the right size, positive finite spacing, finite origin and a non-singular direction.
void check_writable(const std::string& path, const Volume& volume);

/// Inflates a zlib or gzip stream (auto-detected, concatenated gzip members allowed) and
/// returns exactly `expected` bytes; throws hand::Error(path, what + ...) when the stream is
/// corrupt or holds fewer bytes.
std::string inflate_exact(const std::string& path, const std::string& what,
                          const unsigned char* data, std::size_t size, std::size_t expected);
/// zlib-format (RFC 1950) compression of `data`, or gzip format (RFC 1952) when `gzip`.
std::string deflate_zlib(const std::string& path, const std::string& data, bool gzip = false);

/// Parses `count` whitespace- (or comma-) separated numbers of an ASCII data section into
/// `out`; throws hand::Error(path, ...) when fewer are present or a token is not a number.
void parse_ascii_samples(const std::string& path, const char* begin, const char* end,
                         std::size_t count, std::vector<float>& out);

/// Strict number parsing for header fields: the whole token must be a finite number.
bool parse_double(const std::string& token, double& value);
bool parse_int64(const std::string& token, long long& value);
/// Splits on whitespace.
std::vector<std::string> split_words(const std::string& text);
std::string trim(const std::string& text);
std::string to_lower(std::string text);
/// Shortest decimal text that reads back to the same double.
std::string format_double(double v);

/// Whole file as bytes, after require_readable_file.
std::string read_binary_file(const std::string& path);

/// Marks integer-typed data as labels, floating data as intensities.
inline VoxelKind kind_for(Sample s) {
  return sample_is_integer(s) ? VoxelKind::Label : VoxelKind::Intensity;
}

}  // namespace hand::io::detail
