// ICP and multi-hypothesis registration recover known rigid transforms of meshes made in code.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hand/mesh/implicit_mesh.h"
#include "hand/reg/icp.h"
#include "hand/reg/register_rigid.h"

using namespace hand;

namespace {

constexpr double kPi = 3.14159265358979323846;

TriMesh ellipsoid() {
  const Eigen::Vector3d r(12, 7, 5);
  auto f = [&](const Eigen::Vector3d& p) { return (p.cwiseQuotient(r)).norm() - 1.0; };
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = 1.0;
  return mesh::mesh_implicit(f, Eigen::Vector3d::Zero(), 15, o);
}

TriMesh sphere() {
  auto f = [](const Eigen::Vector3d& p) { return (p - Eigen::Vector3d(1, 2, 3)).norm() - 8.0; };
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = 1.0;
  return mesh::mesh_implicit(f, Eigen::Vector3d(1, 2, 3), 10, o);
}

double capsule(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  const Eigen::Vector3d ab = b - a;
  const double h = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - h * ab).norm() - r;
}

// A phalanx-like shape without symmetries: a shaft, a big off-centre head, a small knob.
TriMesh bone() {
  auto f = [](const Eigen::Vector3d& p) {
    double d = capsule(p, Eigen::Vector3d(-14, 0, 0), Eigen::Vector3d(14, 0, 0), 3.5);
    d = std::min(d, (p - Eigen::Vector3d(13, 1.5, 0.5)).norm() - 5.5);
    d = std::min(d, (p - Eigen::Vector3d(-11, -1, 3)).norm() - 3.0);
    return d;
  };
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = 1.0;
  return mesh::mesh_implicit(f, Eigen::Vector3d(0, 0, 0), 25, o);
}

Eigen::Isometry3d motion(double degrees, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  M.linear() = Eigen::AngleAxisd(degrees * kPi / 180, axis.normalized()).toRotationMatrix();
  M.translation() = t;
  return M;
}

Eigen::MatrixXd moved(const Eigen::Isometry3d& M, const Eigen::MatrixXd& V) {
  return (V * M.linear().transpose()).rowwise() + M.translation().transpose();
}

double rotation_error_deg(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return Eigen::AngleAxisd(A.linear() * B.linear().transpose()).angle() * 180 / kPi;
}

}  // namespace

TEST(Icp, RecoversARigidTransformOfAnEllipsoid) {
  const TriMesh m = ellipsoid();
  const Eigen::Isometry3d truth = motion(10, Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, -1.5, 1.5));
  ASSERT_NEAR(truth.translation().norm(), 2.9, 0.1);  // a 3 mm start
  reg::IcpTarget target(moved(truth, m.V), m.F);
  reg::IcpSummary s;
  const Eigen::Isometry3d T = reg::icp(m.V, target, Eigen::Isometry3d::Identity(), {}, &s);
  EXPECT_EQ(s.status, reg::IcpStatus::Converged) << s.message;
  EXPECT_LT(rotation_error_deg(T, truth), 1e-4);
  EXPECT_LT((T.translation() - truth.translation()).norm(), 1e-5);
  EXPECT_LT(s.rms_mm, 1e-6);
  EXPECT_GT(s.iterations, 1);
  EXPECT_LE(s.iterations, 100);
}

TEST(Icp, IgnoresTwentyPercentOutliers) {
  const TriMesh m = ellipsoid();
  const Eigen::Isometry3d truth = motion(10, Eigen::Vector3d(-1, 0.5, 2), Eigen::Vector3d(0, 3, 0));
  reg::IcpTarget target(moved(truth, m.V), m.F);
  // Source: the surface plus 20% spurious points 1-4 mm outside it (segmentation blobs).
  const int n = static_cast<int>(m.V.rows()), k = n / 4;  // k / (n + k) = 20%
  Eigen::MatrixXd S(n + k, 3);
  S.topRows(n) = m.V;
  const Eigen::Vector3d r(12, 7, 5);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::uniform_real_distribution<double> off(1.0, 4.0);
  for (int i = 0; i < k; ++i) {
    const Eigen::Vector3d p = m.V.row(pick(rng));
    const Eigen::Vector3d g = p.cwiseQuotient(r.cwiseProduct(r)).normalized();  // outward normal
    S.row(n + i) = (p + off(rng) * g).transpose();
  }
  for (reg::IcpTrim trim : {reg::IcpTrim::Fraction, reg::IcpTrim::Mad}) {
    reg::IcpOptions o;
    o.trim = trim;
    o.trim_fraction = 0.75;
    reg::IcpSummary s;
    const Eigen::Isometry3d T = reg::icp(S, target, Eigen::Isometry3d::Identity(), o, &s);
    EXPECT_EQ(s.status, reg::IcpStatus::Converged) << s.message;
    EXPECT_LT(rotation_error_deg(T, truth), 1e-4) << static_cast<int>(trim);
    EXPECT_LT((T.translation() - truth.translation()).norm(), 1e-5) << static_cast<int>(trim);
    EXPECT_LT(s.rms_mm, 1e-6);
    EXPECT_LE(s.inlier_fraction, 0.81);
  }
}

