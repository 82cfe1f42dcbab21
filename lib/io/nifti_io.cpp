// NIfTI-1 single-file volumes (.nii, .nii.gz) through the reference nifti1_io library.
//
// Reading: our own checks of the raw 348-byte header come first (magic, header size, dims,
// datatype, data size against the file size), because nifti1_io accepts a wrong magic as
// ANALYZE 7.5, trusts dims when it allocates, and reports most problems only on stderr.
// Then nifti_image_read decodes the header (qto_xyz from the quaternion, sto_xyz from srow).
// The voxels are read here with zlib rather than by nifti_image_load, because on a short
// read (a truncated .nii.gz) nifti_read_buffer fills the missing bytes with zeros and reports
// success, which would be a silently wrong volume.
//
// Writing: the header is filled here and the quaternion comes from nifti_mat44_to_quatern,
// but the bytes are written with zlib directly, because nifti_image_write returns void and
// would hide a failed or short write (disk full) behind a file that looks finished.
#include <nifti1_io.h>
#include <zlib.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "volume_formats.h"

namespace fs = std::filesystem;

namespace hand::io::detail {
namespace {

constexpr int kHeaderSize = 348;

bool sample_from_datatype(int datatype, Sample& s) {
  switch (datatype) {
    case NIFTI_TYPE_UINT8: s = Sample::U8; return true;
    case NIFTI_TYPE_INT8: s = Sample::I8; return true;
    case NIFTI_TYPE_UINT16: s = Sample::U16; return true;
    case NIFTI_TYPE_INT16: s = Sample::I16; return true;
    case NIFTI_TYPE_UINT32: s = Sample::U32; return true;
    case NIFTI_TYPE_INT32: s = Sample::I32; return true;
    case NIFTI_TYPE_UINT64: s = Sample::U64; return true;
    case NIFTI_TYPE_INT64: s = Sample::I64; return true;
    case NIFTI_TYPE_FLOAT32: s = Sample::F32; return true;
    case NIFTI_TYPE_FLOAT64: s = Sample::F64; return true;
    default: return false;
  }
}

int datatype_from_sample(Sample s) {
  switch (s) {
    case Sample::U8: return NIFTI_TYPE_UINT8;
    case Sample::I8: return NIFTI_TYPE_INT8;
    case Sample::U16: return NIFTI_TYPE_UINT16;
    case Sample::I16: return NIFTI_TYPE_INT16;
    case Sample::U32: return NIFTI_TYPE_UINT32;
    case Sample::I32: return NIFTI_TYPE_INT32;
    case Sample::U64: return NIFTI_TYPE_UINT64;
    case Sample::I64: return NIFTI_TYPE_INT64;
    case Sample::F32: return NIFTI_TYPE_FLOAT32;
    case Sample::F64: return NIFTI_TYPE_FLOAT64;
  }
  return NIFTI_TYPE_FLOAT32;
}

std::uint32_t bswap32(std::uint32_t v) {
  return (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
}

struct GzCloser {
  void operator()(gzFile_s* f) const {
    if (f) gzclose(f);
  }
};
using GzPtr = std::unique_ptr<gzFile_s, GzCloser>;

struct NimFree {
  void operator()(nifti_image* nim) const {
    if (nim) nifti_image_free(nim);
  }
};

Eigen::Matrix4d to_eigen(const mat44& m) {
  Eigen::Matrix4d A;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) A(r, c) = m.m[r][c];
  return A;
}

/// Reads and checks the raw header; returns it in host byte order.
nifti_1_header checked_header(const std::string& path, bool gz, std::size_t file_size,
                              Eigen::Vector3i& dims, Sample& sample, bool& swapped) {
  {
    unsigned char magic[2] = {0, 0};
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) throw Error(path, "cannot open for reading");
    const std::size_t got = std::fread(magic, 1, 2, f);
    std::fclose(f);
    const bool is_gzip = got == 2 && magic[0] == 0x1f && magic[1] == 0x8b;
    if (gz && !is_gzip) throw Error(path, "not gzip-compressed, but the name ends in .nii.gz");
    if (!gz && is_gzip)
      throw Error(path, "is gzip-compressed but named .nii (rename it to .nii.gz)");
  }
  GzPtr in(gzopen(path.c_str(), "rb"));
  if (!in) throw Error(path, "cannot open for reading");
  unsigned char raw[kHeaderSize];
  const int got = gzread(in.get(), raw, kHeaderSize);
  if (got < 0) throw Error(path, "corrupt gzip data in the NIfTI header");
  if (got < kHeaderSize)
    throw Error(path, "not a NIfTI-1 file: only " + std::to_string(got) +
                          " bytes, shorter than the 348-byte header");
  nifti_1_header h;
  static_assert(sizeof(nifti_1_header) == kHeaderSize, "nifti_1_header must be 348 bytes");
  std::memcpy(&h, raw, kHeaderSize);

