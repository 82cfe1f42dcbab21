#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>

#include "hand/core/error.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/smooth.h"

using namespace hand;

namespace {
constexpr double kPi = 3.14159265358979323846;

auto sphere_sdf(const Eigen::Vector3d& c, double r) {
  return [c, r](const Eigen::Vector3d& p) { return (p - c).norm() - r; };
}

// FNV-1a over the bytes of V and F: equal meshes, equal hash (for cross-run comparison).
std::uint64_t mesh_hash(const TriMesh& m) {
  std::uint64_t h = 1469598103934665603ull;
  auto eat = [&h](const void* data, std::size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  eat(m.V.data(), sizeof(double) * m.V.size());
  eat(m.F.data(), sizeof(int) * m.F.size());
  return h;
}

double rms_radius_error(const Eigen::MatrixXd& V, double r) {
  return std::sqrt((V.rowwise().norm().array() - r).square().mean());
}

// Spread of the radius about its mean: the noise, without the shrinkage.
double radius_spread(const Eigen::MatrixXd& V) {
  const Eigen::ArrayXd d = V.rowwise().norm().array();
  return std::sqrt((d - d.mean()).square().mean());
}
}  // namespace

TEST(ImplicitMesh, SphereIsAccurateClosedOrientedAndDeterministic) {
  const double r = 5;
  mesh::ImplicitMeshOptions opt;  // 0.5 mm facets, 0.05 mm approximation
  mesh::ImplicitMeshSummary sum;
  const TriMesh m = mesh::mesh_implicit(sphere_sdf(Eigen::Vector3d::Zero(), r),
                                        Eigen::Vector3d::Zero(), 7, opt, &sum);
  RecordProperty("seconds", std::to_string(sum.seconds));
  RecordProperty("vertices", sum.vertices);
  RecordProperty("hash", std::to_string(mesh_hash(m)));
  ASSERT_GT(m.F.rows(), 100);
  EXPECT_EQ(sum.vertices, m.V.rows());
  EXPECT_EQ(sum.faces, m.F.rows());

  // Vertices lie on the surface (bisection to 1e-6 of the box diagonal); facets stay within
  // the approximation bound (a chord's centroid is no deeper than its circumcentre).
  const Eigen::ArrayXd dv = (m.V.rowwise().norm().array() - r).abs();
  EXPECT_LT(dv.maxCoeff(), 1e-3);
  double deepest = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::RowVector3d c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))) / 3;
    deepest = std::max(deepest, r - c.norm());
  }
  EXPECT_LE(deepest, opt.approximation_mm + 1e-6);

  const mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  EXPECT_TRUE(s.closed);
  EXPECT_TRUE(s.manifold);
  EXPECT_TRUE(s.oriented);
  EXPECT_EQ(s.components, 1);
  EXPECT_EQ(s.euler, 2);
  EXPECT_EQ(s.unreferenced_vertices, 0);
  EXPECT_EQ(s.degenerate_faces, 0);
  const double v_true = 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_GT(s.volume, 0);  // outward normals
  EXPECT_NEAR(s.volume, v_true, 0.02 * v_true);
  EXPECT_EQ(mesh::count_self_intersections(m.V, m.F), 0);
  EXPECT_TRUE(sum.closed && sum.manifold);

  const TriMesh again = mesh::mesh_implicit(sphere_sdf(Eigen::Vector3d::Zero(), r),
                                            Eigen::Vector3d::Zero(), 7, opt);
  ASSERT_EQ(again.V.rows(), m.V.rows());
  ASSERT_EQ(again.F.rows(), m.F.rows());
  EXPECT_TRUE(again.V == m.V);  // bitwise, not approximately
  EXPECT_TRUE(again.F == m.F);
}

