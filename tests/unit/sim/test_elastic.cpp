// The paper's material per tet (lib/sim/elastic.cpp) and its assembly (lib/sim/assemble.cpp).
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "box_fixture.h"
#include "hand/core/error.h"
#include "hand/sim/assemble.h"
#include "hand/sim/elastic.h"

namespace hand::sim {
namespace {

using Mat34 = Eigen::Matrix<double, 3, 4>;
using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;

// A random rest tet (not too flat) with O(1) Lamé parameters, and a random deformation of it.
struct RandomTet {
  TetRest rest;
  Mat34 X, x;
};

RandomTet random_tet(std::mt19937& rng, double deformation) {
  std::uniform_real_distribution<double> u(-1, 1);
  RandomTet r;
  for (;;) {
    r.X = Mat34::NullaryExpr([&] { return u(rng); });
    Eigen::Matrix3d Dm;
    for (int k = 0; k < 3; ++k) Dm.col(k) = r.X.col(k + 1) - r.X.col(0);
    if (Dm.determinant() > 0.2) {
      r.rest.Dm_inv = Dm.inverse();
      r.rest.volume = Dm.determinant() / 6;
      break;
    }
  }
  r.rest.lame = {0.5 + 0.5 * (u(rng) + 1), 1 + (u(rng) + 1)};
  for (;;) {
    r.x = r.X + deformation * Mat34::NullaryExpr([&] { return u(rng); });
    if (deformation_gradient(r.x, r.rest.Dm_inv).determinant() > 0.1) break;
  }
  return r;
}

Vec12 flat(const Mat34& x) { return Eigen::Map<const Vec12>(x.data()); }
Mat34 unflat(const Vec12& v) { return Eigen::Map<const Mat34>(v.data()); }

double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

// Central differences, h = 1e-5, of f: 12 coordinates -> m values; column i is df/dx_i.
template <class Function>
Eigen::MatrixXd central_difference(const Mat34& x, Function f) {
  const double h = 1e-5;
  const Vec12 x0 = flat(x);
  Eigen::MatrixXd D;
  for (int i = 0; i < 12; ++i) {
    Vec12 xp = x0, xm = x0;
    xp(i) += h;
    xm(i) -= h;
    const Eigen::VectorXd d = (f(unflat(xp)) - f(unflat(xm))) / (2 * h);
    if (i == 0) D.resize(d.size(), 12);
    D.col(i) = d;
  }
  return D;
}

// Measured over 40 random tets (deformations up to 0.5 of the unit size), both materials (the
// paper's, volume_weight 1, and plain StVK, 0), h = 1e-5: gradient 1.0e-9, Hessian 2.1e-10 at
// worst; 1e-6 leaves room for FD noise on other seeds and tets.
TEST(ElasticTet, GradientMatchesCentralDifferences) {
  std::mt19937 rng(14);
  double worst = 0;
  for (int trial = 0; trial < 40; ++trial) {
    RandomTet t = random_tet(rng, 0.5);
    t.rest.volume_weight = trial % 2;
    Vec12 g;
    tet_energy_gradient(t.x, t.rest, g);
    const Eigen::MatrixXd fd = central_difference(t.x, [&](const Mat34& x) {
      return Eigen::VectorXd::Constant(1, tet_energy(x, t.rest));
    });
    worst = std::max(worst, relative_error(g, fd.transpose()));
  }
  std::printf("gradient vs FD: worst relative error %.2e\n", worst);
  EXPECT_LT(worst, 1e-6);
}

TEST(ElasticTet, HessianMatchesCentralDifferences) {
  std::mt19937 rng(41);
  double worst = 0;
  for (int trial = 0; trial < 40; ++trial) {
    RandomTet t = random_tet(rng, 0.5);
    t.rest.volume_weight = trial % 2;
    Vec12 g;
    Mat12 H;
    const double e = tet_energy_gradient_hessian(t.x, t.rest, g, H);
    EXPECT_NEAR(e, tet_energy(t.x, t.rest), 1e-14 * std::abs(e));
    const Eigen::MatrixXd fd = central_difference(t.x, [&](const Mat34& x) {
      Vec12 gx;
      tet_energy_gradient(x, t.rest, gx);
      return Eigen::VectorXd(gx);
    });
    worst = std::max(worst, relative_error(H, fd));
    EXPECT_LT((H - H.transpose()).norm(), 1e-14 * H.norm());
  }
  std::printf("Hessian vs FD: worst relative error %.2e\n", worst);
  EXPECT_LT(worst, 1e-6);
}

// Inside the collapse barrier (J < kBarrierJ): a tet flattened along one axis to J in
// [0.12, 0.2]. Measured: gradient 1.4e-8, Hessian 3.9e-8 at worst (h = 1e-5; the barrier's
// log makes the differences noisier).
TEST(ElasticTet, BarrierMatchesCentralDifferences) {
  std::mt19937 rng(31);
  double worst_g = 0, worst_H = 0;
  for (int trial = 0; trial < 20; ++trial) {
    RandomTet t = random_tet(rng, 0.1);
    const double J0 = deformation_gradient(t.x, t.rest.Dm_inv).determinant();
    t.x.row(trial % 3) *= (0.12 + 0.004 * trial) / J0;  // F's row scales: J = 0.12 .. 0.2
    const double J = deformation_gradient(t.x, t.rest.Dm_inv).determinant();
    ASSERT_GT(J, 0.1);
    ASSERT_LT(J, kBarrierJ);
    Vec12 g;
    Mat12 H;
    tet_energy_gradient_hessian(t.x, t.rest, g, H);
    const Eigen::MatrixXd fd_g = central_difference(t.x, [&](const Mat34& x) {
      return Eigen::VectorXd::Constant(1, tet_energy(x, t.rest));
    });
    const Eigen::MatrixXd fd_H = central_difference(t.x, [&](const Mat34& x) {
      Vec12 gx;
      tet_energy_gradient(x, t.rest, gx);
      return Eigen::VectorXd(gx);
    });
    worst_g = std::max(worst_g, relative_error(g, fd_g.transpose()));
    worst_H = std::max(worst_H, relative_error(H, fd_H));
  }
  std::printf("barrier vs FD: gradient %.2e, Hessian %.2e at worst\n", worst_g, worst_H);
  EXPECT_LT(worst_g, 1e-6);
  EXPECT_LT(worst_H, 1e-6);
}

// volume_weight 0 is Saint-Venant–Kirchhoff as other codes write it: mu |E|^2 + lambda/2 tr(E)^2;
// 1 adds the volume term and, below kBarrierJ, the barrier.
TEST(ElasticTet, VolumeWeightZeroIsPlainStVK) {
  std::mt19937 rng(23);
  for (int trial = 0; trial < 10; ++trial) {
    RandomTet t = random_tet(rng, 0.5);
    const Eigen::Matrix3d F = deformation_gradient(t.x, t.rest.Dm_inv);
    const Eigen::Matrix3d E = 0.5 * (F.transpose() * F - Eigen::Matrix3d::Identity());
    const double stvk = t.rest.volume * (t.rest.lame.mu * E.squaredNorm() +
                                         0.5 * t.rest.lame.lambda * E.trace() * E.trace());
    const double J = F.determinant(), lambda = t.rest.lame.lambda;
    const double barrier =
        J < kBarrierJ ? -std::max(lambda, kBarrierStiffness) * (J - kBarrierJ) * (J - kBarrierJ) * std::log(J / kBarrierJ)
                      : 0;
    const double volume = t.rest.volume * (0.5 * lambda * (J - 1) * (J - 1) + barrier);
    EXPECT_NEAR(tet_energy(t.x, t.rest), stvk + volume, 1e-13 * (stvk + volume));
    t.rest.volume_weight = 0;
    EXPECT_NEAR(tet_energy(t.x, t.rest), stvk, 1e-13 * stvk);
  }
}

TEST(ElasticTet, ZeroAtRestAndUnderRigidMotion) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 10; ++trial) {
    const RandomTet t = random_tet(rng, 0.0);
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(0.3 + trial, Eigen::Vector3d(1, 2, 3 - trial).normalized())
            .toRotationMatrix();
    const Mat34 moved = (R * t.X).colwise() + Eigen::Vector3d(5, -2, 1);
    for (const Mat34& x : {t.X, moved}) {
      Vec12 g;
      const double e = tet_energy_gradient(x, t.rest, g);
      // A unit tet with mu, lambda ~ 1: the gradient is O(1) per unit strain.
      EXPECT_NEAR(e, 0, 1e-26);
      EXPECT_LT(g.norm(), 1e-13);
    }
  }
}