  std::uint32_t size_field;
  std::memcpy(&size_field, raw, 4);
  swapped = false;
  if (size_field == 348) {
  } else if (bswap32(size_field) == 348) {
    swapped = true;
  } else if (size_field == 540 || bswap32(size_field) == 540) {
    throw Error(path, "is a NIfTI-2 file; only NIfTI-1 is supported");
  } else {
    throw Error(path, "not a NIfTI-1 file (header size field is " + std::to_string(size_field) +
                          ", expected 348)");
  }
  if (swapped) swap_nifti_header(&h, 1);
  if (std::memcmp(h.magic, "n+1\0", 4) != 0) {
    if (std::memcmp(h.magic, "ni1\0", 4) == 0)
      throw Error(path, "is the header of a two-file NIfTI pair (.hdr/.img); expected a "
                        "single-file .nii");
    throw Error(path, "not a NIfTI-1 file (wrong magic, expected \"n+1\")");
  }

  const int ndim = h.dim[0];
  if (ndim < 1 || ndim > 7)
    throw Error(path, "bad header field dim[0] = " + std::to_string(ndim) + " (expected 1..7)");
  for (int a = 0; a < 3; ++a) dims[a] = (a + 1 <= ndim) ? h.dim[a + 1] : 1;
  for (int a = 0; a < 3; ++a)
    if (dims[a] <= 0)
      throw Error(path, "bad header field dim[" + std::to_string(a + 1) +
                            "] = " + std::to_string(dims[a]) + " (must be positive)");
  for (int a = 4; a <= ndim; ++a)
    if (h.dim[a] != 1)
      throw Error(path, "is " + std::to_string(ndim) + "-dimensional with dim[" +
                            std::to_string(a) + "] = " + std::to_string(h.dim[a]) +
                            "; only 3D volumes are supported");
  const std::size_t nvox = checked_voxel_count(path, dims, "dim");

