#pragma once
// Self-consistency checks of a subject folder that hphantom wrote, shared by the tests of
// the procedural fixture (test_subject.cpp) and of the mesh-bone one (test_mesh_bones.cpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "hand/io/csv.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/voxelize.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::test {

/// Every file of the DESIGN.md layout for `poses` (mri PNGs when `pictures`), every bone's
/// truth meshes, and nothing staged left next to the subject.
inline void check_subject_layout(const std::string& subject, const std::vector<std::string>& poses,
                                 bool pictures) {
  namespace fs = std::filesystem;
  auto at = [&](const std::string& rel) { return subject + "/" + rel; };
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  ASSERT_EQ(s.bones.size(), 27u);
  for (const char* f : {"skin/neutral.obj", "skin/neutral.ply", "truth/rig.json", "truth/transforms.json",
                        "truth/angles.csv", "truth/phantom.json"})
    EXPECT_TRUE(fs::is_regular_file(at(f))) << f;
  for (const auto& P : poses) {
    for (const std::string& f : {"mri/" + P + ".nii.gz", "seeds/" + P + ".nii.gz",
                                 "truth/seg/" + P + "-cancellous.nii.gz", "truth/seg/" + P + "-full.nii.gz",
                                 "truth/tissue/" + P + ".nii.gz", "truth/skin/" + P + ".obj"})
      EXPECT_TRUE(fs::is_regular_file(at(f))) << f;
    EXPECT_EQ(fs::is_regular_file(at("mri/" + P + ".png")), pictures) << P << ".png";
    for (const auto& b : s.bones)
      for (const char* kind : {"full", "cancellous"})
        EXPECT_TRUE(fs::is_regular_file(at("truth/bones/" + P + "/" + kind + "/" + b.name + ".obj")))
            << P << " " << kind << " " << b.name;
  }
  for (const auto& e : fs::directory_iterator(fs::path(subject).parent_path()))
    EXPECT_NE(e.path().filename().string().rfind(".tmp-", 0), 0u) << e.path();
}

/// Truth transforms applied to the neutral truth meshes give each pose's truth meshes.
inline void check_truth_meshes_follow_transforms(const std::string& subject,
                                                 const std::vector<std::string>& poses) {
  auto at = [&](const std::string& rel) { return subject + "/" + rel; };
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  rig::PoseTransforms T = rig::load_transforms(at("truth/transforms.json"));
  ASSERT_EQ(T.poses.size(), poses.size());
  double worst = 0;
  for (const auto& p : poses)
    for (const auto& b : s.bones)
      for (const std::string kind : {"full", "cancellous"}) {
        TriMesh neutral = io::read_mesh(at("truth/bones/p00/" + kind + "/" + b.name + ".obj"));
        TriMesh posed = io::read_mesh(at("truth/bones/" + p + "/" + kind + "/" + b.name + ".obj"));
        ASSERT_EQ(neutral.F, posed.F) << "connectivity of " << b.name << " in " << p;
        const rig::Rigid& M = T.poses.at(p).at(b.name);
        for (int i = 0; i < neutral.V.rows(); ++i)
          worst = std::max(worst, (M * Eigen::Vector3d(neutral.V.row(i)) - Eigen::Vector3d(posed.V.row(i))).norm());
      }
  EXPECT_LT(worst, 1e-4);  // mm; what the OBJ text keeps
}

/// The truth rig's forward kinematics at truth/angles.csv gives truth/transforms.json.
inline void check_truth_rig_gives_transforms(const std::string& subject, std::size_t poses) {
  auto at = [&](const std::string& rel) { return subject + "/" + rel; };
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  rig::Rig rig = rig::load_rig(at("truth/rig.json"));
  rig::PoseTransforms T = rig::load_transforms(at("truth/transforms.json"));
  io::CsvTable angles = io::read_csv(at("truth/angles.csv"));
  ASSERT_EQ(angles.rows.size(), poses);
  ASSERT_EQ(angles.header.size(), 24u);  // pose + 23 DOFs
  const std::string root = s.bones[s.root()].name;
  for (const auto& row : angles.rows) {
    rig::Angles q;
    for (std::size_t c = 1; c < row.size(); ++c) q[angles.header[c]] = std::stod(row[c]);
    const auto& pose = T.poses.at(row[0]);
    std::vector<rig::Rigid> fk = rig::forward_kinematics(s, rig, q, pose.at(root));
    for (std::size_t b = 0; b < s.bones.size(); ++b) {
      const rig::Rigid& want = pose.at(s.bones[b].name);
      EXPECT_LT((fk[b].matrix() - want.matrix()).cwiseAbs().maxCoeff(), 1e-9) << row[0] << " " << s.bones[b].name;
    }
  }
}

/// Per bone, Dice of the voxels of label maps against meshes voxelised on the same grid.
struct BoneDice {
  double all = 0, worst = 1;  ///< all bones pooled; the worst bone
  std::string worst_bone;
  std::vector<double> per_bone;  ///< like skeleton.bones (1 for bones without a mesh)
};
inline BoneDice bone_dice(const rig::Skeleton& s, const Volume& labels, const std::vector<TriMesh>& meshes) {
  Volume vox = labels;
  std::fill(vox.data.begin(), vox.data.end(), 0.f);
  for (std::size_t b = 0; b < s.bones.size(); ++b)
    if (meshes[b].F.rows() > 0) mesh::voxelize(meshes[b], vox, static_cast<float>(s.bones[b].label));
  BoneDice r;
  std::size_t agree = 0, sum = 0;
  for (std::size_t b = 0; b < s.bones.size(); ++b) {
    if (meshes[b].F.rows() == 0) {
      r.per_bone.push_back(1);
      continue;
    }
    const float l = static_cast<float>(s.bones[b].label);
    const double d = mesh::dice(labels, l, vox, l);
    r.per_bone.push_back(d);
    if (d < r.worst) r.worst = d, r.worst_bone = s.bones[b].name;
    for (std::size_t v = 0; v < labels.size(); ++v) {
      const bool x = labels.data[v] == l, y = vox.data[v] == l;
      agree += x && y;
      sum += x + y;
    }
  }
  r.all = sum ? 2.0 * agree / sum : 1.0;
  return r;
}

/// Every seed voxel agrees with the truth cancellous labels, under 0.5% of voxels are seeded,
/// and every bone has seeds in every pose.
inline void check_seeds_agree_with_truth(const std::string& subject, const std::vector<std::string>& poses) {
  auto at = [&](const std::string& rel) { return subject + "/" + rel; };
  rig::Skeleton s = rig::load_skeleton(at("skeleton.json"));
  for (const auto& p : poses) {
    Volume seeds = io::read_volume(at("seeds/" + p + ".nii.gz"));
    Volume truth = io::read_volume(at("truth/seg/" + p + "-cancellous.nii.gz"));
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

}  // namespace hand::test
