// Volume readers and writers: round trips through every writable format, and files written
// here byte by byte from the format specifications (NIfTI-1, MetaImage, NRRD, TIFF stacks)
// checked against world positions computed by hand.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "hand/io/volume_io.h"
#include "test_util.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// ---- fixtures ----

Eigen::Matrix3d oblique_rotation() {
  return Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
}

/// An oblique grid with non-uniform spacing and a non-zero origin.
Volume oblique_volume(const Eigen::Vector3i& dims) {
  Volume v(dims, Eigen::Vector3d(0.7, 1.1, 2.3));
  v.origin = Eigen::Vector3d(12.5, -40.25, 7.75);
  v.direction = oblique_rotation();
  return v;
}

Volume random_intensities() {
  Volume v = oblique_volume(Eigen::Vector3i(7, 6, 5));
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-100.f, 1000.f);
  for (float& x : v.data) x = u(rng);
  v.kind = VoxelKind::Intensity;
  return v;
}

Volume random_labels(int max_label, int big_label = 0) {
  Volume v = oblique_volume(Eigen::Vector3i(6, 7, 4));
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> u(0, max_label);
  for (float& x : v.data) x = static_cast<float>(u(rng));
  if (big_label != 0) v.data[5] = static_cast<float>(big_label);
  v.kind = VoxelKind::Label;
  return v;
}


template <typename T>
void put(std::string& buf, std::size_t offset, T value) {
  std::memcpy(&buf[offset], &value, sizeof(T));
}

template <typename T>
std::string raw_bytes(const std::vector<T>& values) {
  std::string s(values.size() * sizeof(T), '\0');
  std::memcpy(s.data(), values.data(), s.size());
  return s;
}

/// Big-endian from little-endian 4-byte values.
void swap_bytes4(std::string& raw) {
  for (std::size_t i = 0; i + 3 < raw.size(); i += 4) {
    std::swap(raw[i], raw[i + 3]);
    std::swap(raw[i + 1], raw[i + 2]);
  }
}

