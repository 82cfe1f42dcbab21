// Seeds from 3D Slicer segmentations (.seg.nrrd), written here as Slicer 5 writes them: LPS,
// cropped to the segments' extent, segment names and label values as key/value pairs (raw
// data here, where Slicer compresses it).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <sstream>

#include "hand/core/error.h"
#include "hand/io/volume_io.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/slicer_seeds.h"
#include "test_util.h"

using namespace hand;

namespace {

/// The scan: 10 x 8 x 9 voxels on an oblique grid (RAS), spacing 0.5 x 0.5 x 0.8.
Volume scan() {
  Volume v(Eigen::Vector3i(10, 8, 9), Eigen::Vector3d(0.5, 0.5, 0.8), 1.f);
  v.direction = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  v.origin = Eigen::Vector3d(-12, 30, 7);
  return v;
}

/// A .seg.nrrd header for `layers` volumes of `dims` whose voxel 0 is the scan's voxel `at`.
std::string seg_header(const Volume& mri, const Eigen::Vector3i& dims, const Eigen::Vector3i& at, int layers,
                       const std::string& segments, const Eigen::Vector3d& spacing_scale = {1, 1, 1}) {
  const Eigen::Vector3d o = mri.world(at.x(), at.y(), at.z());
  std::ostringstream h;
  h.precision(17);
  h << "NRRD0004\n# Complete NRRD file format specification at:\ntype: unsigned char\n"
    << "dimension: " << (layers > 1 ? 4 : 3) << "\nspace: left-posterior-superior\nsizes: ";
  if (layers > 1) h << layers << " ";
  h << dims.x() << " " << dims.y() << " " << dims.z() << "\nspace directions: " << (layers > 1 ? "none " : "");
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d d = mri.direction.col(c) * mri.spacing[c] * spacing_scale[c];
    h << "(" << -d.x() << "," << -d.y() << "," << d.z() << ")" << (c < 2 ? " " : "\n");
  }
  h << "kinds: " << (layers > 1 ? "list " : "") << "domain domain domain\nencoding: raw\n"
    << "space origin: (" << -o.x() << "," << -o.y() << "," << o.z() << ")\n"
    << "Segmentation_MasterRepresentation:=Binary labelmap\n" << segments << "\n";
  return h.str();
}

std::string segment(int n, const std::string& name, int layer, int label) {
  const std::string s = "Segment" + std::to_string(n) + "_";
  return s + "Color:=0.5 0.5 0.5\n" + s + "ID:=Segment_" + std::to_string(n + 1) + "\n" + s +
         "LabelValue:=" + std::to_string(label) + "\n" + s + "Layer:=" + std::to_string(layer) + "\n" + s +
         "Name:=" + name + "\n";
}

std::string bytes(const std::vector<unsigned char>& v) { return std::string(v.begin(), v.end()); }

}  // namespace

TEST(SlicerSeeds, CroppedSegmentsLandOnTheScanVoxelsByTheirNames) {
  test::TempDir dir;
  const Volume mri = scan();
  const rig::Skeleton sk = rig::default_skeleton();
  const Eigen::Vector3i dims(3, 2, 2), at(4, 5, 6);
  // Slicer's own label values: 1 the capitate, 2 background, 3 mc1 (any case).
  std::vector<unsigned char> v(12, 0);
  v[0] = 1, v[1] = 2, v[5] = 3, v[11] = 3;
  test::write_bytes(dir / "s.seg.nrrd", seg_header(mri, dims, at, 1,
                                                  segment(0, "capitate", 0, 1) + segment(1, "Background", 0, 2) +
                                                      segment(2, "MC1", 0, 3)) +
                                           bytes(v));
  seg::SlicerSeedReport r;
  const Volume seeds = seg::seeds_from_slicer(io::read_slicer_segmentation(dir / "s.seg.nrrd"), sk, mri,
                                              dir / "s.seg.nrrd", &r);
  ASSERT_TRUE(seeds.same_grid(mri));
  EXPECT_EQ(seeds.kind, VoxelKind::Label);
  const float capitate = static_cast<float>(sk.bones[sk.bone_index("capitate")].label);
  const float mc1 = static_cast<float>(sk.bones[sk.bone_index("mc1")].label);
  EXPECT_EQ(seeds.at(4, 5, 6), capitate);
  EXPECT_EQ(seeds.at(5, 5, 6), 1.f);
  EXPECT_EQ(seeds.at(6, 6, 6), mc1);  // v[5]: (2, 1, 0)
  EXPECT_EQ(seeds.at(6, 6, 7), mc1);  // v[11]: (2, 1, 1)
  std::size_t set = 0;
  for (float x : seeds.data) set += x != 0;
  EXPECT_EQ(set, 4u);
  EXPECT_EQ(r.voxels, 4u);
  EXPECT_EQ(r.overlapping + r.outside, 0u);
}

