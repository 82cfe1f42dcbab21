#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hand/core/error.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/surface_distance.h"

using namespace hand;

namespace {

TriMesh sphere(double r) {
  mesh::ImplicitMeshOptions o;  // 0.5 mm facets
  return mesh::mesh_implicit([r](const Eigen::Vector3d& p) { return p.norm() - r; },
                             Eigen::Vector3d::Zero(), r + 1, o);
}

// Largest gap between a sphere of radius r and the planes of the faces of a mesh whose
// vertices lie on it: how far a point of the sphere can be from the tessellated surface.
double max_sagitta(const TriMesh& m, double r) {
  double worst = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    worst = std::max(worst, r - std::abs(n.dot(a)));
  }
  return worst;
}

}  // namespace

TEST(SurfaceDistance, PointToTriangleIsTheClosestPointOnTheFaceNotTheVertices) {
  Eigen::MatrixXd V(3, 3);
  V << 0, 0, 0, 4, 0, 0, 0, 4, 0;
  Eigen::MatrixXi F(1, 3);
  F << 0, 1, 2;
  Eigen::MatrixXd P(4, 3);
  P << 1, 1, 2,    // above the interior: 2
      2, -3, 0,    // beside edge 0-1: 3
      -3, -4, 0,   // beyond vertex 0: 5
      3, 3, 1;     // beyond the hypotenuse x + y = 4: sqrt(2 + 1)
  Eigen::VectorXd D;
  mesh::point_mesh_distances(V, F, P, D);
  EXPECT_NEAR(D[0], 2, 1e-12);
  EXPECT_NEAR(D[1], 3, 1e-12);
  EXPECT_NEAR(D[2], 5, 1e-12);
  EXPECT_NEAR(D[3], std::sqrt(3.0), 1e-12);
}

TEST(SurfaceDistance, MeshAgainstItselfIsZero) {
  const TriMesh s = sphere(5);
  const mesh::SurfaceDistance d = mesh::surface_distance(s, s, {true});
  EXPECT_EQ(d.a_to_b.samples, s.V.rows() + s.F.rows());
  EXPECT_LT(d.hausdorff, 1e-12);
  EXPECT_LT(d.mean, 1e-12);
  EXPECT_LT(d.rms, 1e-12);
}

TEST(SurfaceDistance, ScaledSphereIsTheRadiusDifferenceAway) {
  const double r = 5, s = 1.1;
  const TriMesh a = sphere(r);
  TriMesh b = a;
  b.V *= s;
  // Vertex samples lie on the spheres; the faces they are measured against lie inside their
  // sphere by at most the sagitta, so every distance is within it of r (s - 1).
  const double tol = std::max(max_sagitta(a, r), max_sagitta(b, s * r));
  ASSERT_LT(tol, 0.05);  // small against the 0.5 mm measured
  const mesh::SurfaceDistance d = mesh::surface_distance(a, b);
  const double want = (s - 1) * r;
  EXPECT_NEAR(d.mean, want, tol);
  EXPECT_NEAR(d.rms, want, tol);
  EXPECT_NEAR(d.hausdorff, want, tol);
  EXPECT_NEAR(d.a_to_b.mean, want, tol);
  EXPECT_NEAR(d.b_to_a.mean, want, tol);
  EXPECT_EQ(d.a_to_b.samples, a.V.rows());
  EXPECT_EQ(d.b_to_a.samples, b.V.rows());
  // Symmetric pooling: the mean of all samples of both sides.
  const double n = d.a_to_b.samples + d.b_to_a.samples;
  EXPECT_NEAR(d.mean, (d.a_to_b.mean * d.a_to_b.samples + d.b_to_a.mean * d.b_to_a.samples) / n, 1e-12);
}

TEST(SurfaceDistance, HausdorffSeesAnOutlierThatTheMeanHides) {
  TriMesh a = sphere(5);
  TriMesh b = a;
  b.V.row(0) *= 1.2;  // one vertex pulled out by 1 mm
  const mesh::SurfaceDistance d = mesh::surface_distance(a, b);
  EXPECT_NEAR(d.hausdorff, 1.0, 0.02);
  EXPECT_LT(d.mean, 0.01);
}

TEST(SurfaceDistance, RejectsMeshesWithoutFaces) {
  TriMesh a = sphere(3), empty;
  empty.V = a.V;
  empty.F.resize(0, 3);
  EXPECT_THROW(mesh::surface_distance(a, empty), Error);
  EXPECT_THROW(mesh::surface_distance(empty, a), Error);
  Eigen::MatrixXd P(1, 3);
  P << 0, 0, NAN;
  Eigen::VectorXd D;
  EXPECT_THROW(mesh::point_mesh_distances(a.V, a.F, P, D), Error);
}