TEST(Icp, ASphereMaySlideButFitsAndFindsItsCentre) {
  const TriMesh m = sphere();
  const Eigen::Isometry3d truth = motion(10, Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(3, 0, 0));
  reg::IcpTarget target(moved(truth, m.V), m.F);
  reg::IcpSummary s;
  const Eigen::Isometry3d T = reg::icp(m.V, target, Eigen::Isometry3d::Identity(), {}, &s);
  EXPECT_NE(s.status, reg::IcpStatus::TooFewPairs);
  // Point-to-plane residuals vanish for any rotation about the centre; the centre is fixed
  // up to the tessellation: once the sphere has slid (the coarse stage lets it), vertices
  // pair with the tangent planes of vertices 1 mm apart, whose sag is h²/8R = 0.016 mm
  // (measured: 0.029 mm; below 0.02 mm before the coarse stage).
  EXPECT_LT(s.rms_mm, 0.02);
  const Eigen::Vector3d c = m.V.colwise().mean().transpose();
  EXPECT_LT((T * c - truth * c).norm(), 0.04);
}

// ICP's incremental pairing rests on the margin: a point moved by less than its margin keeps
// its nearest vertex. Checked against a full search for points moved just inside the margin.
TEST(Icp, NearestVertexHoldsWithinTheMargin) {
  const TriMesh m = ellipsoid();
  const reg::IcpTarget target(m.V, m.F);
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  const int n = 2000;
  Eigen::MatrixXd P(n, 3);
  for (int i = 0; i < n; ++i) P.row(i) = m.V.row(i % m.V.rows()) + Eigen::RowVector3d(g(rng), g(rng), g(rng));
  std::vector<int> rows(n);
  for (int i = 0; i < n; ++i) rows[i] = i;
  Eigen::VectorXi I, I_full;
  Eigen::VectorXd D, D_full, margin;
  target.nearest_with_margin(P, rows, I, D, margin);
  target.nearest(P, I_full, D_full);
  ASSERT_EQ(I.size(), n);
  int moved = 0;
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(D(i), D_full(i), 1e-12);
    EXPECT_GE(margin(i), 0.0);
    if (I(i) != I_full(i)) EXPECT_LT(margin(i), 1e-9) << i;  // a tie
    const Eigen::RowVector3d dir(g(rng), g(rng), g(rng));
    P.row(i) += 0.999 * margin(i) * dir.normalized();
    moved += margin(i) > 0.05;
  }
  EXPECT_GT(moved, n / 2);  // most points really moved
  target.nearest(P, I_full, D_full);
  for (int i = 0; i < n; ++i)
    if (margin(i) > 1e-9) EXPECT_EQ(I(i), I_full(i)) << i;
  // A subset of the rows: only those are written.
  const std::vector<int> some = {3, 17, 1999};
  Eigen::VectorXi J = Eigen::VectorXi::Constant(n, -7);
  Eigen::VectorXd E = Eigen::VectorXd::Zero(n), M = Eigen::VectorXd::Zero(n);
  target.nearest_with_margin(P, some, J, E, M);
  for (int r : some) EXPECT_EQ(J(r), I_full(r));
  EXPECT_EQ(J(4), -7);
}

TEST(Icp, ReportsNoOverlap) {
  const TriMesh m = ellipsoid();
  reg::IcpTarget target(moved(motion(0, Eigen::Vector3d::UnitX(), Eigen::Vector3d(100, 0, 0)), m.V), m.F);
  reg::IcpSummary s;
  reg::icp(m.V, target, Eigen::Isometry3d::Identity(), {}, &s);
  EXPECT_EQ(s.status, reg::IcpStatus::TooFewPairs);
  EXPECT_FALSE(s.message.empty());
}

TEST(RegisterRigid, RecoversAHundredDegreeRotationOfABoneLikeShape) {
  const TriMesh m = bone();
  const Eigen::Isometry3d truth = motion(100, Eigen::Vector3d(0.3, 0.2, 1), Eigen::Vector3d(4, -3, 2));
  reg::IcpTarget target(moved(truth, m.V), m.F);
  reg::RegisterSummary s;
  const Eigen::Isometry3d T = reg::register_rigid(m.V, target, Eigen::Isometry3d::Identity(), {}, &s);
  EXPECT_EQ(s.icp.status, reg::IcpStatus::Converged) << s.icp.message;
  EXPECT_EQ(s.hypotheses, 6);
  EXPECT_LT(rotation_error_deg(T, truth), 1e-4) << s.hypothesis;
  EXPECT_LT((T.translation() - truth.translation()).norm(), 1e-5) << s.hypothesis;
  EXPECT_LT(s.icp.rms_mm, 1e-6);
}