TEST(SlicerSeeds, OverlappingLayersAndVoxelsOutsideTheScanAreCounted) {
  test::TempDir dir;
  const Volume mri = scan();
  const rig::Skeleton sk = rig::default_skeleton();
  // Two layers of 2 x 1 x 1 at the scan's last x voxel: the second voxel lies outside.
  std::vector<unsigned char> v = {1, 1, 1, 1};  // layer fastest: (x0: l0 l1), (x1: l0 l1)
  test::write_bytes(dir / "o.seg.nrrd", seg_header(mri, Eigen::Vector3i(2, 1, 1), Eigen::Vector3i(9, 0, 0), 2,
                                                  segment(0, "mc2", 0, 1) + segment(1, "mc3", 1, 1)) +
                                           bytes(v));
  seg::SlicerSeedReport r;
  const Volume seeds = seg::seeds_from_slicer(io::read_slicer_segmentation(dir / "o.seg.nrrd"), sk, mri,
                                              dir / "o.seg.nrrd", &r);
  EXPECT_EQ(seeds.at(9, 0, 0), 0.f);  // mc2 and mc3 both: unlabeled
  EXPECT_EQ(r.overlapping, 1u);
  EXPECT_EQ(r.outside, 2u);
  EXPECT_EQ(r.voxels, 0u);
}

TEST(SlicerSeeds, UnknownNamesDuplicatesAndOtherGridsAreErrorsNamingTheFile) {
  test::TempDir dir;
  const Volume mri = scan();
  const rig::Skeleton sk = rig::default_skeleton();
  const std::vector<unsigned char> v = {1};
  auto error = [&](const std::string& name, const std::string& text) {
    try {
      seg::seeds_from_slicer(io::read_slicer_segmentation(dir / name), sk, mri, dir / name);
      return std::string("no error");
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(name), std::string::npos) << what;
      return what.find(text) != std::string::npos ? std::string() : what;
    }
  };
  const Eigen::Vector3i one(1, 1, 1), at(2, 2, 2);
  test::write_bytes(dir / "name.seg.nrrd", seg_header(mri, one, at, 1, segment(0, "Segment_1", 0, 1)) + bytes(v));
  EXPECT_EQ(error("name.seg.nrrd", "segment 'Segment_1' (Segment_1) names no bone"), "");
  test::write_bytes(dir / "twice.seg.nrrd",
                    seg_header(mri, one, at, 1, segment(0, "mc1", 0, 1) + segment(1, "mc1", 0, 2)) + bytes(v));
  EXPECT_EQ(error("twice.seg.nrrd", "name the same bone"), "");
  test::write_bytes(dir / "grid.seg.nrrd",
                    seg_header(mri, one, at, 1, segment(0, "mc1", 0, 1), Eigen::Vector3d(1, 1, 0.5)) + bytes(v));
  EXPECT_EQ(error("grid.seg.nrrd", "not on the scan's voxel grid"), "");
  test::write_bytes(dir / "none.seg.nrrd", seg_header(mri, one, at, 1, "") + bytes(v));
  EXPECT_EQ(error("none.seg.nrrd", "no segments"), "");
}
