#include <gtest/gtest.h>

#include <random>

#include "hand/core/error.h"
#include "hand/skin/skin_weights.h"
#include "sim/box_fixture.h"
#include "skin/tet_locator.h"
#include "test_util.h"

using namespace hand;
using skin::BoneConstraint;

namespace {

// A 16 x 4 x 4 mm bar of 1 mm cubes along x.
test::Box bar() { return test::make_box(16, 4, 4, 1.0); }

// Bone 0 on the end x = 0, bone 1 on the end x = 16: whole faces, or (patch) the 3 x 3
// vertices in the middle of each face, a bone smaller than the bar's section.
std::vector<BoneConstraint> end_bones(const test::Box& b, bool patch) {
  std::vector<BoneConstraint> c;
  for (int k = 0; k <= b.nz; ++k)
    for (int j = 0; j <= b.ny; ++j) {
      if (patch && (std::abs(2 * j - b.ny) > 2 || std::abs(2 * k - b.nz) > 2)) continue;
      c.push_back({b.vertex(0, j, k), 0, b.V.row(b.vertex(0, j, k)).transpose(), false});
      c.push_back({b.vertex(b.nx, j, k), 1, b.V.row(b.vertex(b.nx, j, k)).transpose(), false});
    }
  return c;
}

skin::WeightOptions all_weights() {
  skin::WeightOptions o;
  o.max_influences = 0;
  return o;
}

double weight(const skin::SkinWeights& w, Eigen::Index i, Eigen::Index bone) {
  return w.W.coeff(i, bone);
}

void expect_partition_of_unity(const skin::WeightMatrix& W) {
  for (Eigen::Index i = 0; i < W.rows(); ++i) {
    double sum = 0;
    for (skin::WeightMatrix::InnerIterator it(W, i); it; ++it) {
      EXPECT_GE(it.value(), 0.0) << "row " << i;
      EXPECT_LE(it.value(), 1.0) << "row " << i;
      sum += it.value();
    }
    EXPECT_NEAR(sum, 1.0, 1e-12) << "row " << i;
  }
}

}  // namespace

TEST(TetLaplacian, AnnihilatesConstantsAndIntegratesLinearGradients) {
  const test::Box b = bar();
  const Eigen::SparseMatrix<double> L = skin::tet_laplacian(b.V, b.T);
  EXPECT_LT((L * Eigen::VectorXd::Ones(L.rows())).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((Eigen::SparseMatrix<double>(L.transpose()) - L).norm(), 1e-12);
  // x^T L x = the integral of |grad x|^2 = the volume, 256 mm^3, for each coordinate.
  for (int d = 0; d < 3; ++d)
    EXPECT_NEAR(b.V.col(d).dot(L * b.V.col(d)), 256.0, 1e-9) << "axis " << d;
}

TEST(TetLaplacian, LeavesOutAndCountsFlatTets) {
  Eigen::MatrixXd V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;  // four points in a plane
  Eigen::MatrixXi T(1, 4);
  T << 0, 1, 2, 3;
  int degenerate = -1;
  EXPECT_EQ(skin::tet_laplacian(V, T, &degenerate).norm(), 0.0);
  EXPECT_EQ(degenerate, 1);
}

TEST(HarmonicWeights, WholeEndFacesGiveTheLinearRamp) {
  // P1 elements reproduce the exact solution, w1 = x / 16, to the solver's precision.
  const test::Box b = bar();
  skin::WeightSummary s;
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, false), 2, all_weights(), &s);
  for (Eigen::Index i = 0; i < b.V.rows(); ++i)
    EXPECT_NEAR(weight(w, i, 1), b.V(i, 0) / 16, 1e-12) << i;
  EXPECT_EQ(s.bones_solved, 2);
  EXPECT_EQ(s.free + s.constrained, b.V.rows());
  EXPECT_EQ(s.unreached, 0);
}

TEST(HarmonicWeights, PartitionOfUnityInZeroOne) {
  const test::Box b = bar();
  skin::WeightSummary s;
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), &s);
  expect_partition_of_unity(w.W);
  EXPECT_LT(s.max_sum_error, 1e-12);
  // The Kuhn cubes have no obtuse dihedral angle: L is an M-matrix, no undershoot.
  EXPECT_GE(s.min_raw, -1e-14);
  EXPECT_LE(s.max_raw, 1 + 1e-14);
}

TEST(HarmonicWeights, ConstrainedVertexHasItsBoneOnly) {
  const test::Box b = bar();
  const std::vector<BoneConstraint> c = end_bones(b, true);
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, c, 3, skin::WeightOptions(), nullptr);
  for (const BoneConstraint& k : c) {
    EXPECT_EQ(weight(w, k.vertex, k.bone), 1.0);
    EXPECT_EQ(w.W.row(k.vertex).nonZeros(), 1);
  }
}