TEST(ImplicitMesh, TorusHasGenusOne) {
  // The centre of the bounding sphere is in the hole: seeding must not rely on f(centre) < 0.
  const double R = 3, a = 1.2;
  auto torus = [R, a](const Eigen::Vector3d& p) {
    return std::hypot(std::hypot(p.x(), p.y()) - R, p.z()) - a;
  };
  mesh::ImplicitMeshOptions opt;
  opt.facet_size_mm = 0.4;
  opt.approximation_mm = 0.03;
  const TriMesh m = mesh::mesh_implicit(torus, Eigen::Vector3d::Zero(), 5.5, opt);
  const mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  EXPECT_TRUE(s.closed);
  EXPECT_TRUE(s.oriented);
  EXPECT_EQ(s.components, 1);
  EXPECT_EQ(s.euler, 0);
  const double v_true = 2 * kPi * kPi * R * a * a;
  EXPECT_NEAR(s.volume, v_true, 0.03 * v_true);
  EXPECT_EQ(mesh::count_self_intersections(m.V, m.F), 0);
}

TEST(ImplicitMesh, EllipsoidVolumeWithNonDistanceFunction) {
  // Not a distance: only the sign and the zero set matter.
  const Eigen::Vector3d c(10, -20, 30), axes(6, 4, 3);
  auto ellipsoid = [&](const Eigen::Vector3d& p) {
    return ((p - c).array() / axes.array()).square().sum() - 1;
  };
  const TriMesh m = mesh::mesh_implicit(ellipsoid, c + Eigen::Vector3d(0.5, 0, 0), 8);
  const mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  EXPECT_TRUE(s.closed);
  EXPECT_TRUE(s.oriented);
  EXPECT_EQ(s.euler, 2);
  const double v_true = 4.0 / 3.0 * kPi * axes.prod();
  EXPECT_NEAR(s.volume, v_true, 0.02 * v_true);
}

TEST(ImplicitMesh, SeparateSpheresAreAllMeshed) {
  // Neither sphere contains the centre of the bounding sphere.
  auto two = [](const Eigen::Vector3d& p) {
    return std::min((p - Eigen::Vector3d(-4, 0, 0)).norm(), (p - Eigen::Vector3d(4, 1, 0)).norm()) - 2;
  };
  mesh::ImplicitMeshOptions opt;
  opt.facet_size_mm = 0.3;  // a 2 mm sphere at 0.5 mm facets loses ~4% of its volume
  opt.approximation_mm = 0.02;
  mesh::ImplicitMeshSummary sum;
  const TriMesh m = mesh::mesh_implicit(two, Eigen::Vector3d::Zero(), 8, opt, &sum);
  const mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  EXPECT_EQ(sum.seeded_components, 2);
  EXPECT_EQ(s.components, 2);
  EXPECT_EQ(sum.components, 2);
  EXPECT_TRUE(s.closed);
  EXPECT_TRUE(s.oriented);
  EXPECT_EQ(s.euler, 4);
  const double v_true = 2 * 4.0 / 3.0 * kPi * 8;
  EXPECT_NEAR(s.volume, v_true, 0.03 * v_true);
}

TEST(ImplicitMesh, BadInputThrows) {
  const auto sdf = sphere_sdf(Eigen::Vector3d::Zero(), 5);
  // The bounding sphere cuts the object.
  EXPECT_THROW(mesh::mesh_implicit(sdf, Eigen::Vector3d::Zero(), 4), Error);
  // Wrong sign convention: f < 0 outside.
  EXPECT_THROW(mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return -sdf(p); },
                                   Eigen::Vector3d::Zero(), 7),
               Error);
  // Nothing inside: a clear message rather than CGAL's endless search for a surface point.
  try {
    mesh::mesh_implicit([](const Eigen::Vector3d&) { return 1.0; }, Eigen::Vector3d::Zero(), 7);
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no inside region"), std::string::npos) << e.what();
  }
  mesh::ImplicitMeshOptions opt;
  opt.facet_angle_deg = 40;
  EXPECT_THROW(mesh::mesh_implicit(sdf, Eigen::Vector3d::Zero(), 7, opt), Error);
  opt = {};
  opt.facet_size_mm = 0;
  EXPECT_THROW(mesh::mesh_implicit(sdf, Eigen::Vector3d::Zero(), 7, opt), Error);
  EXPECT_THROW(mesh::mesh_implicit(sdf, Eigen::Vector3d::Zero(), -1), Error);
}