std::string gzip(const std::string& data) {
  z_stream zs;
  std::memset(&zs, 0, sizeof(zs));
  EXPECT_EQ(deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
  std::string out(deflateBound(&zs, data.size()) + 64, '\0');
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  zs.avail_in = static_cast<uInt>(data.size());
  zs.next_out = reinterpret_cast<Bytef*>(out.data());
  zs.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  return out;
}

std::string zlib_compress(const std::string& data) {
  uLongf n = compressBound(data.size());
  std::string out(n, '\0');
  EXPECT_EQ(compress(reinterpret_cast<Bytef*>(out.data()), &n,
                     reinterpret_cast<const Bytef*>(data.data()), data.size()),
            Z_OK);
  out.resize(n);
  return out;
}

/// Voxels whose world positions the tests compare: the corners and a few inside.
std::vector<Eigen::Vector3i> probe_voxels(const Eigen::Vector3i& d) {
  std::vector<Eigen::Vector3i> p;
  for (int c = 0; c < 8; ++c)
    p.emplace_back((c & 1) ? d.x() - 1 : 0, (c & 2) ? d.y() - 1 : 0, (c & 4) ? d.z() - 1 : 0);
  p.emplace_back(d.x() / 2, d.y() / 3, d.z() / 2);
  p.emplace_back(1, d.y() - 2, 1);
  return p;
}

void expect_same_volume(const Volume& a, const Volume& b) {
  ASSERT_EQ(a.dims, b.dims);
  EXPECT_EQ(a.kind, b.kind);
  ASSERT_EQ(a.data.size(), b.data.size());
  for (std::size_t i = 0; i < a.data.size(); ++i)
    ASSERT_EQ(a.data[i], b.data[i]) << "voxel " << i;
  EXPECT_LT((a.spacing - b.spacing).norm(), 1e-5);
  EXPECT_LT((a.origin - b.origin).norm(), 1e-4);
  EXPECT_LT((a.direction - b.direction).norm(), 1e-5);
  for (const Eigen::Vector3i& ijk : probe_voxels(a.dims))
    EXPECT_LT((a.world(ijk.x(), ijk.y(), ijk.z()) - b.world(ijk.x(), ijk.y(), ijk.z())).norm(),
              1e-4)
        << "voxel " << ijk.transpose();
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("NOT A hand::Error: ") + e.what();
  }
  return "NO ERROR";
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// Each (file, problem): reading it throws a hand::Error naming the file and the problem, and
// prints nothing.
template <std::size_t N>
void expect_quiet_read_errors(const test::TempDir& dir, const std::pair<const char*, const char*> (&cases)[N]) {
  for (const auto& [name, problem] : cases) {
    testing::internal::CaptureStderr();
    const std::string e = error_of([&] { io::read_volume(dir / name); });
    const std::string printed = testing::internal::GetCapturedStderr();
    EXPECT_TRUE(contains(e, name)) << name << ": " << e;
    EXPECT_TRUE(contains(e, problem)) << name << ": " << e;
    EXPECT_EQ(printed, "") << name;
  }
}

const char* const kWritable[] = {".nii", ".nii.gz", ".mha", ".mhd", ".vti", ".nrrd"};

// ---- NIfTI-1 header written by hand, fields at their offsets in the standard ----

struct NiftiFields {
  Eigen::Vector3i dims{4, 5, 6};
  short datatype = 16;  // DT_FLOAT32
  short bitpix = 32;
  float pixdim[4] = {1, 1, 1, 1};  // qfac, dx, dy, dz
  float scl_slope = 0, scl_inter = 0;
  short qform_code = 0, sform_code = 0;
  float quatern[3] = {0, 0, 0};
  float qoffset[3] = {0, 0, 0};
  float srow[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
  const char* magic = "n+1";
};

/// The header, little-endian, or big-endian (every field byte-swapped) when `big`.
std::string nifti_header(const NiftiFields& f, bool big = false) {
  std::string h(352, '\0');  // 348-byte header + 4-byte extension flag (no extensions)
  auto put = [&](std::size_t offset, auto value) {
    ::put(h, offset, value);
    if (big)
      std::reverse(h.begin() + static_cast<long>(offset),
                   h.begin() + static_cast<long>(offset + sizeof(value)));
  };
  put(0, 348);  // sizeof_hdr
  const short dim[8] = {3, static_cast<short>(f.dims.x()), static_cast<short>(f.dims.y()),
                        static_cast<short>(f.dims.z()), 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put(40 + 2 * i, dim[i]);
  put(70, f.datatype);
  put(72, f.bitpix);
  for (int i = 0; i < 8; ++i) put(76 + 4 * i, i < 4 ? f.pixdim[i] : 1.f);
  put(108, 352.f);  // vox_offset
  put(112, f.scl_slope);
  put(116, f.scl_inter);
  h[123] = 2;  // xyzt_units: mm
  put(252, f.qform_code);
  put(254, f.sform_code);
  for (int i = 0; i < 3; ++i) put(256 + 4 * i, f.quatern[i]);
  for (int i = 0; i < 3; ++i) put(268 + 4 * i, f.qoffset[i]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) put(280 + 16 * r + 4 * c, f.srow[r][c]);
  std::memcpy(&h[344], f.magic, 4);
  return h;
}

/// Float voxels valued by their linear index.
std::string index_valued_floats(const Eigen::Vector3i& d) {
  std::vector<float> v(static_cast<std::size_t>(d.prod()));
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(i);
  return raw_bytes(v);
}

/// NIfTI-1 qform method 2 written out: R from (b, c, d) with a = sqrt(1 - b² - c² - d²),
/// x = R diag(dx, dy, qfac dz) ijk + qoffset.
Eigen::Vector3d qform_world(const NiftiFields& f, const Eigen::Vector3d& ijk) {
  const double b = f.quatern[0], c = f.quatern[1], d = f.quatern[2];
  const double a = std::sqrt(std::max(0.0, 1.0 - b * b - c * c - d * d));
  Eigen::Matrix3d R;
  R << a * a + b * b - c * c - d * d, 2 * b * c - 2 * a * d, 2 * b * d + 2 * a * c,
      2 * b * c + 2 * a * d, a * a + c * c - b * b - d * d, 2 * c * d - 2 * a * b,
      2 * b * d - 2 * a * c, 2 * c * d + 2 * a * b, a * a + d * d - c * c - b * b;
  const double qfac = f.pixdim[0] < 0 ? -1.0 : 1.0;
  const Eigen::Vector3d scaled(f.pixdim[1] * ijk.x(), f.pixdim[2] * ijk.y(),
                               qfac * f.pixdim[3] * ijk.z());
  return R * scaled + Eigen::Vector3d(f.qoffset[0], f.qoffset[1], f.qoffset[2]);
}

}  // namespace

// ============================== round trips ==============================

TEST(VolumeIo, RoundTripIntensityEveryFormat) {
  test::TempDir dir;
  const Volume v = random_intensities();
  for (const char* ext : kWritable) {
    SCOPED_TRACE(ext);
    const std::string path = dir / (std::string("intensity") + ext);
    io::write_volume(path, v);
    expect_same_volume(v, io::read_volume(path));
  }
  EXPECT_TRUE(fs::exists(dir / "intensity.raw"));  // the .mhd data file
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}

TEST(VolumeIo, RoundTripLabelsEveryFormat) {
  test::TempDir dir;
  for (int big : {0, 300, -7, 70000}) {
    const Volume v = random_labels(30, big);
    for (const char* ext : kWritable) {
      SCOPED_TRACE(std::string(ext) + " big label " + std::to_string(big));
      const std::string path = dir / (std::string("labels") + ext);
      io::write_volume(path, v);
      const Volume r = io::read_volume(path);
      expect_same_volume(v, r);
      EXPECT_EQ(r.kind, VoxelKind::Label);
    }
  }
}

TEST(VolumeIo, LabelsUseTheSmallestIntegerType) {
  test::TempDir dir;
  // NIfTI datatype at byte 70: 2 uint8, 4 int16, 8 int32, 16 float32.
  const std::pair<int, short> cases[] = {{0, 2}, {300, 4}, {-7, 4}, {70000, 8}};
  for (const auto& [big, code] : cases) {
    io::write_volume(dir / "l.nii", random_labels(30, big));
    const std::string bytes = test::read_bytes(dir / "l.nii");
    short datatype;
    std::memcpy(&datatype, &bytes[70], 2);
    EXPECT_EQ(datatype, code) << "big label " << big;
  }
  io::write_volume(dir / "i.nii", random_intensities());
  short datatype;
  std::memcpy(&datatype, &test::read_bytes(dir / "i.nii")[70], 2);
  EXPECT_EQ(datatype, 16);
  io::write_volume(dir / "l.mha", random_labels(30, 300));
  EXPECT_TRUE(contains(test::read_bytes(dir / "l.mha"), "ElementType = MET_SHORT"));
  io::write_volume(dir / "l.mha", random_labels(30));
  EXPECT_TRUE(contains(test::read_bytes(dir / "l.mha"), "ElementType = MET_UCHAR"));
}

TEST(VolumeIo, NonIntegerLabelIsRefusedAndLeavesNothing) {
  test::TempDir dir;
  Volume v = random_labels(30);
  v.data[3] = 2.5f;
  EXPECT_TRUE(contains(error_of([&] { io::write_volume(dir / "x.nii.gz", v); }), "x.nii.gz"));
  EXPECT_FALSE(fs::exists(dir / "x.nii.gz"));
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}

TEST(VolumeIo, IsVolumePath) {
  for (const char* p : {"a.nii", "b/A.NII.GZ", "c.mha", "c.mhd", "d.vti", "e.nrrd", "e.nhdr",
                        "s.tif", "s.TIFF", "s.png"})
    EXPECT_TRUE(io::is_volume_path(p)) << p;
  for (const char* p : {"a.obj", "a.gz", "nii", "a.json", "folder"})
    EXPECT_FALSE(io::is_volume_path(p)) << p;
}

// ============================== NIfTI ==============================

TEST(NiftiIo, WrittenQformAgreesWithSform) {
  // Our writer sets both; with the sform switched off the quaternion must give the same grid,
  // for a proper rotation and for one with a reflection (qfac = -1).
  test::TempDir dir;
  for (bool reflect : {false, true}) {
    Volume v = random_intensities();
    if (reflect) v.direction.col(2) *= -1;
    io::write_volume(dir / "q.nii", v);
    std::string bytes = test::read_bytes(dir / "q.nii");
    float qfac;
    std::memcpy(&qfac, &bytes[76], 4);
    EXPECT_EQ(qfac, reflect ? -1.f : 1.f);
    put<short>(bytes, 254, 0);  // sform_code
    test::write_bytes(dir / "q.nii", bytes);
    const Volume r = io::read_volume(dir / "q.nii");
    for (const Eigen::Vector3i& ijk : probe_voxels(v.dims))
      EXPECT_LT((v.world(ijk.x(), ijk.y(), ijk.z()) - r.world(ijk.x(), ijk.y(), ijk.z())).norm(),
                1e-4);
  }
}

TEST(NiftiIo, HandWrittenObliqueSform) {
  test::TempDir dir;
  NiftiFields f;
  f.sform_code = 1;
  const float srow[3][4] = {{0.9f, -0.3f, 0.2f, 10.f}, {0.25f, 1.1f, -0.4f, -20.f},
                            {-0.1f, 0.35f, 2.f, 5.f}};  // sheared on purpose
  std::memcpy(f.srow, srow, sizeof(srow));
  // A different qform that must lose to the sform.
  f.qform_code = 1;
  f.quatern[0] = 0.5f;
  f.qoffset[0] = 99.f;
  f.pixdim[1] = f.pixdim[2] = f.pixdim[3] = 3.f;
  test::write_bytes(dir / "s.nii", nifti_header(f) + index_valued_floats(f.dims));

  const Volume v = io::read_volume(dir / "s.nii");
  ASSERT_EQ(v.dims, f.dims);
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
  for (int k = 0; k < f.dims.z(); ++k)
    for (int j = 0; j < f.dims.y(); ++j)
      for (int i = 0; i < f.dims.x(); ++i) {
        EXPECT_EQ(v.at(i, j, k), static_cast<float>(i + f.dims.x() * (j + f.dims.y() * k)));
        Eigen::Vector3d expected;
        for (int r = 0; r < 3; ++r)
          expected[r] = double(srow[r][0]) * i + double(srow[r][1]) * j + double(srow[r][2]) * k +
                        srow[r][3];
        EXPECT_LT((v.world(i, j, k) - expected).norm(), 1e-4) << i << " " << j << " " << k;
      }
}

TEST(NiftiIo, HandWrittenQformOnly) {
  test::TempDir dir;
  for (float qfac : {1.f, -1.f}) {
    SCOPED_TRACE(qfac);
    NiftiFields f;
    f.qform_code = 1;
    f.sform_code = 0;
    f.quatern[0] = 0.1f;
    f.quatern[1] = -0.3f;
    f.quatern[2] = 0.2f;
    f.qoffset[0] = -30.5f;
    f.qoffset[1] = 12.f;
    f.qoffset[2] = 4.25f;
    f.pixdim[0] = qfac;
    f.pixdim[1] = 0.8f;
    f.pixdim[2] = 1.2f;
    f.pixdim[3] = 2.5f;
    test::write_bytes(dir / "q.nii", nifti_header(f) + index_valued_floats(f.dims));
    const Volume v = io::read_volume(dir / "q.nii");
    ASSERT_EQ(v.dims, f.dims);
    for (const Eigen::Vector3i& ijk : probe_voxels(f.dims)) {
      const Eigen::Vector3d expected = qform_world(f, ijk.cast<double>());
      EXPECT_LT((v.world(ijk.x(), ijk.y(), ijk.z()) - expected).norm(), 1e-4)
          << ijk.transpose();
    }
    EXPECT_NEAR(v.spacing.z(), 2.5, 1e-6);
    EXPECT_NEAR(v.direction.determinant(), qfac, 1e-5);
  }
}

TEST(NiftiIo, BigEndianFile) {
  test::TempDir dir;
  NiftiFields f;
  f.sform_code = 1;
  f.srow[0][3] = 5.f;
  f.srow[2][2] = 2.f;
  f.datatype = 4;  // int16
  f.bitpix = 16;
  std::vector<short> raw(static_cast<std::size_t>(f.dims.prod()));
  std::string data(raw.size() * 2, '\0');
  for (std::size_t i = 0; i < raw.size(); ++i) {
    raw[i] = static_cast<short>(300 * static_cast<int>(i) - 20000);
    const auto u = static_cast<unsigned short>(raw[i]);
    data[2 * i] = static_cast<char>(u >> 8);
    data[2 * i + 1] = static_cast<char>(u & 0xff);
  }
  test::write_bytes(dir / "be.nii", nifti_header(f, true) + data);
  const Volume v = io::read_volume(dir / "be.nii");
  ASSERT_EQ(v.dims, f.dims);
  for (std::size_t i = 0; i < raw.size(); ++i) ASSERT_EQ(v.data[i], raw[i]);
  EXPECT_LT((v.world(1, 1, 1) - Eigen::Vector3d(6, 1, 2)).norm(), 1e-6);
}

TEST(NiftiIo, NoTransformUsesPixdim) {
  test::TempDir dir;
  NiftiFields f;
  f.pixdim[1] = 0.5f;
  f.pixdim[2] = 2.f;
  f.pixdim[3] = 3.f;
  test::write_bytes(dir / "p.nii", nifti_header(f) + index_valued_floats(f.dims));
  const Volume v = io::read_volume(dir / "p.nii");
  EXPECT_LT((v.world(2, 3, 4) - Eigen::Vector3d(1, 6, 12)).norm(), 1e-6);
}

TEST(NiftiIo, ScalingSlopeAndIntercept) {
  test::TempDir dir;
  NiftiFields f;
  f.dims = Eigen::Vector3i(3, 2, 2);
  f.datatype = 4;  // int16
  f.bitpix = 16;
  std::vector<short> raw(12);
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<short>(i) - 5;

  f.scl_slope = 2.f;
  f.scl_inter = 1.f;
  test::write_bytes(dir / "a.nii", nifti_header(f) + raw_bytes(raw));
  Volume v = io::read_volume(dir / "a.nii");
  EXPECT_EQ(v.kind, VoxelKind::Label);  // integers stay integers
  for (std::size_t i = 0; i < raw.size(); ++i) EXPECT_EQ(v.data[i], 2.f * raw[i] + 1.f);

  f.scl_slope = 0.5f;
  f.scl_inter = 0.f;
  test::write_bytes(dir / "b.nii", nifti_header(f) + raw_bytes(raw));
  v = io::read_volume(dir / "b.nii");
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
  EXPECT_EQ(v.data[0], -2.5f);

  f.scl_slope = 0.f;  // 0 means "no scaling"
  f.scl_inter = 7.f;
  test::write_bytes(dir / "c.nii", nifti_header(f) + raw_bytes(raw));
  v = io::read_volume(dir / "c.nii");
  EXPECT_EQ(v.kind, VoxelKind::Label);
  EXPECT_EQ(v.data[0], -5.f);
}

TEST(NiftiIo, AllIntegerDatatypesAreLabels) {
  test::TempDir dir;
  struct Case {
    short datatype, bitpix;
  };
  // uint8, int8, int16, uint16, int32, uint32
  for (Case c :
       {Case{2, 8}, Case{256, 8}, Case{4, 16}, Case{512, 16}, Case{8, 32}, Case{768, 32}}) {
    NiftiFields f;
    f.dims = Eigen::Vector3i(2, 2, 2);
    f.datatype = c.datatype;
    f.bitpix = c.bitpix;
    std::string data(8 * c.bitpix / 8, '\0');
    data[0] = 5;  // first voxel is 5 in every little-endian type
    test::write_bytes(dir / "t.nii", nifti_header(f) + data);
    const Volume v = io::read_volume(dir / "t.nii");
    EXPECT_EQ(v.kind, VoxelKind::Label) << c.datatype;
    EXPECT_EQ(v.data[0], 5.f) << c.datatype;
    EXPECT_EQ(v.data[7], 0.f) << c.datatype;
  }
  NiftiFields f;
  f.dims = Eigen::Vector3i(2, 2, 2);
  f.datatype = 64;  // float64
  f.bitpix = 64;
  test::write_bytes(dir / "d.nii", nifti_header(f) + raw_bytes(std::vector<double>(8, 0.25)));
  const Volume v = io::read_volume(dir / "d.nii");
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
  EXPECT_EQ(v.data[7], 0.25f);
}

TEST(NiftiIo, FourDimensionalWithOneFrameIsAccepted) {
  test::TempDir dir;
  NiftiFields f;
  std::string h = nifti_header(f);
  put<short>(h, 40, 4);  // dim[0] = 4, dim[4] = 1
  test::write_bytes(dir / "f.nii", h + index_valued_floats(f.dims));
  EXPECT_EQ(io::read_volume(dir / "f.nii").dims, f.dims);
  put<short>(h, 48, 3);  // dim[4] = 3 time points
  test::write_bytes(dir / "g.nii", h + index_valued_floats(f.dims));
  EXPECT_TRUE(contains(error_of([&] { io::read_volume(dir / "g.nii"); }), "only 3D"));
}

// ============================== MetaImage ==============================

TEST(MetaImageIo, HandWrittenLpsHeaderWithCompressedData) {
  // TransformMatrix lists direction columns (ITK); world is LPS on disk.
  test::TempDir dir;
  const Eigen::Matrix3d D_lps = oblique_rotation();
  const Eigen::Vector3d s(0.6, 0.9, 1.7), o_lps(-11.0, 22.5, 3.0);
  const Eigen::Vector3i d(3, 4, 5);
  std::vector<short> raw(static_cast<std::size_t>(d.prod()));
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<short>(3 * i) - 20;
  const std::string data = zlib_compress(raw_bytes(raw));
  std::ostringstream h;
  h.precision(17);
  h << "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
    << "CompressedData = True\nCompressedDataSize = " << data.size() << "\nTransformMatrix =";
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) h << " " << D_lps(r, c);
  h << "\nOffset = " << o_lps.x() << " " << o_lps.y() << " " << o_lps.z()
    << "\nElementSpacing = " << s.x() << " " << s.y() << " " << s.z()
    << "\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementDataFile = LOCAL\n";
  test::write_bytes(dir / "m.mha", h.str() + data);

  const Volume v = io::read_volume(dir / "m.mha");
  ASSERT_EQ(v.dims, d);
  EXPECT_EQ(v.kind, VoxelKind::Label);
  for (std::size_t i = 0; i < raw.size(); ++i) ASSERT_EQ(v.data[i], raw[i]);
  const Eigen::Vector3d flip(-1, -1, 1);
  for (const Eigen::Vector3i& ijk : probe_voxels(d)) {
    const Eigen::Vector3d lps = o_lps + D_lps * s.asDiagonal() * ijk.cast<double>();
    EXPECT_LT((v.world(ijk.x(), ijk.y(), ijk.z()) - flip.asDiagonal() * lps).norm(), 1e-9);
  }
}

TEST(MetaImageIo, DetachedBigEndianRawFile) {
  test::TempDir dir;
  std::vector<float> values = {1.5f, -2.f, 3.25f, 4.f, 5.f, 6.f, 7.f, 8.f};
  std::string raw = raw_bytes(values);
  swap_bytes4(raw);
  test::write_bytes(dir / "data.raw", std::string(16, 'x') + raw);
  test::write_bytes(dir / "h.mhd",
           "NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 2 3\nOffset = 1 2 3\nBinaryData = True\n"
           "ElementByteOrderMSB = True\nElementType = MET_FLOAT\nHeaderSize = 16\n"
           "ElementDataFile = data.raw\n");
  const Volume v = io::read_volume(dir / "h.mhd");
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.data[i], values[i]);
  EXPECT_LT((v.origin - Eigen::Vector3d(-1, -2, 3)).norm(), 1e-12);
  EXPECT_LT((v.world(1, 1, 1) - Eigen::Vector3d(-2, -4, 6)).norm(), 1e-12);
}

