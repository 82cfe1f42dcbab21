// hsurf's accuracy target (issue 4): meshes of the truth label maps of the 0.5 mm fixture
// subject, with the default options, within 0.15 mm mean surface distance of the truth
// meshes, every bone; Hausdorff reported. And every mesh closed, manifold, oriented,
// without self-intersections.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/surface_distance.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/label_surface.h"

using namespace hand;

namespace {
const std::string kSubject05 = HAND_FIXTURE_SUBJECT05;
std::string at(const std::string& rel) { return kSubject05 + "/" + rel; }

struct Totals {
  int bones = 0;
  long triangles = 0;
  double pooled_mean = 0, hausdorff = 0, worst_mean = 0, seconds = 0;
  std::string worst_bone;
};

// Meshes truth/seg/POSE-KIND.nii.gz and compares every bone with truth/bones/POSE/KIND/.
Totals mesh_and_compare(const std::string& pose, const std::string& kind) {
  Totals t;
  const rig::Skeleton skeleton = rig::load_skeleton(at("skeleton.json"));
  const Volume labels = io::read_volume(at("truth/seg/" + pose + "-" + kind + ".nii.gz"));
  EXPECT_NEAR(labels.spacing.x(), 0.5, 1e-6);
  const std::vector<int> ids = seg::present_labels(labels);
  EXPECT_EQ(ids.size(), skeleton.bones.size());
  std::vector<seg::LabelSurfaceSummary> sums;
  Timer timer;
  const std::vector<TriMesh> meshes = seg::label_surfaces(labels, ids, {}, &sums);
  t.seconds = timer.seconds();
  long samples = 0;
  std::printf("%s %s: bone, mean / rms / Hausdorff (mm), triangles\n", pose.c_str(), kind.c_str());
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const int b = skeleton.bone_with_label(ids[i]);
    EXPECT_GE(b, 0) << "label " << ids[i] << " is not a bone";
    if (b < 0) continue;
    const std::string& name = skeleton.bones[b].name;
    const seg::LabelSurfaceSummary& s = sums[i];
    EXPECT_EQ(s.status, seg::SurfaceStatus::Ok) << name << ": " << s.message;
    EXPECT_TRUE(s.closed) << name;
    EXPECT_TRUE(s.manifold) << name;
    EXPECT_TRUE(s.oriented) << name;
    EXPECT_EQ(s.self_intersections, 0) << name;
    EXPECT_EQ(s.dropped_components, 0) << name;
    if (meshes[i].F.rows() == 0) continue;
    const TriMesh truth = io::read_mesh(at("truth/bones/" + pose + "/" + kind + "/" + name + ".obj"));
    const mesh::SurfaceDistance d = mesh::surface_distance(meshes[i], truth);
    std::printf("  %-11s %.3f / %.3f / %.3f  %6d\n", name.c_str(), d.mean, d.rms, d.hausdorff,
                s.faces);
    EXPECT_LE(d.mean, 0.15) << pose << " " << kind << " " << name;
    const long n = d.a_to_b.samples + d.b_to_a.samples;
    t.pooled_mean += d.mean * n;
    samples += n;
    t.hausdorff = std::max(t.hausdorff, d.hausdorff);
    if (d.mean > t.worst_mean) t.worst_mean = d.mean, t.worst_bone = name;
    t.triangles += s.faces;
    ++t.bones;
  }
  if (samples) t.pooled_mean /= samples;
  std::printf("%s %s: %d bones, %ld triangles, %.1f s; mean %.3f mm (worst %s %.3f), Hausdorff %.3f mm\n",
              pose.c_str(), kind.c_str(), t.bones, t.triangles, t.seconds, t.pooled_mean,
              t.worst_bone.c_str(), t.worst_mean, t.hausdorff);
  testing::Test::RecordProperty("triangles", std::to_string(t.triangles));
  testing::Test::RecordProperty("mean_mm", std::to_string(t.pooled_mean));
  testing::Test::RecordProperty("hausdorff_mm", std::to_string(t.hausdorff));
  testing::Test::RecordProperty("seconds", std::to_string(t.seconds));
  return t;
}
}  // namespace

TEST(HsurfOnTruthLabels, NeutralFullBonesWithin015mm) {
  const Totals t = mesh_and_compare("p00", "full");
  EXPECT_EQ(t.bones, 27);
  // The whole skeleton "on the order of" the paper's 155,450 triangles (23 bones).
  EXPECT_GT(t.triangles, 100000);
  EXPECT_LT(t.triangles, 250000);
  // Hausdorff is bounded by the voxel grid (half a voxel where a surface runs along it).
  EXPECT_LT(t.hausdorff, 0.5);
}

TEST(HsurfOnTruthLabels, NeutralCancellousBonesWithin015mm) {
  const Totals t = mesh_and_compare("p00", "cancellous");
  EXPECT_EQ(t.bones, 27);
  EXPECT_LT(t.hausdorff, 0.5);
}

TEST(HsurfOnTruthLabels, PosedCancellousBonesWithin015mm) {
  const Totals t = mesh_and_compare("p01", "cancellous");
  EXPECT_EQ(t.bones, 27);
  EXPECT_LT(t.hausdorff, 0.5);
}

TEST(HsurfOnTruthLabels, ParallelRunsGiveIdenticalMeshes) {
  // 27 bones meshed concurrently, twice: bit-identical (each bone meshes sequentially with
  // its own mesher state; the thread that runs it must not matter).
  const Volume labels = io::read_volume(at("truth/seg/p01-cancellous.nii.gz"));
  const std::vector<int> ids = seg::present_labels(labels);
  const std::vector<TriMesh> a = seg::label_surfaces(labels, ids);
  const std::vector<TriMesh> b = seg::label_surfaces(labels, ids);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(a[i].V == b[i].V) << "label " << ids[i];
    EXPECT_TRUE(a[i].F == b[i].F) << "label " << ids[i];
  }
}
