// Checks of the subject that hphantom --bones wrote from the MyoHand meshes (ctest fixture
// fixture.phantom_bones: 3 poses at 1 mm, no pictures). Skipped when ../shared/data/myohand
// is absent; the fixture then writes nothing.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cstdio>
#include <filesystem>

#include "hand/io/json.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/voxelize.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "subject_checks.h"
#include "test_util.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {
const std::string kSubject = HAND_FIXTURE_BONES_SUBJECT;
const std::vector<std::string> kPoses = {"p00", "p01", "p02"};
std::string at(const std::string& rel) { return kSubject + "/" + rel; }
std::string myohand() {
  const std::string d = test::data_dir();
  return d.empty() || !fs::exists(d + "/myohand/placement.json") ? "" : d + "/myohand";
}
}  // namespace

// With the data present the fixture must have written the subject: a missing one fails.
#define REQUIRE_MESH_BONE_SUBJECT()                                                      \
  if (myohand().empty()) GTEST_SKIP() << "no ../shared/data/myohand: nothing to check"; \
  ASSERT_TRUE(fs::is_regular_file(at("truth/phantom.json"))) << "fixture.phantom_bones wrote no " << kSubject

TEST(PhantomMeshBones, HasTheSubjectFolderLayout) {
  REQUIRE_MESH_BONE_SUBJECT();
  test::check_subject_layout(kSubject, kPoses, false);
}

TEST(PhantomMeshBones, TruthMeshesAreTheTransformedNeutralMeshes) {
  REQUIRE_MESH_BONE_SUBJECT();
  test::check_truth_meshes_follow_transforms(kSubject, kPoses);
}

TEST(PhantomMeshBones, TruthRigForwardKinematicsGivesTheTruthTransforms) {
  REQUIRE_MESH_BONE_SUBJECT();
  test::check_truth_rig_gives_transforms(kSubject, kPoses.size());
}

TEST(PhantomMeshBones, EverySeedAgreesWithTheTruth) {
  REQUIRE_MESH_BONE_SUBJECT();
  test::check_seeds_agree_with_truth(kSubject, kPoses);
}

// The truth full-bone label maps are the input meshes as placement.json puts them, moved
// into the phantom's world by one rigid map and into each pose by the truth transforms.
TEST(PhantomMeshBones, TruthLabelMapsAreTheInputMeshes) {
  REQUIRE_MESH_BONE_SUBJECT();
  const rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  const nlohmann::json info = io::read_json(at("truth/phantom.json"));
  const nlohmann::json& mb = info["mesh_bones"];
  Eigen::Matrix4d W;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) W(r, c) = mb["world_from_placement"][r][c].get<double>();
  const Eigen::Matrix3d R = W.topLeftCorner<3, 3>();
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-9);
  // Each bone's input mesh, found by its file, placed as placement.json says, then by W.
  const nlohmann::json P = io::read_json(myohand() + "/placement.json");
  std::vector<TriMesh> neutral(s.bones.size());
  std::vector<char> closed(s.bones.size(), 0);
  for (const auto& [name, e] : P["bones"].items()) {
    const std::string file = (fs::path(myohand()) / e["file"].get<std::string>()).string();
    int b = -1;
    for (std::size_t k = 0; k < s.bones.size(); ++k)
      if (mb["bones"][s.bones[k].name]["file"] == file) b = static_cast<int>(k);
    ASSERT_GE(b, 0) << file << " is no bone's mesh in truth/phantom.json";
    TriMesh m = io::read_mesh(file);
    Eigen::Matrix4d T;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) T(r, c) = e["to_hand_frame"][r][c].get<double>();
    const Eigen::Matrix4d M = W * T;
    m.V = ((e["scale_to_mm"].get<double>() * m.V) * M.topLeftCorner<3, 3>().transpose()).rowwise() +
          M.topRightCorner<3, 1>().transpose();
    closed[b] = mesh::mesh_stats(m.V, m.F).closed;  // voxelize needs a closed mesh
    neutral[b] = std::move(m);
  }
  const rig::PoseTransforms T = rig::load_transforms(at("truth/transforms.json"));
  for (const auto& p : kPoses) {
    const Volume labels = io::read_volume(at("truth/seg/" + p + "-full.nii.gz"));
    std::vector<TriMesh> posed(s.bones.size());
    for (std::size_t b = 0; b < s.bones.size(); ++b) {
      if (!closed[b]) continue;
      const rig::Rigid& M = T.poses.at(p).at(s.bones[b].name);
      posed[b] = neutral[b];
      posed[b].V = ((neutral[b].V * M.linear().transpose()).rowwise() + M.translation().transpose()).eval();
    }
    const test::BoneDice d = test::bone_dice(s, labels, posed);
    std::printf("%s: Dice of the voxelised input meshes vs the truth full label map: all %.4f, worst %.4f (%s)\n",
                p.c_str(), d.all, d.worst, d.worst_bone.c_str());
    EXPECT_GE(d.all, 0.97) << p;
    for (std::size_t b = 0; b < s.bones.size(); ++b) {
      const float l = static_cast<float>(s.bones[b].label);
      EXPECT_GT(std::count(labels.data.begin(), labels.data.end(), l), 0) << p << ": no voxels of " << s.bones[b].name;
      if (closed[b]) {
        EXPECT_GE(d.per_bone[b], 0.95) << p << " " << s.bones[b].name;
      }
    }
  }
}

// The truth rig's centres of the finger and thumb joints lie inside the parent's head, as
// measured from the real mesh (sphere fit to its distal end), not in the gap or the child.
TEST(PhantomMeshBones, JointCentresLieInTheParentsHead) {
  REQUIRE_MESH_BONE_SUBJECT();
  const rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  const rig::Rig rig = rig::load_rig(at("truth/rig.json"));
  int checked = 0;
  for (const auto& j : rig.joints) {
    const bool long_parent = j.parent.rfind("mc", 0) == 0 || j.parent.rfind("prox", 0) == 0 || j.parent.rfind("mid", 0) == 0;
    if (j.dofs == 0 || !long_parent) continue;
    // A one-voxel grid at the centre: voxelize marks it when the centre is inside the mesh.
    Volume at_centre(Eigen::Vector3i::Ones(), Eigen::Vector3d::Constant(0.1));
    at_centre.origin = j.center;
    EXPECT_EQ(mesh::voxelize(io::read_mesh(at("truth/bones/p00/full/" + j.parent + ".obj")), at_centre), 1u)
        << j.name << ": centre not inside " << j.parent;
    at_centre.data[0] = 0;
    EXPECT_EQ(mesh::voxelize(io::read_mesh(at("truth/bones/p00/full/" + j.child + ".obj")), at_centre), 0u)
        << j.name << ": centre inside the child " << j.child;
    ++checked;
  }
  EXPECT_EQ(checked, 14);  // 5 MP, 4 PIP, 4 DIP and the thumb's IP
}
