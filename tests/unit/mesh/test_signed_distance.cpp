#include "hand/mesh/signed_distance.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hand/core/error.h"
#include "hand/mesh/implicit_mesh.h"
#include "test_util.h"

using namespace hand;

namespace {

const double kR = 5.0;

TriMesh sphere() {
  return mesh::mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - kR; }, Eigen::Vector3d::Zero(),
                             kR + 1);
}

// Vertices on the sphere: the tessellation lies at most this far inside it.
double max_sagitta(const TriMesh& m) {
  double worst = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    worst = std::max(worst, kR - std::abs((b - a).cross(c - a).normalized().dot(a)));
  }
  return worst;
}

// A 0.4 mm grid over [-7, 7]³ (odd spacing so that no node sits on a vertex by design).
Volume grid() {
  Volume g;
  g.spacing = Eigen::Vector3d::Constant(0.4);
  g.origin = Eigen::Vector3d::Constant(-7.0);
  g.dims = Eigen::Vector3i::Constant(36);
  return g;
}

// Largest |value - (|p| - r)| over the grid.
double worst_error(const Volume& g) {
  double worst = 0;
  for (int k = 0; k < g.dims.z(); ++k)
    for (int j = 0; j < g.dims.y(); ++j)
      for (int i = 0; i < g.dims.x(); ++i)
        worst = std::max(worst, std::abs(g.at(i, j, k) - (g.world(i, j, k).norm() - kR)));
  return worst;
}

}  // namespace

TEST(SignedDistance, WatertightSphereGivesTheSphereDistanceWithExactSign) {
  const TriMesh m = sphere();
  Volume g = grid();
  const mesh::SignedDistanceSummary s = mesh::signed_distance_grid(m, g, "sphere");
  EXPECT_TRUE(s.watertight);
  // Exact distances to the tessellation, which is within the sagitta of the sphere.
  EXPECT_LE(worst_error(g), max_sagitta(m) + 1e-6);
  EXPECT_GT(s.inside, 0u);
}

TEST(SignedDistance, InwardOrientedMeshGivesTheSameValues) {
  TriMesh m = sphere();
  Volume a = grid(), b = grid();
  mesh::signed_distance_grid(m, a, "sphere");
  m.F.col(1).swap(m.F.col(2));
  mesh::signed_distance_grid(m, b, "inverted sphere");
  EXPECT_EQ(a.data, b.data);
}

TEST(SignedDistance, MeshWithAHoleIsClosedByTheFloodFill) {
  const TriMesh full = sphere();
  Volume want = grid();
  mesh::signed_distance_grid(full, want, "sphere");
  // Drop the faces within 1.2 mm of the north pole: a hole about 2.4 mm wide.
  std::vector<int> keep;
  for (Eigen::Index f = 0; f < full.F.rows(); ++f) {
    const Eigen::Vector3d c = (full.V.row(full.F(f, 0)) + full.V.row(full.F(f, 1)) + full.V.row(full.F(f, 2))) / 3.0;
    if ((c - Eigen::Vector3d(0, 0, kR)).norm() > 1.2) keep.push_back(static_cast<int>(f));
  }
  ASSERT_LT(keep.size(), static_cast<std::size_t>(full.F.rows()));
  TriMesh open = full;
  open.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) open.F.row(static_cast<Eigen::Index>(i)) = full.F.row(keep[i]);
  Volume g = grid();
  const mesh::SignedDistanceSummary s = mesh::signed_distance_grid(open, g, "open sphere");
  EXPECT_FALSE(s.watertight);
  EXPECT_GT(s.boundary_edges, 0);
  EXPECT_GT(s.closing_mm, 1.0);  // the first (0.5 mm) leaks; a wider one holds
  EXPECT_LE(s.closing_mm, 4.0);
  // The sign differs from the watertight sphere's only next to the surface, within the
  // closing's reach (plus a voxel of the nearest-side assignment).
  std::size_t flipped = 0;
  for (std::size_t v = 0; v < g.data.size(); ++v)
    if ((g.data[v] < 0) != (want.data[v] < 0)) {
      ++flipped;
      EXPECT_LE(std::abs(want.data[v]), 0.5 * s.closing_mm + 0.4) << v;
    }
  EXPECT_LT(flipped, g.data.size() / 200);
}

TEST(SignedDistance, BadInputIsAnErrorNamingTheMesh) {
  const TriMesh m = sphere();
  Volume small;
  small.spacing = Eigen::Vector3d::Constant(0.4);
  small.origin = Eigen::Vector3d::Constant(-3.0);
  small.dims = Eigen::Vector3i::Constant(16);
  test::expect_error([&] { mesh::signed_distance_grid(m, small, "bone.stl"); }, {"bone.stl", "border"});
  // A single square encloses nothing, however its gaps are closed.
  TriMesh square;
  square.V.resize(4, 3);
  square.V << -1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0;
  square.F.resize(2, 3);
  square.F << 0, 1, 2, 0, 2, 3;
  Volume g = grid();
  test::expect_error([&] { mesh::signed_distance_grid(square, g, "flat.obj"); }, {"flat.obj", "not closed"});
  TriMesh empty;
  empty.V = square.V;
  empty.F.resize(0, 3);
  test::expect_error([&] { mesh::signed_distance_grid(empty, g, "empty.obj"); }, {"empty.obj", "no faces"});
}
