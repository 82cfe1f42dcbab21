#include <gtest/gtest.h>

#include "hand/core/error.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/remesh.h"
#include "hand/mesh/repair.h"

using namespace hand;

namespace {

TriMesh sphere(const Eigen::Vector3d& c, double r, double facet) {
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = facet;
  return mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return (p - c).norm() - r; }, c, r + 2, o);
}

// a without the faces selected, plus b as another component.
TriMesh combine(const TriMesh& a, const std::vector<int>& drop, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  std::vector<Eigen::Vector3i> F;
  for (Eigen::Index f = 0; f < a.F.rows(); ++f)
    if (std::find(drop.begin(), drop.end(), int(f)) == drop.end()) F.push_back(a.F.row(f));
  for (Eigen::Index f = 0; f < b.F.rows(); ++f) F.push_back(b.F.row(f).array() + int(a.V.rows()));
  m.F.resize(F.size(), 3);
  for (std::size_t i = 0; i < F.size(); ++i) m.F.row(i) = F[i];
  return m;
}

}  // namespace

TEST(Repair, ScanFlawsAreRepairedAndTheEnclosingComponentKept) {
  const TriMesh skin = sphere(Eigen::Vector3d::Zero(), 10, 1.0), speck = sphere({30, 0, 0}, 2, 1.0);
  TriMesh m = combine(skin, {0, 1, 2, 50}, speck);  // small holes, a floating component
  // A duplicated face and a flipped one.
  m.F.conservativeResize(m.F.rows() + 1, 3);
  m.F.row(m.F.rows() - 1) = m.F.row(10);
  std::swap(m.F(20, 1), m.F(20, 2));
  mesh::RepairSummary s;
  const TriMesh r = mesh::repair_surface(m, {Eigen::Vector3d::Zero()}, mesh::RepairOptions(), "scan", &s);
  const mesh::MeshStats st = mesh::mesh_stats(r.V, r.F);
  EXPECT_TRUE(st.closed && st.manifold && st.oriented);
  EXPECT_EQ(st.components, 1);
  EXPECT_GT(st.volume, 0.95 * 4.0 / 3 * M_PI * 1000);
  EXPECT_EQ(s.components_dropped, 1);
  EXPECT_GE(s.holes_filled, 1);
  EXPECT_GE(s.soup_fixes, 1);
  EXPECT_EQ(s.holes_left, 0);
}

TEST(Repair, HolesLongerThanTheLimitAreLeftAndReported) {
  const TriMesh skin = sphere(Eigen::Vector3d::Zero(), 10, 1.0);
  std::vector<int> cap;  // every face above z = 8: a hole of about 2 pi 6 = 38 mm
  for (Eigen::Index f = 0; f < skin.F.rows(); ++f)
    if ((skin.V.row(skin.F(f, 0)) + skin.V.row(skin.F(f, 1)) + skin.V.row(skin.F(f, 2))).z() / 3 > 8)
      cap.push_back(int(f));
  const TriMesh m = combine(skin, cap, TriMesh());
  mesh::RepairOptions o;
  o.max_hole_mm = 20;
  mesh::RepairSummary s;
  mesh::repair_surface(m, {}, o, "scan", &s);
  EXPECT_EQ(s.holes_left, 1);
  // The border zigzags along the removed faces: measured 45.7 mm against the circle's 37.7.
  EXPECT_GT(s.largest_hole_left_mm, 2 * M_PI * 6);
  EXPECT_LT(s.largest_hole_left_mm, 1.5 * 2 * M_PI * 6);
}

TEST(Remesh, LargeInputsAreSimplifiedFirst) {
  const TriMesh s = sphere(Eigen::Vector3d::Zero(), 10, 0.4);  // about 13k faces
  mesh::RemeshOptions o;
  o.max_input_faces = 3000;
  o.coarse_mm = 2.0;
  mesh::RemeshSummary sum;
  const TriMesh r = mesh::remesh_regions(s, o, &sum);
  EXPECT_GT(sum.input_faces, 3000);
  EXPECT_LE(sum.simplified_faces, 3000);
  const mesh::MeshStats st = mesh::mesh_stats(r.V, r.F);
  EXPECT_TRUE(st.closed && st.manifold && st.oriented);
  EXPECT_NEAR(st.volume, 4.0 / 3 * M_PI * 1000, 0.03 * 4.0 / 3 * M_PI * 1000);
  EXPECT_NEAR(st.mean_edge, 2.0, 0.4);
}