TEST(ElasticTet, LameFromYoungConvertsPascal) {
  const Lame m = lame_from_young(12000, 0.3);  // 12 kPa = 0.012 N/mm²
  EXPECT_NEAR(m.mu, 0.012 / 2.6, 1e-15);
  EXPECT_NEAR(m.lambda, 0.012 * 0.3 / (1.3 * 0.4), 1e-15);
  EXPECT_THROW(lame_from_young(12000, 0.5), Error);
  EXPECT_THROW(lame_from_young(0, 0.3), Error);
}

TEST(ElasticPsd, ProjectionHasNoNegativeEigenvalue) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n;
  for (int trial = 0; trial < 20; ++trial) {
    Mat12 A = Mat12::NullaryExpr([&] { return n(rng); });
    A = 0.5 * (A + A.transpose()).eval();
    ASSERT_LT(Eigen::SelfAdjointEigenSolver<Mat12>(A).eigenvalues().minCoeff(), 0);
    project_psd(A);
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat12>(A).eigenvalues().minCoeff(), -1e-12 * A.norm());
  }
  // An element Hessian under strong compression is indefinite; projected it is not.
  const RandomTet t = random_tet(rng, 0.0);
  Mat34 x = t.X;
  x.row(2) *= 0.3;
  Vec12 g;
  Mat12 H;
  tet_energy_gradient_hessian(x, t.rest, g, H);
  project_psd(H);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat12>(H).eigenvalues().minCoeff(), -1e-12 * H.norm());
}