TEST(MetaImageIo, WriterStoresLps) {
  test::TempDir dir;
  Volume v(Eigen::Vector3i(2, 2, 2), Eigen::Vector3d(1, 1, 1));
  v.origin = Eigen::Vector3d(10, 20, 30);
  io::write_volume(dir / "o.mha", v);
  const std::string text = test::read_bytes(dir / "o.mha");
  EXPECT_TRUE(contains(text, "Offset = -10 -20 30")) << text.substr(0, 400);
  EXPECT_TRUE(contains(text, "TransformMatrix = -1 0 0 0 -1 0 0 0 1")) << text.substr(0, 400);
}

// ============================== VTI ==============================

TEST(VtiIo, DirectionIsStoredInTheFile) {
  test::TempDir dir;
  io::write_volume(dir / "d.vti", random_intensities());
  const std::string bytes = test::read_bytes(dir / "d.vti");
  EXPECT_TRUE(contains(bytes, "Direction=\"")) << bytes.substr(0, 400);
  EXPECT_TRUE(contains(bytes, "Float32"));
  io::write_volume(dir / "l.vti", random_labels(30));
  EXPECT_TRUE(contains(test::read_bytes(dir / "l.vti"), "UInt8"));
}

TEST(VtiIo, CorruptBlockTableIsAnErrorNotACrash) {
  // vtkXMLDataParser divides by the block size it reads from the file (SIGFPE when 0).
  test::TempDir dir;
  io::write_volume(dir / "ok.vti", random_intensities());
  const std::string good = test::read_bytes(dir / "ok.vti");
  const std::size_t tag = good.find("<AppendedData");
  ASSERT_NE(tag, std::string::npos);
  const std::size_t data = good.find('_', tag) + 1;  // UInt64 words: blocks, size, last size
  for (int word : {1, 2}) {
    std::string bad = good;
    put<std::uint64_t>(bad, data + 8 * word, word == 1 ? 0 : 1u << 30);
    test::write_bytes(dir / "bad.vti", bad);
    testing::internal::CaptureStderr();
    const std::string e = error_of([&] { io::read_volume(dir / "bad.vti"); });
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
    EXPECT_TRUE(contains(e, "bad.vti")) << e;
    EXPECT_TRUE(contains(e, "compression header")) << e;
  }
}