TEST(HarmonicWeights, BoneWeightGrowsAlongTheBar) {
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), nullptr);
  for (int i = 1; i <= b.nx; ++i)
    EXPECT_GT(weight(w, b.vertex(i, 2, 2), 1), weight(w, b.vertex(i - 1, 2, 2), 1)) << "x = " << i;
}

TEST(HarmonicWeights, HalfAtTheMiddleBySymmetry) {
  // The exact solution is 1/2 on the mid-plane x = 8; the Kuhn triangulation is symmetric
  // under the bar's central inversion but not under its mirrors, so the P1 values deviate.
  // Measured: max |w - 1/2| = 2.9e-6 over the mid-plane's 25 vertices; 1.5 x that allowed.
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), nullptr);
  EXPECT_NEAR(weight(w, b.vertex(8, 2, 2), 1), 0.5, 1e-12);  // the centre maps onto itself
  for (int k = 0; k <= b.nz; ++k)
    for (int j = 0; j <= b.ny; ++j)
      EXPECT_NEAR(weight(w, b.vertex(8, j, k), 0), 0.5, 1.5 * 2.9e-6) << j << " " << k;
}

TEST(HarmonicWeights, UndershootIsClampedAndReported) {
  // Two by two by two cubes whose centre vertex, the only free one, is moved 0.5 mm towards
  // the bottom: some of its tets get obtuse dihedral angles and a positive off-diagonal
  // L_cj; with j the only vertex of bone 1, w1 at the centre is -L_cj / L_cc < 0.
  test::Box b = test::make_box(2, 2, 2, 1.0);
  const int centre = b.vertex(1, 1, 1);
  b.V(centre, 2) -= 0.5;
  const Eigen::SparseMatrix<double> L = skin::tet_laplacian(b.V, b.T);
  int j = -1;
  for (int v = 0; v < L.rows(); ++v)
    if (v != centre && (j < 0 || L.coeff(centre, v) > L.coeff(centre, j))) j = v;
  ASSERT_GT(L.coeff(centre, j), 0.0);  // measured 0.25 at vertex (2, 1, 2)
  std::vector<BoneConstraint> c;
  for (int v = 0; v < b.V.rows(); ++v)
    if (v != centre) c.push_back({v, v == j ? 1 : 0, b.V.row(v).transpose(), false});
  skin::WeightSummary s;
  const skin::SkinWeights w = skin::harmonic_bone_weights(b.V, b.T, c, 2, all_weights(), &s);
  EXPECT_NEAR(s.min_raw, -L.coeff(centre, j) / L.coeff(centre, centre), 1e-12);  // -0.0352
  EXPECT_EQ(s.negative_vertices, 1);
  EXPECT_EQ(weight(w, centre, 0), 1.0);
  EXPECT_EQ(weight(w, centre, 1), 0.0);
}

TEST(HarmonicWeights, KeepsTheLargestInfluences) {
  // A plate with a bone along each of its four vertical corner edges.
  const test::Box b = test::make_box(8, 8, 1, 1.0);
  std::vector<BoneConstraint> c;
  for (int k = 0; k <= 1; ++k)
    for (int corner = 0; corner < 4; ++corner) {
      const int v = b.vertex(corner % 2 * 8, corner / 2 * 8, k);
      c.push_back({v, corner, b.V.row(v).transpose(), false});
    }
  skin::WeightOptions two;
  two.max_influences = 2;
  skin::WeightSummary s_all, s_two;
  const skin::SkinWeights all = skin::harmonic_bone_weights(b.V, b.T, c, 4, all_weights(), &s_all);
  const skin::SkinWeights w = skin::harmonic_bone_weights(b.V, b.T, c, 4, two, &s_two);
  EXPECT_EQ(all.W.row(b.vertex(4, 4, 0)).nonZeros(), 4);
  for (Eigen::Index i = 0; i < w.W.rows(); ++i) EXPECT_LE(w.W.row(i).nonZeros(), 2) << i;
  expect_partition_of_unity(w.W);
  EXPECT_EQ(s_all.max_dropped, 0.0);
  EXPECT_GT(s_two.max_dropped, 0.25);  // the plate's centre keeps 2 of 4 equal weights
}

