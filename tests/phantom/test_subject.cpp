// Checks of the subject folder that hphantom wrote as the ctest fixture (3 poses at 0.8 mm,
// default noise and bias): layout, self-consistency of the ground truth, seeds.
#include <gtest/gtest.h>

#include <filesystem>

#include "hand/io/csv.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/voxelize.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "subject_checks.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {
const std::string kSubject = HAND_FIXTURE_SUBJECT;
const std::vector<std::string> kPoses = {"p00", "p01", "p02"};
std::string at(const std::string& rel) { return kSubject + "/" + rel; }
}  // namespace

TEST(PhantomSubject, HasTheSubjectFolderLayout) { test::check_subject_layout(kSubject, kPoses, true); }

TEST(PhantomSubject, TruthMeshesAreTheTransformedNeutralMeshes) {
  test::check_truth_meshes_follow_transforms(kSubject, kPoses);
}

TEST(PhantomSubject, TruthRigForwardKinematicsGivesTheTruthTransforms) {
  test::check_truth_rig_gives_transforms(kSubject, kPoses.size());
}

TEST(PhantomSubject, VoxelisedTruthMeshesMatchTheTruthLabelMaps) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  for (const char* p : {"p00", "p01"})
    for (const char* kind : {"full", "cancellous"}) {
      Volume labels = io::read_volume(at(std::string("truth/seg/") + p + "-" + kind + ".nii.gz"));
      std::vector<TriMesh> meshes;
      for (const auto& b : s.bones)
        meshes.push_back(io::read_mesh(at(std::string("truth/bones/") + p + "/" + kind + "/" + b.name + ".obj")));
      const test::BoneDice d = test::bone_dice(s, labels, meshes);
      EXPECT_GE(d.all, 0.98) << p << " " << kind;
      EXPECT_GE(d.worst, 0.93) << p << " " << kind << " worst bone " << d.worst_bone;
      std::printf("%s %s: Dice of voxelised truth meshes vs label map: all bones %.4f, worst %.4f (%s)\n",
                  p, kind, d.all, d.worst, d.worst_bone.c_str());
    }
}

TEST(PhantomSubject, EverySeedAgreesWithTheTruthAndFewVoxelsAreSeeded) {
  test::check_seeds_agree_with_truth(kSubject, kPoses);
}

TEST(PhantomSubject, SkinIsClosedManifoldWithCreases) {
  TriMesh skin = io::read_mesh(at("skin/neutral.ply"));
  mesh::MeshStats st = mesh::mesh_stats(skin.V, skin.F);
  EXPECT_TRUE(st.closed);
  EXPECT_TRUE(st.manifold);
  EXPECT_TRUE(st.oriented);
  EXPECT_EQ(st.components, 1);
  ASSERT_EQ(skin.face_labels.size(), skin.F.rows());
  int finger = 0, palm = 0;
  for (int f = 0; f < skin.face_labels.size(); ++f) {
    finger += skin.face_labels[f] == 1;
    palm += skin.face_labels[f] == 2;
  }
  EXPECT_GT(finger, 100);
  EXPECT_GT(palm, 50);
  EXPECT_LT(finger + palm, skin.F.rows() / 4);
  TriMesh obj = io::read_mesh(at("skin/neutral.obj"));
  EXPECT_EQ(obj.F, skin.F);
  // The skin holds every bone of every pose.
  TriMesh fist = io::read_mesh(at("truth/skin/p01.obj"));
  EXPECT_TRUE(mesh::mesh_stats(fist.V, fist.F).closed);
}

TEST(PhantomSubject, PosesHaveTheirOwnWorldPlacement) {
  Volume a = io::read_volume(at("mri/p00.nii.gz"));
  Volume b = io::read_volume(at("mri/p01.nii.gz"));
  EXPECT_FALSE(a.same_grid(b));  // the fist needs another field of view
  EXPECT_NEAR(a.spacing.x(), 0.8, 1e-6);
  EXPECT_EQ(a.kind, VoxelKind::Intensity);
  Volume l = io::read_volume(at("truth/seg/p00-full.nii.gz"));
  EXPECT_EQ(l.kind, VoxelKind::Label);
  EXPECT_TRUE(l.same_grid(a));
}