  if (!sample_from_datatype(h.datatype, sample)) {
    const char* name = nifti_datatype_to_string(h.datatype);
    throw Error(path, "unsupported datatype " + std::to_string(h.datatype) + " (" +
                          (name ? name : "unknown") +
                          "); supported: uint8, int8, (u)int16, (u)int32, (u)int64, float32, "
                          "float64");
  }
  if (!std::isfinite(h.vox_offset) || h.vox_offset < kHeaderSize ||
      h.vox_offset > 1e12 || h.vox_offset != std::floor(h.vox_offset))
    throw Error(path, "bad header field vox_offset = " + std::to_string(h.vox_offset));
  const std::size_t offset = static_cast<std::size_t>(h.vox_offset);
  const std::size_t need = offset + nvox * sample_size(sample);
  if (!gz && file_size < need)
    throw Error(path, "truncated: the header needs " + std::to_string(need) +
                          " bytes (voxel data from offset " + std::to_string(offset) +
                          "), the file has " + std::to_string(file_size));
  if (gz && need > max_inflated_size(file_size))
    throw Error(path, "truncated: the header needs " + std::to_string(need) +
                          " bytes of data, more than " + std::to_string(file_size) +
                          " compressed bytes can hold");
  return h;
}

/// The `nvox` samples (type `sample`) at `offset` of the (possibly gzip-compressed) file,
/// decoded into `out` as they are inflated, a few MB at a time (no second copy of the
/// volume); throws when short.
void read_voxels(const std::string& path, std::size_t offset, std::size_t nvox, Sample sample,
                 bool swapped, std::vector<float>& out) {
  GzPtr in(gzopen(path.c_str(), "rb"));
  if (!in) throw Error(path, "cannot open for reading");
  gzbuffer(in.get(), 1 << 18);
  auto read = [&](unsigned char* dst, std::size_t n) -> std::size_t {
    std::size_t done = 0;
    constexpr std::size_t kChunk = std::size_t(1) << 30;
    while (done < n) {
      const unsigned len = static_cast<unsigned>(std::min(n - done, kChunk));
      const int got = gzread(in.get(), dst + done, len);
      if (got < 0) {
        int code = 0;
        const char* msg = gzerror(in.get(), &code);
        throw Error(path, std::string("corrupt compressed data") +
                              (msg ? std::string(" (") + msg + ")" : ""));
      }
      done += static_cast<std::size_t>(got);
      if (got == 0 || static_cast<unsigned>(got) < len) break;
    }
    return done;
  };
  std::vector<unsigned char> buf(1 << 16);
  for (std::size_t left = offset; left > 0;) {  // header and extensions
    const std::size_t n = std::min(left, buf.size());
    if (read(buf.data(), n) < n) throw Error(path, "truncated before the voxel data");
    left -= n;
  }
  const std::size_t size = sample_size(sample), nbytes = nvox * size;
  out.resize(nvox);
  if (sample == Sample::F32 && !swapped) {  // native floats: inflate straight into the volume
    const std::size_t got = read(reinterpret_cast<unsigned char*>(out.data()), nbytes);
    if (got < nbytes)
      throw Error(path, "truncated voxel data: " + std::to_string(got) + " of " + std::to_string(nbytes) + " bytes");
    return;
  }
  constexpr std::size_t kSamplesPerChunk = std::size_t(1) << 20;
  buf.resize(kSamplesPerChunk * size);
  for (std::size_t done = 0; done < nvox;) {
    const std::size_t n = std::min(kSamplesPerChunk, nvox - done);
    const std::size_t got = read(buf.data(), n * size);
    if (got < n * size)
      throw Error(path, "truncated voxel data: " + std::to_string(done * size + got) + " of " +
                            std::to_string(nbytes) + " bytes");
    decode_samples(buf.data(), n, sample, swapped, out.data() + done);
    done += n;
  }
}

bool write_all(gzFile f, const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  constexpr std::size_t kChunk = std::size_t(1) << 30;
  while (n > 0) {
    const unsigned len = static_cast<unsigned>(std::min(n, kChunk));
    if (gzwrite(f, p, len) != static_cast<int>(len)) return false;
    p += len;
    n -= len;
  }
  return true;
}

}  // namespace

Volume read_nifti(const std::string& path) {
  nifti_set_debug_level(0);
  require_readable_file(path);
  std::error_code ec;
  const std::size_t file_size = static_cast<std::size_t>(fs::file_size(path, ec));
  const bool gz = extension(path) == ".nii.gz";
  Eigen::Vector3i dims;
  Sample sample;
  bool swapped = false;
  const nifti_1_header h = checked_header(path, gz, file_size, dims, sample, swapped);
  const std::size_t nvox = static_cast<std::size_t>(dims.prod());

  std::unique_ptr<nifti_image, NimFree> nim(nifti_image_read(path.c_str(), 0));
  if (!nim) throw Error(path, "the NIfTI library rejected the header");
  if (nim->nvox != nvox || static_cast<std::size_t>(nim->nbyper) != sample_size(sample))
    throw Error(path, "the NIfTI library disagrees about the data size (corrupt header?)");

  Volume v;
  v.dims = dims;
  read_voxels(path, static_cast<std::size_t>(h.vox_offset), nvox, sample, swapped, v.data);

  // Scaling as the standard says: y = scl_slope * x + scl_inter unless the slope is 0.
  const double slope = std::isfinite(h.scl_slope) ? h.scl_slope : 0.0;
  const double inter = std::isfinite(h.scl_inter) ? h.scl_inter : 0.0;
  bool integral = sample_is_integer(sample);
  if (slope != 0 && !(slope == 1 && inter == 0)) {
    for (float& x : v.data) {
      x = static_cast<float>(slope * x + inter);
      if (integral && x != std::round(x)) integral = false;
    }
  }
  v.kind = integral ? VoxelKind::Label : VoxelKind::Intensity;

  Eigen::Matrix4d affine = Eigen::Matrix4d::Identity();
  std::string which;
  if (h.sform_code > 0) {
    affine = to_eigen(nim->sto_xyz);
    which = " (sform)";
  } else {
    // qform and the bare pixdim both take the voxel size from pixdim, which nifti1_io would
    // quietly set to 1 mm where it is 0 or NaN: a scan of unknown voxel size. (Negative
    // values, ANALYZE's flips, count by their size; axes past dim[0], of a 2D file, are 1 mm.)
    for (int a = 0; a < std::min<int>(3, h.dim[0]); ++a)
      if (!std::isfinite(h.pixdim[a + 1]) || h.pixdim[a + 1] == 0)
        throw Error(path, "voxel size pixdim[" + std::to_string(a + 1) + "] is " + std::to_string(h.pixdim[a + 1]) +
                              ", not a voxel size (and there is no sform)");
    if (h.qform_code > 0) {
      affine = to_eigen(nim->qto_xyz);
      which = " (qform)";
    } else {
      for (int a = 0; a < 3; ++a) affine(a, a) = a < h.dim[0] ? std::abs(h.pixdim[a + 1]) : 1.0;
      which = " (pixdim)";
    }
  }
  if (!affine.allFinite()) throw Error(path, "voxel-to-world matrix" + which + " is not finite");
  v.set_index_to_world(affine, path + which);
  return v;
}

