#include <gtest/gtest.h>

#include "hand/tet/tet_stats.h"

using namespace hand;

TEST(TetStats, RadiusRatioOfRegularAndFlatTets) {
  Eigen::Vector3d a(1, 1, 1), b(1, -1, -1), c(-1, 1, -1), d(-1, -1, 1);
  EXPECT_NEAR(tet::radius_ratio(a, b, c, d), 1.0, 1e-12);
  EXPECT_NEAR(tet::radius_ratio(a, b, c, Eigen::Vector3d(0, 0, -1 + 1e-12)), 0.0, 1e-6);
  EXPECT_NEAR(std::abs(tet::signed_volume(a, b, c, d)), 8.0 / 3.0, 1e-12);
}

TEST(TetStats, CubeOfSixTets) {
  Eigen::MatrixXd V(8, 3);
  for (int i = 0; i < 8; ++i) V.row(i) << (i & 1), (i >> 1 & 1), (i >> 2 & 1);
  // Six tets around the diagonal 0-7 (Kuhn subdivision), positively oriented.
  Eigen::MatrixXi T(6, 4);
  T << 0, 1, 3, 7, 0, 3, 2, 7, 0, 2, 6, 7, 0, 6, 4, 7, 0, 4, 5, 7, 0, 5, 1, 7;
  tet::TetStats s = tet::tet_stats(V, T);
  EXPECT_NEAR(s.volume, 1.0, 1e-12);
  EXPECT_EQ(s.inverted, 0);
  EXPECT_EQ(s.boundary_faces, 12);
  EXPECT_EQ(s.nonmanifold_faces, 0);
  EXPECT_GT(s.min_radius_ratio, 0.5);
  std::swap(T(2, 0), T(2, 1));
  s = tet::tet_stats(V, T);
  EXPECT_EQ(s.inverted, 1);
  EXPECT_EQ(s.worst_tet >= 0, true);
}