// ============================== NRRD ==============================

namespace {
struct NrrdCase {
  Eigen::Vector3i dims{4, 3, 5};
  Eigen::Matrix3d dirs;  // columns: world step of each axis (LPS in the file)
  Eigen::Vector3d origin{10, -20, 5};
  std::vector<short> values;
  NrrdCase() {
    dirs << 0.9, -0.3, 0.2, 0.25, 1.1, -0.4, -0.1, 0.35, 2.0;
    values.resize(static_cast<std::size_t>(dims.prod()));
    for (std::size_t i = 0; i < values.size(); ++i) values[i] = static_cast<short>(i) - 50;
  }
  std::string header(const std::string& encoding, const std::string& extra = "") const {
    std::ostringstream h;
    h.precision(17);
    h << "NRRD0004\n# written by the test\ntype: short\ndimension: 3\n"
      << "space: left-posterior-superior\nsizes: 4 3 5\nspace directions:";
    for (int c = 0; c < 3; ++c)
      h << " (" << dirs(0, c) << "," << dirs(1, c) << "," << dirs(2, c) << ")";
    h << "\nkinds: domain domain domain\nendian: little\nencoding: " << encoding
      << "\nspace origin: (" << origin.x() << "," << origin.y() << "," << origin.z() << ")\n"
      << extra;
    return h.str();
  }
  void check(const Volume& v) const {
    ASSERT_EQ(v.dims, dims);
    EXPECT_EQ(v.kind, VoxelKind::Label);
    for (std::size_t i = 0; i < values.size(); ++i) ASSERT_EQ(v.data[i], values[i]);
    const Eigen::Vector3d flip(-1, -1, 1);  // LPS -> RAS
    for (const Eigen::Vector3i& ijk : probe_voxels(dims)) {
      const Eigen::Vector3d lps = origin + dirs * ijk.cast<double>();
      EXPECT_LT((v.world(ijk.x(), ijk.y(), ijk.z()) - flip.asDiagonal() * lps).norm(), 1e-9)
          << ijk.transpose();
    }
  }
};
}  // namespace