TEST(ElasticPsd, LeavesPsdMatrixUnchanged) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n;
  const Eigen::Matrix<double, 12, 8> B =
      Eigen::Matrix<double, 12, 8>::NullaryExpr([&] { return n(rng); });
  const Mat12 A = B * B.transpose();  // PSD, rank 8: four zero eigenvalues
  Mat12 P = A;
  project_psd(P);
  EXPECT_LT((P - A).norm(), 1e-12 * A.norm());
}

// B = d vec(F) / dx (9 by 12), B(3j+i, 3a+i) = Bm(a, j), written out independently of
// lib/sim/elastic.cpp.
Eigen::Matrix<double, 9, 12> dF_dx(const Eigen::Matrix3d& Dm_inv) {
  Eigen::Matrix<double, 4, 3> Bm;
  Bm.row(0) = -Dm_inv.colwise().sum();
  Bm.bottomRows<3>() = Dm_inv;
  Eigen::Matrix<double, 9, 12> B = Eigen::Matrix<double, 9, 12>::Zero();
  for (int a = 0; a < 4; ++a)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) B(3 * j + i, 3 * a + i) = Bm(a, j);
  return B;
}

// The analytic projection of d2psi/dF2 against a numerical one: A recovered from the exact
// Hessian (B has full row rank 9: A = B^+T H B^+ / V0), its negative eigenvalues clamped by
// SelfAdjointEigenSolver, V0 B^T A_+ B. Measured over 48 tets (both materials, strong
// deformations, half of them compressed, 8 inside the barrier, 20 indefinite): 1e-14 at worst.
TEST(ElasticPsd, AnalyticProjectionEqualsNumericalOne) {
  std::mt19937 rng(77);
  double worst = 0;
  int indefinite = 0;
  for (int trial = 0; trial < 48; ++trial) {
    RandomTet t = random_tet(rng, trial % 4 < 2 ? 0.2 : 0.5);
    t.rest.volume_weight = trial % 2;
    if (trial % 4 < 2) t.x.row(trial % 3) *= 0.6;  // compressed: indefinite
    if (trial >= 40)  // inside the barrier: J = 0.15
      t.x.row(trial % 3) *= 0.15 / deformation_gradient(t.x, t.rest.Dm_inv).determinant();
    Vec12 g, g_psd;
    Mat12 H, H_psd;
    const double e = tet_energy_gradient_hessian(t.x, t.rest, g, H);
    EXPECT_EQ(tet_energy_gradient_psd_hessian(t.x, t.rest, g_psd, H_psd), e);
    EXPECT_EQ(g_psd, g);
    const Eigen::Matrix<double, 9, 12> B = dF_dx(t.rest.Dm_inv);
    const Eigen::Matrix<double, 12, 9> B_pinv = B.transpose() * (B * B.transpose()).inverse();
    Eigen::Matrix<double, 9, 9> A = B_pinv.transpose() * H * B_pinv / t.rest.volume;
    A = 0.5 * (A + A.transpose()).eval();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(A);
    if (es.eigenvalues().minCoeff() < -1e-12 * A.norm()) ++indefinite;
    const Eigen::Matrix<double, 9, 9> A_psd = es.eigenvectors() *
                                              es.eigenvalues().cwiseMax(0.0).asDiagonal() *
                                              es.eigenvectors().transpose();
    const Mat12 expected = t.rest.volume * B.transpose() * A_psd * B;
    worst = std::max(worst, relative_error(H_psd, expected));
    EXPECT_EQ(H_psd, H_psd.transpose());
    EXPECT_GE(Eigen::SelfAdjointEigenSolver<Mat12>(H_psd).eigenvalues().minCoeff(),
              -1e-12 * H_psd.norm());
  }
  std::printf("analytic vs numerical projection: worst relative error %.2e, %d of 48 indefinite\n",
              worst, indefinite);
  EXPECT_GT(indefinite, 10);
  EXPECT_LT(worst, 1e-10);
}

