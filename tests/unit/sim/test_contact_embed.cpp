// hsim's pieces besides the material: the collapse barrier, the embedding of surfaces in the
// tets, and contact as one-sided plane penalties in the static solve.
#include <gtest/gtest.h>

#include <cstdio>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "box_fixture.h"
#include "hand/core/error.h"
#include "hand/sim/contact.h"
#include "hand/sim/elastic.h"
#include "hand/sim/embed.h"
#include "hand/sim/static_solve.h"

namespace hand::sim {
namespace {

using Mat34 = Eigen::Matrix<double, 3, 4>;
using Vec12 = Eigen::Matrix<double, 12, 1>;

TetRest unit_rest(const Mat34& X, Lame lame) {
  Eigen::Matrix3d Dm;
  for (int k = 0; k < 3; ++k) Dm.col(k) = X.col(k + 1) - X.col(0);
  return {Dm.inverse(), Dm.determinant() / 6, lame};
}

// A tet flattened to J = 0.05 .. 0.24 (inside the barrier): energy, gradient and Hessian agree
// with central differences. Measured: gradient 3e-9, Hessian 4e-9 relative error at worst.
TEST(CollapseBarrier, DerivativesMatchCentralDifferencesWhereItActs) {
  Mat34 X;
  X << 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1;
  const TetRest rest = unit_rest(X, {0.3, 2.0});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  double worst_g = 0, worst_h = 0;
  for (double J : {0.05, 0.1, 0.2, 0.24}) {
    Mat34 x = X;
    x.row(2) *= J;  // flattened along z: F = diag(1, 1, J)
    x += Mat34::NullaryExpr([&] { return u(rng) * J; });
    Vec12 g;
    Eigen::Matrix<double, 12, 12> H;
    tet_energy_gradient_hessian(x, rest, g, H);
    ASSERT_LT(deformation_gradient(x, rest.Dm_inv).determinant(), kBarrierJ);
    const double h = 1e-7 * J;
    Vec12 fd_g;
    Eigen::Matrix<double, 12, 12> fd_h;
    for (int i = 0; i < 12; ++i) {
      Mat34 xp = x, xm = x;
      xp.data()[i] += h;
      xm.data()[i] -= h;
      fd_g(i) = (tet_energy(xp, rest) - tet_energy(xm, rest)) / (2 * h);
      Vec12 gp, gm;
      tet_energy_gradient(xp, rest, gp);
      tet_energy_gradient(xm, rest, gm);
      fd_h.col(i) = (gp - gm) / (2 * h);
    }
    worst_g = std::max(worst_g, (g - fd_g).norm() / g.norm());
    worst_h = std::max(worst_h, (H - fd_h).norm() / H.norm());
  }
  std::printf("barrier vs FD: gradient %.1e, Hessian %.1e\n", worst_g, worst_h);
  EXPECT_LT(worst_g, 1e-6);
  EXPECT_LT(worst_h, 1e-6);
}

TEST(CollapseBarrier, GrowsWithoutBoundAsATetFlattens) {
  Mat34 X;
  X << 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1;
  const TetRest rest = unit_rest(X, {0.3, 2.0});
  auto energy_at = [&](double J) {
    Mat34 x = X;
    x.row(2) *= J;
    return tet_energy(x, rest);
  };
  // Above kBarrierJ the paper's energy; towards J = 0 it grows without bound (as -ln J).
  EXPECT_GT(energy_at(1e-12), energy_at(1e-6));
  EXPECT_GT(energy_at(1e-6), energy_at(0.01));
  EXPECT_GT(energy_at(0.01), energy_at(0.1));
  EXPECT_GT(energy_at(1e-300), 20 * energy_at(0.01));  // measured: 14.6 vs 0.28
  EXPECT_TRUE(std::isinf(energy_at(-0.1)));
}

TEST(Embedding, ReproducesPointsInsideAndFollowsAnAffineMap) {
  const test::Box b = test::make_box(4, 3, 2, 2.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  Eigen::MatrixXd P(200, 3);
  for (int i = 0; i < 200; ++i) P.row(i) << 8 * u(rng), 6 * u(rng), 4 * u(rng);
  P.row(0) << 9.0, 3.0, 2.0;  // 1 mm outside the +x face
  const Embedding e = embed_points(b.V, b.T, P);
  EXPECT_EQ(e.outside, 1);
  EXPECT_NEAR(e.max_outside_mm, 1.0, 1e-9);
  EXPECT_LT((deform_embedded(e, b.T, b.V) - P).cwiseAbs().maxCoeff(), 1e-12);
  // Any affine map of the tets moves the points, the extrapolated one included, by the same map.
  Eigen::Matrix3d A;
  A << 1.1, 0.2, 0, -0.1, 0.9, 0.3, 0, 0.1, 1.2;
  const Eigen::RowVector3d t(3, -2, 5);
  const Eigen::MatrixXd X = (b.V * A.transpose()).rowwise() + t;
  const Eigen::MatrixXd expected = (P * A.transpose()).rowwise() + t;
  EXPECT_LT((deform_embedded(e, b.T, X) - expected).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(Embedding, BoundaryFacesPointOutOfTheBox) {
  const test::Box b = test::make_box(2, 2, 2, 1.0);
  Eigen::VectorXi owner;
  const Eigen::MatrixXi F = boundary_faces(b.T, &owner);
  EXPECT_EQ(F.rows(), 6 * 2 * 2 * 2);  // 6 faces of 2 by 2 squares, 2 triangles each
  const Eigen::Vector3d c(1, 1, 1);
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = b.V.row(F(f, 0)).transpose(), p = b.V.row(F(f, 1)).transpose(),
                          q = b.V.row(F(f, 2)).transpose();
    const Eigen::Vector3d n = (p - a).cross(q - a);
    EXPECT_GT(n.dot(a - c), 0) << "face " << f;
  }
}

TEST(Contact, ClosestPointOnTriangleInEveryRegion) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_LT((closest_on_triangle({0.2, 0.2, 1}, a, b, c) - Eigen::Vector3d(0.2, 0.2, 0)).norm(), 1e-15);
  EXPECT_LT((closest_on_triangle({-1, -1, 0}, a, b, c) - a).norm(), 1e-15);
  EXPECT_LT((closest_on_triangle({2, -1, 0}, a, b, c) - b).norm(), 1e-15);
  EXPECT_LT((closest_on_triangle({0.5, -1, 3}, a, b, c) - Eigen::Vector3d(0.5, 0, 0)).norm(), 1e-15);
  EXPECT_LT((closest_on_triangle({1, 1, 0}, a, b, c) - Eigen::Vector3d(0.5, 0.5, 0)).norm(), 1e-15);
}

// A box pressed down by springs onto its top, against a floor plane at z = 0 held by penalties:
// the solve ends with the bottom no deeper than force / stiffness and the energy stationary.
TEST(Contact, PlanePenaltiesHoldABoxAboveTheFloor) {
  const test::Box b = test::make_box(3, 3, 2, 1.0);
  const Eigen::VectorXd E = Eigen::VectorXd::Constant(b.T.rows(), 12000);
  const Eigen::VectorXd nu = Eigen::VectorXd::Constant(b.T.rows(), 0.45);
  const ElasticModel model(b.V, b.T, E, nu);
  std::vector<Spring> springs;
  for (int j = 0; j <= 3; ++j)
    for (int i = 0; i <= 3; ++i) {
      const int v = b.vertex(i, j, 2);
      springs.push_back({v, b.V.row(v).transpose() - Eigen::Vector3d(0, 0, 0.5), 10.0});
    }
  const double k = 100.0;
  ContactSearch floor = [&](const Eigen::MatrixXd& X, std::vector<PlanePenalty>& out) {
    for (int v = 0; v < X.rows(); ++v)
      if (X(v, 2) < 0) out.push_back({v, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), k});
  };
  Eigen::MatrixXd X = b.V;
  StaticSolveOptions o;
  o.gradient_tolerance = 1e-10;
  const StaticSolveSummary s = static_solve(model, springs, o, X, floor);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  // The springs pull the top 0.5 mm down; the soft box (12 kPa) passes a small force to the
  // floor's penalties: the bottom ends a little below z = 0. A vertex carries about 0.0017 N
  // (0.027 N over 16), which the penalty's cubic start (k d^2 / (2 delta), delta 0.02 mm) holds
  // at d = sqrt(2 delta f / k) = 8e-4 mm; the edges carry more. Measured: 1.65e-3 mm.
  const double deepest = -X.col(2).minCoeff();
  EXPECT_EQ(s.contacts, 16);
  EXPECT_GT(deepest, 0);
  EXPECT_LT(deepest, 2.5e-3);
  Eigen::MatrixXd free_fall = b.V;
  const StaticSolveSummary none = static_solve(model, springs, o, free_fall);
  ASSERT_EQ(none.status, SolveStatus::Converged);
  EXPECT_LT(free_fall.col(2).minCoeff(), -0.4);  // without the floor the box moves down freely
}

// The box of PlanePenaltiesHoldABoxAboveTheFloor with its contact planes frozen from the first
// iteration (freeze gradient huge), before any vertex touches the floor.
StaticSolveSummary frozen_floor_solve(double new_contact_depth, Eigen::MatrixXd& X) {
  const test::Box b = test::make_box(3, 3, 2, 1.0);
  const ElasticModel model(b.V, b.T, Eigen::VectorXd::Constant(b.T.rows(), 12000),
                           Eigen::VectorXd::Constant(b.T.rows(), 0.45));
  std::vector<Spring> springs;
  for (int j = 0; j <= 3; ++j)
    for (int i = 0; i <= 3; ++i) {
      const int v = b.vertex(i, j, 2);
      springs.push_back({v, b.V.row(v).transpose() - Eigen::Vector3d(0, 0, 0.5), 10.0});
    }
  ContactSearch floor = [&](const Eigen::MatrixXd& Y, std::vector<PlanePenalty>& out) {
    for (int v = 0; v < Y.rows(); ++v)
      if (Y(v, 2) < 0) out.push_back({v, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 100.0});
  };
  StaticSolveOptions o;
  o.gradient_tolerance = 1e-10;
  o.contact_freeze_gradient = 1e30;
  o.new_contact_depth = new_contact_depth;
  X = b.V;
  return static_solve(model, springs, o, X, floor);
}

// The floor's answer, as PlanePenaltiesHoldABoxAboveTheFloor measured it: 16 vertices in
// contact, 1.65e-3 mm deep.
void expect_held_by_the_floor(const StaticSolveSummary& s, const Eigen::MatrixXd& X) {
  EXPECT_EQ(s.contacts, 16);
  EXPECT_GT(-X.col(2).minCoeff(), 0);
  EXPECT_LT(-X.col(2).minCoeff(), 2.5e-3);
}

// Without the line search's guard Newton converges to the free fall; the check after it finds
// the bottom behind the floor with no plane, and the planes are found again: the result is the
// floor's (1.65e-3 mm deep, as PlanePenaltiesHoldABoxAboveTheFloor measured).
TEST(Contact, FrozenPlanesAreFoundAgainWhenAContactWasMissed) {
  Eigen::MatrixXd X;
  const StaticSolveSummary s = frozen_floor_solve(0, X);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  EXPECT_GE(s.contact_rounds, 1);
  EXPECT_EQ(s.contact_halvings, 0);
  expect_held_by_the_floor(s, X);
}

// With the guard (StaticSolveOptions::new_contact_depth) the step that would carry the bottom
// through the floor, where no frozen plane holds it, is halved, and the planes are found again
// at the next iteration: the box never passes the floor and ends where the floor holds it.
// Measured: 4 halvings for contact in 16 iterations, no round at convergence, 1.65e-3 mm deep.
TEST(Contact, AStepThatPassesUnseenIntoASurfaceIsHalved) {
  Eigen::MatrixXd X;
  const StaticSolveSummary s = frozen_floor_solve(0.05, X);
  std::printf("%s, %d iterations, %d halvings for contact, %d contact rounds, %.2e mm deep\n", to_string(s.status),
              s.iterations, s.contact_halvings, s.contact_rounds, -X.col(2).minCoeff());
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  EXPECT_GE(s.contact_halvings, 1);
  EXPECT_EQ(s.contact_rounds, 0);
  expect_held_by_the_floor(s, X);
}

// crosses_unseen on one vertex and a floor at z = 0: a move from 0.1 mm above to 0.1 mm below
// crosses; not below 0.05 mm deep (the depth allowed), not when the vertex was already behind
// the floor, not when a held plane pushes it back, never without a search.
TEST(Contact, CrossingIntoASurfaceIsSeenOnlyWhereNoPlaneHoldsIt) {
  const ContactSearch floor = [](const Eigen::MatrixXd& Y, std::vector<PlanePenalty>& out) {
    for (int v = 0; v < Y.rows(); ++v)
      if (Y(v, 2) < 0) out.push_back({v, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 10.0});
  };
  auto at = [](double z) { return Eigen::RowVector3d(1, 2, z).eval(); };
  const Eigen::MatrixXd above = at(0.1), below = at(-0.1), shallow = at(-0.04), deeper = at(-0.3);
  const std::vector<PlanePenalty> none, held = {{0, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 10.0}};
  EXPECT_TRUE(crosses_unseen(floor, none, above, below, 0.05));
  EXPECT_FALSE(crosses_unseen(floor, none, above, shallow, 0.05));
  EXPECT_FALSE(crosses_unseen(floor, none, below, deeper, 0.05));
  EXPECT_FALSE(crosses_unseen(floor, held, above, below, 0.05));
  EXPECT_FALSE(crosses_unseen(floor, none, above, below, 0));
  EXPECT_FALSE(crosses_unseen({}, none, above, below, 0.05));
}

// A 2 mm cube of bone and three free vertices: one inside the cube at rest (as where bones
// touch and their union leaves each bone's part open), one 0.2 mm outside, one on its face.
// With the bone moved by 0.3 mm the second is 0.1 mm inside and the third 0.3 mm: both in
// contact; the first never is. Without rest positions all three are.
TEST(Contact, TissueInsideABoneAtRestIsNeverInContactWithIt) {
  const test::Box cube = test::make_box(2, 2, 2, 1.0);
  TriMesh bone{cube.V, boundary_faces(cube.T), {}};
  bone.face_labels = Eigen::VectorXi::Zero(bone.F.rows());
  Eigen::MatrixXd rest(3, 3);
  rest << 1, 1, 1, 2.2, 1, 1, 2, 1, 1;
  const std::vector<rig::Rigid> moved = {rig::Rigid(Eigen::Translation3d(0.3, 0, 0))};
  const BoneCollider collider(bone, 1, {1, 1, 1}, rest);
  EXPECT_EQ(collider.inside_at_rest(), 1);
  std::vector<PlanePenalty> found;
  const ContactReport r = collider.detect(rest, moved, 10.0, found);
  ASSERT_EQ(r.contacts, 2);
  EXPECT_EQ(found[0].vertex, 1);
  EXPECT_EQ(found[1].vertex, 2);
  EXPECT_NEAR(r.max_depth_mm, 0.3, 1e-9);
  EXPECT_EQ(r.deepest_vertex, 2);  // 0.3 mm inside the moved cube's face x = 2.3; vertex 1 only 0.1
  EXPECT_EQ(r.deepest_surface, 0);
  found.clear();
  EXPECT_EQ(BoneCollider(bone, 1, {1, 1, 1}).detect(rest, moved, 10.0, found).contacts, 3);
  EXPECT_THROW(BoneCollider(bone, 1, {1, 1, 1}, Eigen::MatrixXd::Zero(2, 3)), Error);
}

// Two square patches 20 mm apart at rest (beyond the exclusion radius), the second moved to
// lie 0.3 mm behind the first's plane. Facing it (pads in opposition), its vertices are in
// contact; with its normal agreeing with the first's (one sheet buckled onto itself, as the
// skin of a flexion crease wrinkles), none is. 1.5 mm behind, none is either: folded through.
TEST(Contact, SkinContactNeedsTheSurfacesToFaceEachOther) {
  const int n = 5;  // vertices per side, 1 mm apart
  Eigen::MatrixXd V(2 * n * n, 3);
  Eigen::MatrixXi F(2 * 2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int patch = 0; patch < 2; ++patch) {
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) V.row(patch * n * n + j * n + i) << i + 20.0 * patch, j, 0;
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        const int a = patch * n * n + j * n + i, b = a + 1, c = a + n, d = c + 1;
        F.row(f++) << a, b, d;  // normal +z
        F.row(f++) << a, d, c;
      }
  }
  auto moved = [&](bool facing, double depth, ContactReport* report = nullptr) {
    Eigen::MatrixXi G = F;
    if (facing)
      for (int r = F.rows() / 2; r < F.rows(); ++r) std::swap(G(r, 1), G(r, 2));  // normal -z
    Eigen::MatrixXd X = V;
    for (int v = n * n; v < 2 * n * n; ++v) X.row(v) << V(v, 0) - 20.0 + 0.25, V(v, 1) + 0.25, -depth;
    const SkinCollider skin(V, G, 8.0, 3.0);
    std::vector<PlanePenalty> out;
    const ContactReport r = skin.detect(X, 10.0, out);
    if (report) *report = r;
    int second = 0;
    for (const PlanePenalty& c : out) second += c.vertex >= n * n;
    return second;
  };
  EXPECT_GT(moved(true, 0.3), 0);
  EXPECT_EQ(moved(false, 0.3), 0);
  // 1.5 mm behind, facing: deeper than contact goes (1 mm), folded through: reported, not pushed.
  ContactReport r;
  EXPECT_EQ(moved(true, 1.5, &r), 0);
  EXPECT_EQ(r.contacts, 0);
  EXPECT_GE(r.passed, n * n);  // the second patch, and the first behind it in turn
  EXPECT_GE(r.max_passed_mm, 1.5 - 1e-9);
}

}  // namespace
}  // namespace hand::sim