TEST(NrrdIo, AttachedRawLps) {
  test::TempDir dir;
  NrrdCase c;
  test::write_bytes(dir / "a.nrrd", c.header("raw") + "\n" + raw_bytes(c.values));
  c.check(io::read_volume(dir / "a.nrrd"));
}

TEST(NrrdIo, AttachedGzipLps) {
  test::TempDir dir;
  NrrdCase c;
  test::write_bytes(dir / "g.nrrd", c.header("gzip") + "\n" + gzip(raw_bytes(c.values)));
  c.check(io::read_volume(dir / "g.nrrd"));
}

TEST(NrrdIo, DetachedHeaderAndAscii) {
  test::TempDir dir;
  NrrdCase c;
  test::write_bytes(dir / "d.raw.gz", gzip(raw_bytes(c.values)));
  test::write_bytes(dir / "d.nhdr", c.header("gzip", "data file: d.raw.gz\n"));
  c.check(io::read_volume(dir / "d.nhdr"));
  std::string text;
  for (short s : c.values) text += std::to_string(s) + "\n";
  test::write_bytes(dir / "t.nrrd", c.header("ascii") + "\n" + text);
  c.check(io::read_volume(dir / "t.nrrd"));
}

TEST(NrrdIo, SpacingsWithoutSpaceAndBigEndian) {
  test::TempDir dir;
  std::vector<float> values(8);
  for (std::size_t i = 0; i < 8; ++i) values[i] = 0.5f * static_cast<float>(i);
  std::string raw = raw_bytes(values);
  swap_bytes4(raw);
  test::write_bytes(dir / "s.nrrd", "NRRD0001\ntype: float\ndimension: 3\nsizes: 2 2 2\nspacings: 0.5 2 3\n"
                           "endian: big\nencoding: raw\n\n" + raw);
  const Volume v = io::read_volume(dir / "s.nrrd");
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
  for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(v.data[i], values[i]);
  EXPECT_LT((v.world(1, 1, 1) - Eigen::Vector3d(0.5, 2, 3)).norm(), 1e-12);
}

