#include <gtest/gtest.h>

#include "hand/core/error.h"
#include "hand/skin/lbs.h"
#include "hand/skin/skin_weights.h"
#include "sim/box_fixture.h"
#include "test_util.h"

using namespace hand;

namespace {

// A 16 mm bar whose weights blend three bones: 0 at x = 0, 1 at x = 16, 2 along the
// bottom edge of the middle (so that some vertices have three weights).
struct Bar {
  test::Box box = test::make_box(16, 2, 2, 1.0);
  skin::SkinWeights w;
  Bar() {
    std::vector<skin::BoneConstraint> c;
    for (int k = 0; k <= 2; ++k)
      for (int j = 0; j <= 2; ++j) {
        c.push_back({box.vertex(0, j, k), 0, Eigen::Vector3d::Zero(), false});
        c.push_back({box.vertex(16, j, k), 1, Eigen::Vector3d::Zero(), false});
      }
    c.push_back({box.vertex(8, 0, 0), 2, Eigen::Vector3d::Zero(), false});
    w = skin::harmonic_bone_weights(box.V, box.T, c, 3, skin::WeightOptions(), nullptr);
  }
};

Eigen::Isometry3d motion(double deg, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  M.linear() = Eigen::AngleAxisd(deg * M_PI / 180, axis.normalized()).toRotationMatrix();
  M.translation() = t;
  return M;
}

}  // namespace

TEST(Lbs, NeutralPoseIsTheIdentity) {
  const Bar bar;
  const Eigen::MatrixXd X =
      skin::lbs(bar.box.V, bar.w, std::vector<Eigen::Isometry3d>(3, Eigen::Isometry3d::Identity()));
  EXPECT_LT((X - bar.box.V).cwiseAbs().maxCoeff(), 1e-14);
}

TEST(Lbs, OneMotionOfEveryBoneIsThatMotion) {
  const Bar bar;
  const Eigen::Isometry3d M = motion(37, {1, 2, 3}, {5, -4, 12});
  const Eigen::MatrixXd X = skin::lbs(bar.box.V, bar.w, std::vector<Eigen::Isometry3d>(3, M));
  const Eigen::MatrixXd expected =
      ((M.linear() * bar.box.V.transpose()).colwise() + M.translation()).transpose();
  EXPECT_LT((X - expected).cwiseAbs().maxCoeff(), 1e-12);  // coordinates up to 20 mm
}

TEST(Lbs, TranslationsBlendByWeight) {
  const Bar bar;
  const Eigen::Vector3d d(0, 0, 3);
  std::vector<Eigen::Isometry3d> M(3, Eigen::Isometry3d::Identity());
  M[1].translation() = d;
  const Eigen::MatrixXd X = skin::lbs(bar.box.V, bar.w, M);
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    EXPECT_LT((X.row(i) - bar.box.V.row(i) - bar.w.W.coeff(i, 1) * d.transpose()).norm(), 1e-14)
        << i;
}

TEST(Lbs, EmptyRowKeepsItsNeutralPosition) {
  skin::SkinWeights w;
  w.W.resize(1, 1);
  const Eigen::MatrixXd V = Eigen::RowVector3d(1, 2, 3);
  EXPECT_EQ(skin::lbs(V, w, {motion(10, {0, 0, 1}, {1, 1, 1})}), V);
}

TEST(Lbs, SizesMustAgree) {
  const Bar bar;
  EXPECT_THROW(skin::lbs(bar.box.V, bar.w, std::vector<Eigen::Isometry3d>(2)), Error);
  EXPECT_THROW(skin::lbs(bar.box.V.topRows(3), bar.w, std::vector<Eigen::Isometry3d>(3)), Error);
}
