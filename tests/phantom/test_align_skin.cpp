// The optical skin moved off the scan by a known motion (2 deg, 1.4 mm) and fitted back onto
// the fixture's neutral scan (0.8 mm voxels) by reg::align_skin: every vertex returns to its
// place.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/reg/align_skin.h"

using namespace hand;

TEST(AlignSkin, RecoversAKnownMotionOfTheSkin) {
  const std::string s = HAND_FIXTURE_SUBJECT;
  const TriMesh skin = io::read_mesh(s + "/skin/neutral.obj");
  const Volume mri = io::read_volume(s + "/mri/p00.nii.gz");
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d c = skin.V.colwise().mean();
  M.translate(c + Eigen::Vector3d(1.0, 0.8, -0.6));
  M.rotate(Eigen::AngleAxisd(2.0 * M_PI / 180, Eigen::Vector3d(0.3, 0.2, 1).normalized()));
  M.translate(-c);
  TriMesh moved = skin;
  moved.V = (skin.V * M.linear().transpose()).rowwise() + M.translation().transpose();
  reg::SkinAlignSummary sum;
  const Eigen::Isometry3d T = reg::align_skin(moved, mri, reg::SkinAlignOptions(), "moved skin", &sum);
  const Eigen::MatrixXd back = (moved.V * T.linear().transpose()).rowwise() + T.translation().transpose();
  const Eigen::VectorXd err = (back - skin.V).rowwise().norm();
  std::printf("align: %d scan faces, rotation %.3f deg, mean error %.4f mm, max %.4f mm, distance %.3f -> %.3f mm\n",
              sum.scan_skin_faces, sum.rotation_deg, err.mean(), err.maxCoeff(), sum.mean_before_mm, sum.mean_after_mm);
  // Measured: rotation 1.997 deg, vertex error mean 0.037 mm, max 0.043 mm.
  EXPECT_NEAR(sum.rotation_deg, 2.0, 0.01);
  EXPECT_LT(err.mean(), 0.055);
  EXPECT_LT(err.maxCoeff(), 0.065);
  EXPECT_LT(sum.mean_after_mm, sum.mean_before_mm);
}