TEST(HarmonicWeights, PartWithoutBonesIsUnreached) {
  // A second bar beside the first, sharing no vertex, with no constraint.
  const test::Box b = bar();
  Eigen::MatrixXd V(2 * b.V.rows(), 3);
  V << b.V, b.V.rowwise() + Eigen::RowVector3d(0, 10, 0);
  Eigen::MatrixXi T(2 * b.T.rows(), 4);
  T << b.T, b.T.array() + static_cast<int>(b.V.rows());
  skin::WeightSummary s;
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(V, T, end_bones(b, true), 2, all_weights(), &s);
  EXPECT_EQ(s.unreached, b.V.rows());
  for (Eigen::Index i = b.V.rows(); i < V.rows(); ++i) EXPECT_EQ(w.W.row(i).nonZeros(), 0) << i;
  expect_partition_of_unity(w.W.topRows(b.V.rows()));
}

TEST(HarmonicWeights, BadConstraintsAreNamed) {
  const test::Box b = bar();
  const auto run = [&](std::vector<BoneConstraint> c) {
    skin::harmonic_bone_weights(b.V, b.T, c, 2, skin::WeightOptions(), nullptr);
  };
  const Eigen::Vector3d p = Eigen::Vector3d::Zero();
  test::expect_error(
      [&] {
        run({{0, 0, p, false}, {static_cast<int>(b.V.rows()), 1, p, false}});
      },
      {"constraint 1", "vertex", "outside"});
  test::expect_error([&] { run({{0, 2, p, false}}); }, {"constraint 0", "bone 2", "outside"});
  test::expect_error([&] { run({{0, 0, p, false}, {0, 1, p, false}}); }, {"constraint 1", "twice"});
}

TEST(InterpolateWeights, ReproducesTheLinearRampInsideTets) {
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, false), 2, all_weights(), nullptr);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(0, 16), uyz(0, 4);
  Eigen::MatrixXd P(200, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) P.row(i) << ux(rng), uyz(rng), uyz(rng);
  Eigen::VectorXi tet;
  Eigen::MatrixX4d bary;
  test::locate_in_tets(b.V, b.T, P, 0.1, tet, bary);
  ASSERT_GE(bary.minCoeff(), -1e-12);  // every point inside its tet
  const skin::SkinWeights wp = skin::interpolate_weights(w, b.T, tet, bary);
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    EXPECT_NEAR(weight(wp, i, 1), P(i, 0) / 16, 1e-12) << i;
}

TEST(InterpolateWeights, AtACornerGivesThatVertexsWeights) {
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), nullptr);
  const int t = 100;
  Eigen::VectorXi tet = Eigen::VectorXi::Constant(4, t);
  const Eigen::MatrixX4d bary = Eigen::Matrix4d::Identity();
  const skin::SkinWeights wp = skin::interpolate_weights(w, b.T, tet, bary);
  for (int k = 0; k < 4; ++k)
    for (int bone = 0; bone < 2; ++bone)
      EXPECT_DOUBLE_EQ(weight(wp, k, bone), weight(w, b.T(t, k), bone));
}

TEST(InterpolateWeights, PointOutsideItsTetGetsAConvexCombination) {
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), nullptr);
  Eigen::VectorXi tet(1);
  tet << 0;
  Eigen::MatrixX4d bary(1, 4);
  bary << 1.2, -0.3, 0.05, 0.05;
  const skin::SkinWeights wp = skin::interpolate_weights(w, b.T, tet, bary);
  expect_partition_of_unity(wp.W);
  const Eigen::Vector4d l(1.2 / 1.3, 0, 0.05 / 1.3, 0.05 / 1.3);
  double expected = 0;
  for (int k = 0; k < 4; ++k) expected += l[k] * weight(w, b.T(0, k), 1);
  EXPECT_NEAR(weight(wp, 0, 1), expected, 1e-15);
}

TEST(InterpolateWeights, BadPointsAreNamed) {
  const test::Box b = bar();
  const skin::SkinWeights w =
      skin::harmonic_bone_weights(b.V, b.T, end_bones(b, true), 2, all_weights(), nullptr);
  Eigen::VectorXi tet(2);
  Eigen::MatrixX4d bary(2, 4);
  bary << 1, 0, 0, 0, 0.25, 0.25, 0.25, 0.25;
  tet << 0, static_cast<int>(b.T.rows());
  test::expect_error([&] { skin::interpolate_weights(w, b.T, tet, bary); }, {"point 1", "outside"});
  tet << 0, 1;
  bary(1, 2) = NAN;
  test::expect_error([&] { skin::interpolate_weights(w, b.T, tet, bary); },
                     {"point 1", "non-finite"});
  bary.row(1) << -1, 0, 0, 0;
  test::expect_error([&] { skin::interpolate_weights(w, b.T, tet, bary); },
                     {"point 1", "positive"});
  test::expect_error([&] { skin::interpolate_weights(w, b.T, tet, bary.topRows(1)); }, {"rows"});
}