void write_nifti(const std::string& path, const Volume& volume) {
  nifti_set_debug_level(0);
  const Sample sample = storage_sample(path, volume);
  const std::string bytes = encode_samples(volume, sample);
  if (volume.dims.maxCoeff() > 32767)
    throw Error(path, "NIfTI-1 cannot store a dimension above 32767");

  nifti_1_header h;
  std::memset(&h, 0, sizeof(h));
  h.sizeof_hdr = kHeaderSize;
  h.regular = 'r';
  h.dim[0] = 3;
  for (int a = 0; a < 3; ++a) h.dim[a + 1] = static_cast<short>(volume.dims[a]);
  for (int a = 4; a < 8; ++a) h.dim[a] = 1;
  h.datatype = static_cast<short>(datatype_from_sample(sample));
  h.bitpix = static_cast<short>(8 * sample_size(sample));
  for (int a = 0; a < 8; ++a) h.pixdim[a] = 1.f;
  for (int a = 0; a < 3; ++a) h.pixdim[a + 1] = static_cast<float>(volume.spacing[a]);
  h.vox_offset = 352.f;
  h.scl_slope = 1.f;
  h.scl_inter = 0.f;
  h.xyzt_units = NIFTI_UNITS_MM;
  std::strncpy(h.descrip, "mrihand", sizeof(h.descrip) - 1);

  const Eigen::Matrix4d A = volume.index_to_world();
  mat44 R;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) R.m[r][c] = static_cast<float>(A(r, c));
  for (int c = 0; c < 4; ++c) {
    h.srow_x[c] = R.m[0][c];
    h.srow_y[c] = R.m[1][c];
    h.srow_z[c] = R.m[2][c];
  }
  // The quaternion holds only a rotation (+ reflection through qfac); with a sheared
  // direction it is the closest rotation, while the sform stays exact and wins on reading.
  float qb, qc, qd, qx, qy, qz, dx, dy, dz, qfac;
  nifti_mat44_to_quatern(R, &qb, &qc, &qd, &qx, &qy, &qz, &dx, &dy, &dz, &qfac);
  h.quatern_b = qb;
  h.quatern_c = qc;
  h.quatern_d = qd;
  h.qoffset_x = qx;
  h.qoffset_y = qy;
  h.qoffset_z = qz;
  h.pixdim[0] = qfac;
  h.qform_code = NIFTI_XFORM_SCANNER_ANAT;
  h.sform_code = NIFTI_XFORM_SCANNER_ANAT;
  std::memcpy(h.magic, "n+1\0", 4);

  StagedFile out(path);
  const bool gz = extension(path) == ".nii.gz";
  {
    GzPtr f(gzopen(out.temp().c_str(), gz ? "wb6" : "wbT"));
    if (!f) throw Error(path, "cannot open for writing");
    const unsigned char extender[4] = {0, 0, 0, 0};
    if (!write_all(f.get(), &h, sizeof(h)) || !write_all(f.get(), extender, 4) ||
        !write_all(f.get(), bytes.data(), bytes.size()))
      throw Error(path, "write error (disk full?)");
    if (gzclose(f.release()) != Z_OK) throw Error(path, "write error (disk full?)");
  }
  out.commit();
}

}  // namespace hand::io::detail