// Where d2psi/dF2 is positive definite (a uniform stretch by 1.2 after a rotation: every flip
// and twist value positive), the PSD Hessian is the exact one, bit for bit.
TEST(ElasticPsd, PositiveDefiniteElementKeepsItsHessian) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 10; ++trial) {
    RandomTet t = random_tet(rng, 0.0);
    t.rest.volume_weight = trial % 2;
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(0.7 * trial, Eigen::Vector3d(1, -2, trial).normalized())
            .toRotationMatrix();
    const Mat34 x = 1.2 * R * t.X;
    Vec12 g;
    Mat12 H, H_psd;
    tet_energy_gradient_hessian(x, t.rest, g, H);
    tet_energy_gradient_psd_hessian(x, t.rest, g, H_psd);
    EXPECT_EQ(H_psd, H);
  }
}

TEST(ElasticTet, PrecomputeRejectsDegenerateAndInvertedTets) {
  Eigen::MatrixXd V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  Eigen::MatrixXi T(1, 4);
  T << 0, 1, 2, 3;
  const Eigen::VectorXd E = Eigen::VectorXd::Constant(1, 12000);
  const Eigen::VectorXd nu = Eigen::VectorXd::Constant(1, 0.3);
  EXPECT_NO_THROW(precompute_rest(V, T, E, nu));
  T << 0, 2, 1, 3;
  EXPECT_THROW(precompute_rest(V, T, E, nu), Error);
  V.row(3) << 0.5, 0.5, 0;
  T << 0, 1, 2, 3;
  EXPECT_THROW(precompute_rest(V, T, E, nu), Error);
}

// A deformed box: the assembled energy, gradient and Hessian against a plain loop over tets.
struct DeformedBox {
  test::Box box;
  Eigen::VectorXd E, nu;
  Eigen::MatrixXd X;
  explicit DeformedBox(int nx = 3, int ny = 2, int nz = 4) : box(test::make_box(nx, ny, nz, 1.0)) {
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(-0.15, 0.15);
    E = Eigen::VectorXd::LinSpaced(box.T.rows(), 6000, 12000);
    nu = Eigen::VectorXd::Constant(box.T.rows(), 0.45);
    X = box.V + Eigen::MatrixXd::NullaryExpr(box.V.rows(), 3, [&] { return u(rng); });
  }
};

TEST(ElasticAssembly, GradientAndHessianAreSumsOverTets) {
  const DeformedBox d;
  const ElasticModel model(d.box.V, d.box.T, d.E, d.nu);
  const int n = 3 * static_cast<int>(d.box.V.rows());
  double e_sum = 0;
  Eigen::VectorXd g_sum = Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd H_sum = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::Index t = 0; t < d.box.T.rows(); ++t) {
    Mat34 x;
    for (int k = 0; k < 4; ++k) x.col(k) = d.X.row(d.box.T(t, k)).transpose();
    Vec12 g;
    Mat12 H;
    e_sum += tet_energy_gradient_psd_hessian(x, model.rest()[static_cast<std::size_t>(t)], g, H);
    for (int a = 0; a < 4; ++a) {
      g_sum.segment<3>(3 * d.box.T(t, a)) += g.segment<3>(3 * a);
      for (int b = 0; b < 4; ++b)
        H_sum.block<3, 3>(3 * d.box.T(t, a), 3 * d.box.T(t, b)) += H.block<3, 3>(3 * a, 3 * b);
    }
  }
  Eigen::VectorXd g;
  Eigen::SparseMatrix<double> H;
  const double e = model.energy_gradient_hessian(d.X, g, H, true);
  EXPECT_NEAR(e, e_sum, 1e-13 * e_sum);
  EXPECT_NEAR(model.energy(d.X), e_sum, 1e-13 * e_sum);
  EXPECT_LT((g - g_sum).norm(), 1e-13 * g_sum.norm());
  Eigen::VectorXd g2;
  model.energy_gradient(d.X, g2);
  EXPECT_EQ(g2, g);
  const Eigen::MatrixXd H_upper = Eigen::MatrixXd(H);
  const Eigen::MatrixXd H_expected = H_sum.triangularView<Eigen::Upper>();
  EXPECT_LT((H_upper - H_expected).norm(), 1e-13 * H_expected.norm());
  EXPECT_GT(model.num_colors(), 1);
}

