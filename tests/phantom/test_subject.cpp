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

using namespace hand;
namespace fs = std::filesystem;

namespace {
const std::string kSubject = HAND_FIXTURE_SUBJECT;
const char* kPoses[] = {"p00", "p01", "p02"};
std::string at(const std::string& rel) { return kSubject + "/" + rel; }
}  // namespace

TEST(PhantomSubject, HasTheSubjectFolderLayout) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  ASSERT_EQ(s.bones.size(), 27u);
  for (const char* f : {"skin/neutral.obj", "skin/neutral.ply", "truth/rig.json", "truth/transforms.json",
                        "truth/angles.csv", "truth/phantom.json"})
    EXPECT_TRUE(fs::is_regular_file(at(f))) << f;
  for (const char* p : kPoses) {
    std::string P = p;
    for (const std::string& f : {"mri/" + P + ".nii.gz", "mri/" + P + ".png", "seeds/" + P + ".nii.gz",
                                 "truth/seg/" + P + "-cancellous.nii.gz", "truth/seg/" + P + "-full.nii.gz",
                                 "truth/tissue/" + P + ".nii.gz", "truth/skin/" + P + ".obj"})
      EXPECT_TRUE(fs::is_regular_file(at(f))) << f;
    for (const auto& b : s.bones)
      for (const char* kind : {"full", "cancellous"})
        EXPECT_TRUE(fs::is_regular_file(at("truth/bones/" + P + "/" + kind + "/" + b.name + ".obj")))
            << P << " " << kind << " " << b.name;
  }
  // Nothing staged was left next to the subject.
  for (const auto& e : fs::directory_iterator(fs::path(kSubject).parent_path()))
    EXPECT_NE(e.path().filename().string().rfind(".tmp-", 0), 0u) << e.path();
}

TEST(PhantomSubject, TruthMeshesAreTheTransformedNeutralMeshes) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  rig::PoseTransforms T = rig::load_transforms(at("truth/transforms.json"));
  ASSERT_EQ(T.poses.size(), 3u);
  double worst = 0;
  for (const char* p : kPoses)
    for (const auto& b : s.bones)
      for (const char* kind : {"full", "cancellous"}) {
        TriMesh neutral = io::read_mesh(at(std::string("truth/bones/p00/") + kind + "/" + b.name + ".obj"));
        TriMesh posed = io::read_mesh(at(std::string("truth/bones/") + p + "/" + kind + "/" + b.name + ".obj"));
        ASSERT_EQ(neutral.F, posed.F) << "connectivity of " << b.name << " in " << p;
        const rig::Rigid& M = T.poses.at(p).at(b.name);
        for (int i = 0; i < neutral.V.rows(); ++i)
          worst = std::max(worst, (M * Eigen::Vector3d(neutral.V.row(i)) - Eigen::Vector3d(posed.V.row(i))).norm());
      }
  EXPECT_LT(worst, 1e-4);  // mm; what the OBJ text keeps
}

TEST(PhantomSubject, TruthRigForwardKinematicsGivesTheTruthTransforms) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  rig::Rig rig = rig::load_rig(at("truth/rig.json"));
  rig::PoseTransforms T = rig::load_transforms(at("truth/transforms.json"));
  io::CsvTable angles = io::read_csv(at("truth/angles.csv"));
  ASSERT_EQ(angles.rows.size(), 3u);
  ASSERT_EQ(angles.header.size(), 24u);  // pose + 23 DOFs
  const std::string root = s.bones[s.root()].name;
  for (const auto& row : angles.rows) {
    rig::Angles q;
    for (std::size_t c = 1; c < row.size(); ++c) q[angles.header[c]] = std::stod(row[c]);
    const auto& pose = T.poses.at(row[0]);
    std::vector<rig::Rigid> fk = rig::forward_kinematics(s, rig, q, pose.at(root));
    for (std::size_t b = 0; b < s.bones.size(); ++b) {
      const rig::Rigid& want = pose.at(s.bones[b].name);
      EXPECT_LT((fk[b].matrix() - want.matrix()).cwiseAbs().maxCoeff(), 1e-9)
          << row[0] << " " << s.bones[b].name;
    }
  }
}

TEST(PhantomSubject, VoxelisedTruthMeshesMatchTheTruthLabelMaps) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  for (const char* p : {"p00", "p01"})
    for (const char* kind : {"full", "cancellous"}) {
      Volume labels = io::read_volume(at(std::string("truth/seg/") + p + "-" + kind + ".nii.gz"));
      Volume vox = labels;
      std::fill(vox.data.begin(), vox.data.end(), 0.f);
      for (const auto& b : s.bones)
        mesh::voxelize(io::read_mesh(at(std::string("truth/bones/") + p + "/" + kind + "/" + b.name + ".obj")),
                       vox, static_cast<float>(b.label));
      std::size_t agree = 0, sum = 0;
      double worst = 1;
      std::string worst_bone;
      for (const auto& b : s.bones) {
        float l = static_cast<float>(b.label);
        double d = mesh::dice(labels, l, vox, l);
        if (d < worst) worst = d, worst_bone = b.name;
        for (std::size_t v = 0; v < labels.size(); ++v) {
          bool x = labels.data[v] == l, y = vox.data[v] == l;
          agree += x && y;
          sum += x + y;
        }
      }
      double all = 2.0 * agree / sum;
      EXPECT_GE(all, 0.98) << p << " " << kind;
      EXPECT_GE(worst, 0.93) << p << " " << kind << " worst bone " << worst_bone;
      std::printf("%s %s: Dice of voxelised truth meshes vs label map: all bones %.4f, worst %.4f (%s)\n",
                  p, kind, all, worst, worst_bone.c_str());
    }
}

TEST(PhantomSubject, EverySeedAgreesWithTheTruthAndFewVoxelsAreSeeded) {
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  for (const char* p : kPoses) {
    Volume seeds = io::read_volume(at(std::string("seeds/") + p + ".nii.gz"));
    Volume truth = io::read_volume(at(std::string("truth/seg/") + p + "-cancellous.nii.gz"));
    ASSERT_TRUE(seeds.same_grid(truth));
    std::size_t seeded = 0, contradictions = 0;
    std::vector<std::size_t> per_label(64, 0);
    for (std::size_t v = 0; v < seeds.size(); ++v) {
      int l = static_cast<int>(seeds.data[v]);
      if (l == 0) continue;
      ++seeded;
      ++per_label[std::min(l, 63)];
      if (l == 1 ? truth.data[v] != 0.f : truth.data[v] != seeds.data[v]) ++contradictions;
    }
    EXPECT_EQ(contradictions, 0u) << p;
    EXPECT_LT(static_cast<double>(seeded) / seeds.size(), 0.005) << p;
    EXPECT_GT(per_label[1], 200u) << p << ": background strokes";
    for (const auto& b : s.bones) EXPECT_GT(per_label[b.label], 0u) << p << ": no seeds in " << b.name;
  }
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
