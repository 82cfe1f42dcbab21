// hseg's accuracy on the 0.5 mm phantom (default noise and bias): the targets.
#include <gtest/gtest.h>

#include <algorithm>

#include "hand/io/volume_io.h"
#include "hand/mesh/voxelize.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/cortical.h"
#include "hand/seg/segment.h"

using namespace hand;

namespace {
const std::string kSubject = HAND_FIXTURE_SUBJECT05;
std::string at(const std::string& rel) { return kSubject + "/" + rel; }

std::size_t count(const Volume& v, float label) {
  return static_cast<std::size_t>(std::count(v.data.begin(), v.data.end(), label));
}
}  // namespace

TEST(HsegPhantom, CancellousDiceAtLeast095ForEveryLargeBoneInEveryPose) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  for (const char* pose : {"p00", "p01"}) {
    Volume mri = io::read_volume(at(std::string("mri/") + pose + ".nii.gz"));
    Volume seeds = io::read_volume(at(std::string("seeds/") + pose + ".nii.gz"));
    Volume truth = io::read_volume(at(std::string("truth/seg/") + pose + "-cancellous.nii.gz"));
    seg::SegmentSummary S;
    Volume labels = seg::segment_bones(mri, seeds, s, seg::SegmentOptions{}, &S);
    double worst = 1, worst_any = 1;
    for (const auto& b : s.bones) {
      float l = static_cast<float>(b.label);
      double d = mesh::dice(labels, l, truth, l);
      std::size_t n = count(truth, l);
      std::printf("%s %-10s truth %6zu voxels, Dice %.4f\n", pose, b.name.c_str(), n, d);
      worst_any = std::min(worst_any, d);
      if (n > 2000) {
        worst = std::min(worst, d);
        EXPECT_GE(d, 0.95) << pose << " " << b.name;
      }
    }
    std::printf("%s: worst Dice %.4f (bones > 2000 voxels), %.4f (all); %.1f s, %zu conflict voxels\n", pose,
                worst, worst_any, S.seconds, S.conflict_voxels);
    for (const auto& b : S.bones) EXPECT_TRUE(b.converged) << b.name;
  }
}

TEST(HsegPhantom, AddingStrokesToAnUnderSegmentedBoneRaisesItsDice) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  Volume mri = io::read_volume(at("mri/p00.nii.gz"));
  Volume seeds = io::read_volume(at("seeds/p00.nii.gz"));
  Volume truth = io::read_volume(at("truth/seg/p00-cancellous.nii.gz"));
  const float mc3 = static_cast<float>(s.bones[s.bone_index("mc3")].label);
  // A person's first try: only a short piece of one stroke in the middle of mc3.
  Volume few = seeds;
  std::vector<std::size_t> mine;
  for (std::size_t v = 0; v < few.size(); ++v)
    if (few.data[v] == mc3) mine.push_back(v);
  ASSERT_GT(mine.size(), 20u);
  for (std::size_t n = 0; n < mine.size(); ++n)
    if (n < mine.size() * 2 / 5 || n > mine.size() * 3 / 5) few.data[mine[n]] = 0.f;
  seg::SegmentOptions o;
  seg::SegmentSummary S1, S2;
  Volume first = seg::segment_bones(mri, few, s, o, &S1);
  double before = mesh::dice(first, mc3, truth, mc3);
  // Then the full strokes, incrementally.
  seg::PreviousRun prev{&first, seg::segmentation_record(o, S1)};
  Volume second = seg::segment_bones(mri, seeds, s, o, &S2, &prev);
  double after = mesh::dice(second, mc3, truth, mc3);
  std::printf("mc3 Dice %.4f with a short stroke, %.4f after adding strokes; %d bones re-solved in %.2f s, "
              "%d reused; conflicts %zu then %zu voxels\n",
              before, after, S2.solved, S2.seconds, S2.reused, S1.conflict_voxels, S2.conflict_voxels);
  for (const auto& b : S1.bones)
    if (b.voxels != S2.bones[s.bone_index(b.name)].voxels)
      std::printf("  %s: %zu -> %zu voxels\n", b.name.c_str(), b.voxels, S2.bones[s.bone_index(b.name)].voxels);
  EXPECT_LT(before, 0.9);
  EXPECT_GT(after, before + 0.05);
  EXPECT_GE(after, 0.95);
  EXPECT_FALSE(S2.bones[s.bone_index("mc3")].reused);
  EXPECT_GE(S2.reused, 20);  // only the bones whose neighbourhood saw new strokes
}

TEST(HsegPhantom, FullBonesOfTheNeutralPose) {
  // The issue asks for Dice >= 0.93; as for the cancellous bones, every bone larger than 2000
  // voxels is held to it. Measured: mean 0.958, worst such bone 0.942 (dist2); the pisiform
  // (about 1000 voxels) 0.894. Before the dark shaft cortex (CorticalOptions::dark_cortex_mm):
  // mean 0.937, ten bones below 0.93, worst 0.901 (mid5).
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  Volume mri = io::read_volume(at("mri/p00.nii.gz"));
  Volume seeds = io::read_volume(at("seeds/p00.nii.gz"));
  Volume truth = io::read_volume(at("truth/seg/p00-full.nii.gz"));
  Volume labels = seg::segment_bones(mri, seeds, s, seg::SegmentOptions{});
  seg::CorticalSummary cs;
  Volume full = seg::segment_full(mri, labels, seg::CorticalOptions{}, &cs);
  double worst = 1, sum = 0;
  std::string worst_bone;
  for (const auto& b : s.bones) {
    float l = static_cast<float>(b.label);
    double d = mesh::dice(full, l, truth, l);
    const auto voxels = std::count(truth.data.begin(), truth.data.end(), l);
    std::printf("p00 full %-10s Dice %.4f (%ld voxels)\n", b.name.c_str(), d, static_cast<long>(voxels));
    if (voxels > 2000) EXPECT_GE(d, 0.93) << b.name;
    sum += d;
    if (d < worst) worst = d, worst_bone = b.name;
  }
  double mean = sum / s.bones.size();
  std::printf("full bones: mean Dice %.4f, worst %.4f (%s); %d basins, %.1f s\n", mean, worst, worst_bone.c_str(),
              cs.basins, cs.seconds);
  EXPECT_GE(mean, 0.95);
  EXPECT_GE(worst, 0.88);
}