TEST(NrrdIo, WriterStoresGzipLpsAsSlicerDoes) {
  test::TempDir dir;
  const Volume v = random_labels(30);
  io::write_volume(dir / "w.nrrd", v);
  const std::string bytes = test::read_bytes(dir / "w.nrrd");
  const std::size_t end = bytes.find("\n\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = bytes.substr(0, end);
  EXPECT_NE(header.find("space: left-posterior-superior"), std::string::npos) << header;
  EXPECT_NE(header.find("encoding: gzip"), std::string::npos) << header;
  EXPECT_NE(header.find("type: uint8"), std::string::npos) << header;
  // gzip's magic, not zlib's: teem and ITK read "encoding: gzip" with gzread.
  EXPECT_EQ(static_cast<unsigned char>(bytes[end + 2]), 0x1f);
  EXPECT_EQ(static_cast<unsigned char>(bytes[end + 3]), 0x8b);
  // The origin in the file is LPS: voxel 0's RAS position with x and y negated.
  const Eigen::Vector3d o = v.world(0, 0, 0);
  const std::size_t at = header.find("space origin: (");
  ASSERT_NE(at, std::string::npos) << header;
  double x, y, z;
  ASSERT_EQ(std::sscanf(header.c_str() + at, "space origin: (%lf,%lf,%lf)", &x, &y, &z), 3) << header;
  EXPECT_LT((Eigen::Vector3d(-x, -y, z) - o).norm(), 1e-9) << header;
}

TEST(NrrdIo, FourDimensionalListIsReadAsLayers) {
  test::TempDir dir;
  std::vector<unsigned char> values(2 * 8);
  for (std::size_t i = 0; i < 8; ++i) values[2 * i] = static_cast<unsigned char>(i), values[2 * i + 1] = static_cast<unsigned char>(100 + i);
  const std::string head = "NRRD0004\ntype: uint8\ndimension: 4\nspace: left-posterior-superior\nsizes: 2 2 2 2\n"
                           "space directions: none (0.5,0,0) (0,0.5,0) (0,0,2)\nkinds: list domain domain domain\n"
                           "encoding: raw\nspace origin: (1,2,3)\nSegment0_Name:=mc1\n\n";
  test::write_bytes(dir / "l.seg.nrrd", head + std::string(values.begin(), values.end()));
  try {
    io::read_volume(dir / "l.seg.nrrd");
    ADD_FAILURE() << "a 4D NRRD read as one volume";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("4D NRRD of 2 volumes"), std::string::npos) << e.what();
  }
  const io::SlicerSegmentation s = io::read_slicer_segmentation(dir / "l.seg.nrrd");
  ASSERT_EQ(s.layers.size(), 2u);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(s.layers[0].data[i], static_cast<float>(i));
    EXPECT_EQ(s.layers[1].data[i], static_cast<float>(100 + i));
  }
  EXPECT_LT((s.layers[1].world(1, 1, 1) - Eigen::Vector3d(-1.5, -2.5, 5)).norm(), 1e-12);
  ASSERT_EQ(s.segments.size(), 1u);
  EXPECT_EQ(s.segments[0].name, "mc1");
  // A segmentation saved as plain .nrrd is still known by its segments.
  test::write_bytes(dir / "l.nrrd", head + std::string(values.begin(), values.end()));
  EXPECT_TRUE(io::is_slicer_segmentation(dir / "l.nrrd"));
  io::write_volume(dir / "plain.nrrd", random_labels(5));
  EXPECT_FALSE(io::is_slicer_segmentation(dir / "plain.nrrd"));
  // A 4D file whose first axis is spatial is not a list of volumes, nor one without space
  // directions whose kinds do not mark the first axis as a list (time last, say).
  std::string spatial = head;
  spatial.replace(spatial.find("none"), 4, "(1,0,0)");
  test::write_bytes(dir / "s.nrrd", spatial + std::string(values.begin(), values.end()));
  EXPECT_THROW(io::read_slicer_segmentation(dir / "s.nrrd"), Error);
  test::write_bytes(dir / "t.nrrd", "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 2 2 2 2\nkinds: domain domain domain time\n"
                                    "spacings: 1 1 2 nan\nencoding: raw\n\n" + std::string(values.begin(), values.end()));
  EXPECT_THROW(io::read_slicer_segmentation(dir / "t.nrrd"), Error);
  test::write_bytes(dir / "k.nrrd", "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 2 2 2 2\nkinds: list domain domain domain\n"
                                    "encoding: raw\nSegment0_Name:=mc1\n\n" + std::string(values.begin(), values.end()));
  EXPECT_EQ(io::read_slicer_segmentation(dir / "k.nrrd").layers.size(), 2u);
}

// ============================== slice stacks ==============================

namespace {
/// A 16-bit grey image with values that need all 16 bits.
std::vector<std::uint16_t> slice_values(int w, int h, int s) {
  std::vector<std::uint16_t> px(static_cast<std::size_t>(w) * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      px[static_cast<std::size_t>(r) * w + c] =
          static_cast<std::uint16_t>(40000 + 1000 * s + 100 * r + c);
  return px;
}

void write_tiff16(const std::string& path, const std::vector<std::vector<std::uint16_t>>& pages,
                  int w, int h) {
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(w, h, 1, OIIO::TypeDesc::UINT16);
  std::vector<OIIO::ImageSpec> specs(pages.size(), spec);
  ASSERT_TRUE(out->open(path, static_cast<int>(specs.size()), specs.data())) << out->geterror();
  for (std::size_t p = 0; p < pages.size(); ++p) {
    if (p > 0) {
      ASSERT_TRUE(out->open(path, spec, OIIO::ImageOutput::AppendSubimage)) << out->geterror();
    }
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT16, pages[p].data())) << out->geterror();
  }
  ASSERT_TRUE(out->close());
}