namespace {
// A sphere mesh with radial noise of +-amplitude (fixed seed).
TriMesh noisy_sphere(double r, double amplitude) {
  TriMesh m = mesh::mesh_implicit(sphere_sdf(Eigen::Vector3d::Zero(), r), Eigen::Vector3d::Zero(),
                                  r + 2);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) m.V.row(i) *= (r + u(rng)) / m.V.row(i).norm();
  return m;
}
}  // namespace

TEST(SmoothLaplacian, NoisySphereGetsCloserToTheSphere) {
  const double r = 5;
  TriMesh m = noisy_sphere(r, 0.15);
  const double before = rms_radius_error(m.V, r);
  mesh::laplacian_smooth(m.V, m.F, 2);
  const double after = rms_radius_error(m.V, r);
  RecordProperty("rms_before", std::to_string(before));
  RecordProperty("rms_after", std::to_string(after));
  // Closer overall, although plain Laplacian smoothing also shrinks the sphere a little...
  EXPECT_LT(after, 0.75 * before);
  // ...and the noise itself is mostly gone.
  EXPECT_LT(radius_spread(m.V), 0.4 * radius_spread(noisy_sphere(r, 0.15).V));
}

TEST(SmoothLaplacian, VolumePreservingKeepsVolume) {
  const double r = 5;
  const TriMesh noisy = noisy_sphere(r, 0.15);
  const double v0 = mesh::mesh_stats(noisy.V, noisy.F).volume;
  Eigen::MatrixXd plain = noisy.V, kept = noisy.V;
  mesh::laplacian_smooth(plain, noisy.F, 2, 0.5, false);
  mesh::laplacian_smooth(kept, noisy.F, 2, 0.5, true);
  const double v_plain = mesh::mesh_stats(plain, noisy.F).volume;
  const double v_kept = mesh::mesh_stats(kept, noisy.F).volume;
  RecordProperty("plain_volume_loss", std::to_string(1 - v_plain / v0));
  EXPECT_LT(v_plain, 0.995 * v0);  // plain smoothing shrinks measurably...
  EXPECT_NEAR(v_kept, v0, 0.005 * v0);  // ...the volume-preserving variant does not
  EXPECT_LT(rms_radius_error(kept, r), rms_radius_error(noisy.V, r));
  // The centroid stays where it was.
  EXPECT_LT((kept.colwise().mean() - noisy.V.colwise().mean()).norm(), 0.01);
}

TEST(SmoothLaplacian, SymmetricNeighbourhoodIsFixedAndBadInputThrows) {
  // A vertex whose neighbours are symmetric about it does not move; zero iterations is a no-op.
  Eigen::MatrixXd V(7, 3);
  V << 0, 0, 0, 1, 0, 0, 0.5, 0.8, 0, -0.5, 0.8, 0, -1, 0, 0, -0.5, -0.8, 0, 0.5, -0.8, 0;
  Eigen::MatrixXi F(6, 3);
  F << 0, 1, 2, 0, 2, 3, 0, 3, 4, 0, 4, 5, 0, 5, 6, 0, 6, 1;
  Eigen::MatrixXd W = V;
  mesh::laplacian_smooth(W, F, 3, 1.0);
  EXPECT_LT(W.row(0).norm(), 1e-12);
  W = V;
  mesh::laplacian_smooth(W, F, 0);
  EXPECT_TRUE(W == V);
  EXPECT_THROW(mesh::laplacian_smooth(W, F, 1, 0.0), Error);
  EXPECT_THROW(mesh::laplacian_smooth(W, F, -1), Error);
  Eigen::MatrixXi bad = F;
  bad(0, 0) = 9;
  EXPECT_THROW(mesh::laplacian_smooth(W, bad, 1), Error);
  EXPECT_THROW(mesh::laplacian_smooth(W, F, 1, 0.5, true), Error);  // flat: no volume
}
