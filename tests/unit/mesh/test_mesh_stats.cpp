#include <gtest/gtest.h>

#include "hand/mesh/mesh_stats.h"

using namespace hand;

namespace {
// Unit cube [0,1]^3, 12 triangles, outward normals.
void cube(Eigen::MatrixXd& V, Eigen::MatrixXi& F, double shift = 0) {
  V.resize(8, 3);
  for (int i = 0; i < 8; ++i) V.row(i) << (i & 1) + shift, (i >> 1 & 1) + shift, (i >> 2 & 1) + shift;
  F.resize(12, 3);
  F << 0, 2, 1, 1, 2, 3,  // z = 0
      4, 5, 6, 5, 7, 6,   // z = 1
      0, 1, 4, 1, 5, 4,   // y = 0
      2, 6, 3, 3, 6, 7,   // y = 1
      0, 4, 2, 2, 4, 6,   // x = 0
      1, 3, 5, 3, 7, 5;   // x = 1
}
}  // namespace

TEST(MeshStats, ClosedCube) {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  cube(V, F);
  mesh::MeshStats s = mesh::mesh_stats(V, F);
  EXPECT_TRUE(s.closed);
  EXPECT_TRUE(s.manifold);
  EXPECT_TRUE(s.oriented);
  EXPECT_EQ(s.euler, 2);
  EXPECT_EQ(s.components, 1);
  EXPECT_NEAR(s.volume, 1.0, 1e-12);
  EXPECT_NEAR(s.area, 6.0, 1e-12);
  EXPECT_NEAR(s.max_edge, std::sqrt(2.0), 1e-12);
}

TEST(MeshStats, OpenAndFlipped) {
  Eigen::MatrixXd V;
  Eigen::MatrixXi F;
  cube(V, F);
  Eigen::MatrixXi open = F.topRows(11);
  mesh::MeshStats s = mesh::mesh_stats(V, open);
  EXPECT_FALSE(s.closed);
  EXPECT_EQ(s.boundary_edges, 3);
  F.row(0) << 0, 1, 2;  // reversed
  s = mesh::mesh_stats(V, F);
  EXPECT_TRUE(s.manifold);
  EXPECT_FALSE(s.oriented);
  EXPECT_EQ(s.misoriented_edges, 3);
}

TEST(MeshStats, NonManifoldEdgeAndVertex) {
  Eigen::MatrixXd V(5, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1;
  Eigen::MatrixXi F(3, 3);
  F << 0, 1, 2, 1, 0, 3, 0, 1, 4;  // three faces on edge 0-1
  EXPECT_EQ(mesh::mesh_stats(V, F).nonmanifold_edges, 1);
  // Two cubes touching at one corner: a non-manifold vertex.
  Eigen::MatrixXd V1, V2;
  Eigen::MatrixXi F1, F2;
  cube(V1, F1);
  cube(V2, F2, 1.0);
  Eigen::MatrixXd VV(15, 3);
  VV << V1, V2.bottomRows(7);
  Eigen::MatrixXi FF(24, 3);
  Eigen::MatrixXi F2m = F2.array() + 7;  // vertex 0 of the second cube is vertex 7 of the first
  for (int f = 0; f < 12; ++f)
    for (int k = 0; k < 3; ++k)
      if (F2(f, k) == 0) F2m(f, k) = 7;
  FF << F1, F2m;
  mesh::MeshStats s = mesh::mesh_stats(VV, FF);
  EXPECT_TRUE(s.closed);
  EXPECT_EQ(s.nonmanifold_vertices, 1);
  EXPECT_FALSE(s.manifold);
  EXPECT_EQ(s.components, 1);
}

TEST(MeshStats, SelfIntersections) {
  Eigen::MatrixXd V1, V2;
  Eigen::MatrixXi F1, F2;
  cube(V1, F1);
  EXPECT_EQ(mesh::count_self_intersections(V1, F1), 0);
  cube(V2, F2, 0.5);  // overlapping second cube
  Eigen::MatrixXd V(16, 3);
  V << V1, V2;
  Eigen::MatrixXi F(24, 3);
  F << F1, (F2.array() + 8).matrix();
  EXPECT_GT(mesh::count_self_intersections(V, F), 0);
  EXPECT_EQ(mesh::count_self_intersections(V, F, 2), 2);
}