void check_stack(const Volume& v, int w, int h, int n) {
  ASSERT_EQ(v.dims, Eigen::Vector3i(w, h, n));
  EXPECT_EQ(v.kind, VoxelKind::Label);
  for (int s = 0; s < n; ++s)
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        ASSERT_EQ(v.at(c, r, s), 40000.f + 1000 * s + 100 * r + c) << c << " " << r << " " << s;
}
}  // namespace

TEST(StackIo, FolderOfSixteenBitTiffsInNaturalOrder) {
  test::TempDir dir;
  const int w = 5, h = 4, n = 11;
  fs::create_directories(dir / "slices");
  for (int s = 0; s < n; ++s)  // slice2 must come before slice10
    write_tiff16(dir / ("slices/slice" + std::to_string(s) + ".tif"), {slice_values(w, h, s)}, w,
                 h);
  test::write_bytes(dir / "slices/notes.txt", "not a slice");
  io::VolumeReadOptions opt;
  opt.stack_spacing = Eigen::Vector3d(0.1, 0.2, 1.5);
  opt.stack_origin = Eigen::Vector3d(1, 2, 3);
  const Volume v = io::read_volume(dir / "slices", opt);
  check_stack(v, w, h, n);
  EXPECT_EQ(v.spacing, opt.stack_spacing);
  EXPECT_EQ(v.origin, opt.stack_origin);
  EXPECT_LT((v.world(1, 2, 3) - Eigen::Vector3d(1.1, 2.4, 7.5)).norm(), 1e-12);
}

TEST(StackIo, MultiPageTiff) {
  test::TempDir dir;
  const int w = 3, h = 6, n = 4;
  std::vector<std::vector<std::uint16_t>> pages;
  for (int s = 0; s < n; ++s) pages.push_back(slice_values(w, h, s));
  write_tiff16(dir / "stack.tif", pages, w, h);
  check_stack(io::read_volume(dir / "stack.tif"), w, h, n);
}

TEST(StackIo, SinglePngAndColourToGrey) {
  test::TempDir dir;
  auto out = OIIO::ImageOutput::create(dir / "c.png");
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(2, 1, 3, OIIO::TypeDesc::UINT8);
  ASSERT_TRUE(out->open(dir / "c.png", spec));
  const unsigned char px[6] = {10, 10, 10, 255, 0, 0};  // grey, red
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
  ASSERT_TRUE(out->close());
  const Volume v = io::read_volume(dir / "c.png");
  ASSERT_EQ(v.dims, Eigen::Vector3i(2, 1, 1));
  EXPECT_EQ(v.data[0], 10.f);
  EXPECT_NEAR(v.data[1], 0.2126 * 255, 1e-3);
  EXPECT_EQ(v.kind, VoxelKind::Intensity);
}

TEST(StackIo, SlicesOfDifferentSizesAreRejected) {
  test::TempDir dir;
  fs::create_directories(dir / "s");
  write_tiff16(dir / "s/a1.tif", {slice_values(3, 3, 0)}, 3, 3);
  write_tiff16(dir / "s/a2.tif", {slice_values(4, 3, 1)}, 4, 3);
  EXPECT_TRUE(contains(error_of([&] { io::read_volume(dir / "s"); }), "a2.tif"));
  fs::create_directories(dir / "empty");
  EXPECT_TRUE(contains(error_of([&] { io::read_volume(dir / "empty"); }), "no .tif"));
}

TEST(StackIo, CorruptImagesAreNamedAndQuiet) {
  test::TempDir dir;
  write_tiff16(dir / "ok.tif", {slice_values(40, 30, 0), slice_values(40, 30, 1)}, 40, 30);
  const std::string tif = test::read_bytes(dir / "ok.tif");
  test::write_bytes(dir / "cut.tif", tif.substr(0, tif.size() / 3));
  test::write_bytes(dir / "junk.png", "\x89PNG but then nothing that makes sense at all");
  test::write_bytes(dir / "junk.tif", "II*\0 garbage garbage garbage garbage garbage");
  for (const char* name : {"cut.tif", "junk.png", "junk.tif"}) {
    testing::internal::CaptureStderr();
    const std::string e = error_of([&] { io::read_volume(dir / name); });
    const std::string printed = testing::internal::GetCapturedStderr();
    EXPECT_TRUE(contains(e, name)) << name << ": " << e;
    EXPECT_EQ(printed, "") << name;
  }
}

// ============================== bad input ==============================

TEST(VolumeIoErrors, MissingAndEmptyFiles) {
  test::TempDir dir;
  for (const char* name :
       {"none.nii", "none.nii.gz", "none.mha", "none.vti", "none.nrrd", "none.tif"}) {
    const std::string e = error_of([&] { io::read_volume(dir / name); });
    EXPECT_TRUE(contains(e, name)) << e;
    EXPECT_TRUE(contains(e, "no such file")) << e;
  }
  for (const char* name : {"empty.nii", "empty.nii.gz", "empty.mha", "empty.mhd", "empty.vti",
                           "empty.nrrd", "empty.png"}) {
    test::write_bytes(dir / name, "");
    const std::string e = error_of([&] { io::read_volume(dir / name); });
    EXPECT_TRUE(contains(e, name)) << e;
    EXPECT_TRUE(contains(e, "empty")) << e;
  }
  EXPECT_TRUE(contains(error_of([&] { io::read_volume(dir / "x.obj"); }), "unknown volume format"));
}