// A uniform stretch F = diag(s, 1, 1) of a box: no net force on interior vertices, and the
// x = L face carries the analytic first Piola-Kirchhoff stress times its rest area,
// P11 = s (2 mu + lambda) (s^2 - 1) / 2 + lambda (s - 1) (cof F = diag(1, s, s)).
TEST(ElasticAssembly, UniformStretchGivesAnalyticStress) {
  const test::Box box = test::make_box(3, 3, 3, 1.0);
  const double E = 12000, nu = 0.45, s = 1.2;
  const ElasticModel model(box.V, box.T, Eigen::VectorXd::Constant(box.T.rows(), E),
                           Eigen::VectorXd::Constant(box.T.rows(), nu));
  Eigen::MatrixXd X = box.V;
  X.col(0) *= s;
  Eigen::VectorXd g;
  model.energy_gradient(X, g);
  const Lame m = lame_from_young(E, nu);
  const double P11 = s * (2 * m.mu + m.lambda) * (s * s - 1) / 2 + m.lambda * (s - 1);
  double face = 0, interior = 0;
  for (int k = 0; k <= 3; ++k)
    for (int j = 0; j <= 3; ++j) {
      face += g(3 * box.vertex(3, j, k));
      for (int i = 1; i < 3; ++i)
        if (j > 0 && j < 3 && k > 0 && k < 3)
          interior = std::max(interior, g.segment<3>(3 * box.vertex(i, j, k)).norm());
    }
  EXPECT_NEAR(face, P11 * 9, 1e-12 * P11 * 9);
  EXPECT_LT(interior, 1e-12 * P11);
}

TEST(ElasticAssembly, RefillIsDeterministic) {
  const DeformedBox d(8, 8, 8);  // 3072 tets: 512 chunks of 6, several per colour
  const ElasticModel model(d.box.V, d.box.T, d.E, d.nu);
  EXPECT_EQ(model.num_chunks(), 512);
  EXPECT_GT(model.num_chunks(), 4 * model.num_colors());
  Eigen::VectorXd g1, g2;
  Eigen::SparseMatrix<double> H1, H2;
  model.energy_gradient_hessian(d.X, g1, H1, true);
  H2 = H1;
  model.energy_gradient_hessian(d.box.V, g2, H2, true);  // refill another state first
  tbb::task_arena(1).execute([&] { model.energy_gradient_hessian(d.X, g2, H2, true); });
  EXPECT_EQ(g1, g2);  // one thread against all: the same bits
  ASSERT_EQ(H1.nonZeros(), H2.nonZeros());
  for (Eigen::Index k = 0; k < H1.nonZeros(); ++k) ASSERT_EQ(H1.valuePtr()[k], H2.valuePtr()[k]);
}

// ElasticModel's volume_weight reaches every tet: 0 gives the plain StVK energy.
TEST(ElasticAssembly, VolumeWeightZeroIsPlainStVK) {
  const DeformedBox d;
  const ElasticModel paper(d.box.V, d.box.T, d.E, d.nu), stvk(d.box.V, d.box.T, d.E, d.nu, 0);
  double expected = 0;
  for (Eigen::Index t = 0; t < d.box.T.rows(); ++t) {
    Mat34 x;
    for (int k = 0; k < 4; ++k) x.col(k) = d.X.row(d.box.T(t, k)).transpose();
    TetRest r = paper.rest()[static_cast<std::size_t>(t)];
    EXPECT_EQ(stvk.rest()[static_cast<std::size_t>(t)].volume_weight, 0);
    r.volume_weight = 0;
    expected += tet_energy(x, r);
  }
  EXPECT_NEAR(stvk.energy(d.X), expected, 1e-13 * expected);
  EXPECT_GT(paper.energy(d.X), 1.01 * expected);  // the volume term is there by default
}

TEST(ElasticAssembly, FromTetMeshFields) {
  const DeformedBox d;
  TetMesh m;
  m.V = d.box.V;
  m.T = d.box.T;
  m.cell_data["E_Pa"] = {d.E, false};
  m.cell_data["nu"] = {d.nu, false};
  const ElasticModel a(m), b(d.box.V, d.box.T, d.E, d.nu);
  EXPECT_EQ(a.energy(d.X), b.energy(d.X));
  m.cell_data.clear();
  EXPECT_THROW(ElasticModel{m}, Error);
}

}  // namespace
}  // namespace hand::sim