TEST(VolumeIoErrors, BadNiftiFilesAreNamedAndQuiet) {
  test::TempDir dir;
  io::write_volume(dir / "ok.nii", random_intensities());
  io::write_volume(dir / "ok.nii.gz", random_intensities());
  const std::string good = test::read_bytes(dir / "ok.nii");
  const std::string good_gz = test::read_bytes(dir / "ok.nii.gz");

  test::write_bytes(dir / "cut.nii", good.substr(0, 352 + 100));
  test::write_bytes(dir / "cutgz.nii.gz", good_gz.substr(0, good_gz.size() / 2));
  std::string magic = good;
  std::memcpy(&magic[344], "abc", 4);
  test::write_bytes(dir / "magic.nii", magic);
  test::write_bytes(dir / "text.nii.gz", "this is not gzip data at all, just some text to fill it up");
  test::write_bytes(dir / "gz.nii", good_gz);
  test::write_bytes(dir / "short.nii", good.substr(0, 200));
  std::string type = good;
  put<short>(type, 70, 128);  // RGB24
  test::write_bytes(dir / "rgb.nii", type);
  std::string dims = good;
  put<short>(dims, 42, -4);
  test::write_bytes(dir / "dims.nii", dims);
  std::string huge = good;
  for (int a = 0; a < 3; ++a) put<short>(huge, 42 + 2 * a, 30000);
  test::write_bytes(dir / "huge.nii", huge);

  const std::pair<const char*, const char*> cases[] = {
      {"cut.nii", "truncated"},         {"cutgz.nii.gz", "truncated"},
      {"magic.nii", "magic"},           {"text.nii.gz", "not gzip"},
      {"short.nii", "not a NIfTI"},     {"rgb.nii", "unsupported datatype"},
      {"dims.nii", "dim[1]"},           {"huge.nii", "voxels"},
      {"gz.nii", "gzip-compressed"}};
  expect_quiet_read_errors(dir, cases);
}

TEST(VolumeIoErrors, BadMetaImageNrrdAndVti) {
  test::TempDir dir;
  const std::string mha_head = "ObjectType = Image\nNDims = 3\nBinaryData = True\n";
  test::write_bytes(dir / "dim.mha", mha_head + "DimSize = 10 -3 x\nElementType = MET_UCHAR\n"
                                       "ElementDataFile = LOCAL\n" + std::string(30, '\0'));
  test::write_bytes(dir / "big.mha", mha_head + "DimSize = 1000 1000 1000\nElementType = MET_FLOAT\n"
                                       "ElementDataFile = LOCAL\n" + std::string(30, '\0'));
  test::write_bytes(dir / "zbig.mha", mha_head + "DimSize = 1000 1000 1000\nElementType = MET_FLOAT\n"
                                        "CompressedData = True\nElementDataFile = LOCAL\n" +
                                        std::string(30, '\0'));
  test::write_bytes(dir / "type.mha", mha_head + "DimSize = 2 2 2\nElementType = MET_STRING\n"
                                        "ElementDataFile = LOCAL\n" + std::string(30, '\0'));
  test::write_bytes(dir / "junk.mha", std::string("\x89PNG\r\n\x1a\n\0\0\0binary", 17));
  test::write_bytes(dir / "nodata.mhd", mha_head + "DimSize = 2 2 2\nElementType = MET_UCHAR\n"
                                          "ElementDataFile = missing.raw\n");
  test::write_bytes(dir / "type.nrrd", "NRRD0004\ntype: block\nblock size: 4\ndimension: 3\nsizes: 2 2 2\n"
                              "encoding: raw\n\n" + std::string(32, '\0'));
  test::write_bytes(dir / "cut.nrrd", "NRRD0004\ntype: float\ndimension: 3\nsizes: 20 20 20\n"
                             "endian: little\nencoding: raw\n\n" + std::string(32, '\0'));
  test::write_bytes(dir / "magic.nrrd", "NRRX0004\ntype: float\n");
  test::write_bytes(dir / "gz.nrrd", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n"
                            "definitely not gzip");
  test::write_bytes(dir / "nofile.nhdr",
           "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n");
  test::write_bytes(dir / "text.vti", "this is not XML");
  test::write_bytes(dir / "cut.vti", "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=");

  const std::pair<const char*, const char*> cases[] = {
      {"dim.mha", "DimSize"},         {"big.mha", "truncated"},     {"zbig.mha", "truncated"},
      {"type.mha", "ElementType"},    {"junk.mha", "MetaImage"},    {"nodata.mhd", "missing.raw"},
      {"type.nrrd", "type"},          {"cut.nrrd", "truncated"},    {"magic.nrrd", "not a NRRD"},
      {"gz.nrrd", "corrupt"},         {"nofile.nhdr", "data file"}, {"text.vti", "text.vti"},
      {"cut.vti", "cut.vti"}};
  expect_quiet_read_errors(dir, cases);
}

TEST(VolumeIoErrors, TruncatedVtiAndMhd) {
  test::TempDir dir;
  io::write_volume(dir / "ok.vti", random_intensities());
  const std::string vti = test::read_bytes(dir / "ok.vti");
  test::write_bytes(dir / "cut.vti", vti.substr(0, vti.size() * 2 / 3));
  testing::internal::CaptureStderr();
  const std::string e = error_of([&] { io::read_volume(dir / "cut.vti"); });
  const std::string printed = testing::internal::GetCapturedStderr();
  EXPECT_TRUE(contains(e, "cut.vti")) << e;
  EXPECT_EQ(printed, "");

  io::write_volume(dir / "ok.mhd", random_intensities());
  const std::string raw = test::read_bytes(dir / "ok.raw");
  test::write_bytes(dir / "ok.raw", raw.substr(0, raw.size() - 1));
  const std::string m = error_of([&] { io::read_volume(dir / "ok.mhd"); });
  EXPECT_TRUE(contains(m, "ok.raw")) << m;
  EXPECT_TRUE(contains(m, "truncated")) << m;
}

TEST(VolumeIoErrors, UnwritableLocationLeavesNoTempFiles) {
  test::TempDir dir;
  test::write_bytes(dir / "blocker", "a regular file, not a folder");
  const Volume v = random_intensities();
  for (const char* ext : kWritable) {
    const std::string path = dir / (std::string("blocker/sub/out") + ext);
    const std::string e = error_of([&] { io::write_volume(path, v); });
    EXPECT_TRUE(contains(e, "out")) << e;
    EXPECT_FALSE(contains(e, "NO ERROR")) << ext;
  }
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
  EXPECT_TRUE(contains(error_of([&] { io::write_volume(dir / "x.nhdr", v); }), "cannot write"));
  Volume empty;
  EXPECT_TRUE(contains(error_of([&] { io::write_volume(dir / "e.nii", empty); }), "empty"));
  EXPECT_FALSE(fs::exists(dir / "e.nii"));
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}
