// CHOLMOD wrapper (lib/sim/cholmod_solver.cpp) and the quasi-static Newton solve
// (lib/sim/static_solve.cpp) on a tet-meshed bar.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>

#include "box_fixture.h"
#include "hand/core/error.h"
#include "hand/sim/assemble.h"
#include "hand/sim/cholmod_solver.h"
#include "hand/sim/static_solve.h"

namespace hand::sim {
namespace {

Eigen::SparseMatrix<double> upper(const Eigen::MatrixXd& A) {
  Eigen::MatrixXd U = A.triangularView<Eigen::Upper>();
  Eigen::SparseMatrix<double> S = U.sparseView();
  S.makeCompressed();
  return S;
}

TEST(SimCholmod, SolvesPositiveDefiniteSystem) {
  Eigen::MatrixXd A(3, 3);
  A << 4, 1, 0, 1, 3, 1, 0, 1, 2;
  const Eigen::SparseMatrix<double> S = upper(A);
  CholmodSolver chol;
  chol.analyze(S);
  ASSERT_TRUE(chol.factorize(S)) << chol.message();
  const Eigen::VectorXd b = Eigen::Vector3d(1, 2, 3);
  Eigen::VectorXd x;
  chol.solve(b, x);
  EXPECT_LT((A * x - b).norm(), 1e-14);
}

TEST(SimCholmod, ReportsIndefiniteMatrix) {
  Eigen::MatrixXd A(3, 3);
  A << 1, 2, 0, 2, 1, 0, 0, 0, 1;  // eigenvalues 3, -1, 1
  const Eigen::SparseMatrix<double> S = upper(A);
  CholmodSolver chol;
  chol.analyze(S);
  EXPECT_FALSE(chol.factorize(S));
  EXPECT_NE(chol.message().find("not positive definite"), std::string::npos) << chol.message();
  Eigen::VectorXd x;
  EXPECT_THROW(chol.solve(Eigen::Vector3d(1, 2, 3), x), Error);
}

StaticSolveOptions tight() {
  StaticSolveOptions o;
  o.gradient_tolerance = 1e-10;
  return o;
}

void print(const char* name, const StaticSolveSummary& s) {
  std::printf("%s: %s, %d iterations, |g| %.2e -> %.2e, energy %.6e, min J %.4f, halvings %d "
              "(inversion %d), %.3f s (analyze %.4f s, factorize %.4f s per iteration, "
              "assemble %.4f s per iteration)\n",
              name, to_string(s.status), s.iterations, s.initial_gradient_norm, s.gradient_norm,
              s.energy, s.min_J, s.line_search_halvings, s.inversion_halvings, s.seconds,
              s.analyze_seconds, s.factorize_seconds / std::max(s.iterations, 1),
              s.assemble_seconds / (s.iterations + 1));
}

// The bar: 5 x 5 x 20 cubes of 1 mm along z, 6 tets per cube (3000 tets, 756 vertices),
// E = 12 kPa, nu = 0.3. Springs of 10 N/mm (the paper's) hold both end faces.
struct Bar {
  static constexpr double kE = 12000, kNu = 0.3, kL = 20, kA = 25, kSpring = 10;
  test::Box box = test::make_box(5, 5, 20, 1.0);
  ElasticModel model;
  explicit Bar(double nu = kNu)
      : model(box.V, box.T, Eigen::VectorXd::Constant(box.T.rows(), kE),
              Eigen::VectorXd::Constant(box.T.rows(), nu)) {}
  std::vector<Spring> springs;
  std::vector<int> pulled;  ///< per spring: on the z = L face

  // The small-strain modulus and Poisson's ratio of the paper's material: Lamé (mu, 2 lambda).
  static double modulus() {
    const Lame m = lame_from_young(kE, kNu);
    const double l = 2 * m.lambda;
    return m.mu * (3 * l + 2 * m.mu) / (l + m.mu);  // N/mm²
  }
  static double poisson() {
    const Lame m = lame_from_young(kE, kNu);
    return 2 * m.lambda / (2 * (2 * m.lambda + m.mu));
  }

  // Springs on both end faces to target(rest position, on z = L face).
  template <class Target>
  void hold_ends(Target target) {
    for (int j = 0; j <= box.ny; ++j)
      for (int i = 0; i <= box.nx; ++i)
        for (int k : {0, box.nz}) {
          const int v = box.vertex(i, j, k);
          const Eigen::Vector3d rest = box.V.row(v).transpose();
          springs.push_back({v, target(rest, k != 0), kSpring});
          pulled.push_back(k != 0 ? 1 : 0);
        }
  }
  // Both faces held, the z = L face moved by -fraction L.
  void compress_ends(double fraction) {
    hold_ends([&](Eigen::Vector3d p, bool pulled) {
      if (pulled) p.z() -= fraction * kL;
      return p;
    });
  }
  // Solves from the rest shape into X and prints the summary.
  StaticSolveSummary solve(const char* name, const StaticSolveOptions& o,
                           Eigen::MatrixXd& X) const {
    X = box.V;
    const StaticSolveSummary s = static_solve(model, springs, o, X);
    print(name, s);
    return s;
  }
  // Axial force the springs apply on the pulled face (N), and the face's mean z displacement
  // relative to the other face's (mm).
  std::pair<double, double> force_and_stretch(const Eigen::MatrixXd& X) const {
    double f = 0, dz[2] = {0, 0};
    int n[2] = {0, 0};
    for (std::size_t s = 0; s < springs.size(); ++s) {
      const Spring& sp = springs[s];
      if (pulled[s]) f += sp.stiffness * (sp.target.z() - X(sp.vertex, 2));
      dz[pulled[s]] += X(sp.vertex, 2) - box.V(sp.vertex, 2);
      ++n[pulled[s]];
    }
    return {f, dz[1] / n[1] - dz[0] / n[0]};
  }
};

// A homogeneous uniaxial stretch: both faces' targets carry the lateral contraction nu* eps,
// so the exact small-strain solution is the uniform stress E* eps (linear tets represent it
// exactly). Measured: force / (E* A dL / L) - 1 = 9.9e-4 (the O(eps) nonlinearity at eps = 1e-3),
// 2 Newton iterations; the tolerance 1.5e-3.
TEST(SimStaticSolve, UniaxialStretchGivesLinearElasticForce) {
  Bar bar;
  const double eps = 1e-3, c = 2.5, nu = Bar::poisson();
  bar.hold_ends([&](Eigen::Vector3d p, bool pulled) {
    p.x() = c + (p.x() - c) * (1 - nu * eps);
    p.y() = c + (p.y() - c) * (1 - nu * eps);
    if (pulled) p.z() += eps * Bar::kL;
    return p;
  });
  Eigen::MatrixXd X;
  const StaticSolveSummary s = bar.solve("uniaxial", tight(), X);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  EXPECT_GT(bar.model.min_jacobian(X), 0);
  const auto [f, dL] = bar.force_and_stretch(X);
  const double expected = Bar::modulus() * Bar::kA * dL / Bar::kL;
  std::printf("uniaxial: force %.6e N, E* A dL / L %.6e N, relative error %.2e (E*/E %.4f)\n", f,
              expected, f / expected - 1, Bar::modulus() / (Bar::kE * 1e-6));
  EXPECT_NEAR(f / expected, 1, 1.5e-3);
}

// Clamped faces (targets: the rest face, and the rest face moved by eps L): the ends cannot
// contract, which stiffens a bar of aspect ratio 4. Measured: force / (E* A dL / L) - 1 = 4.1e-2
// (against E itself, without the volume term's stiffening, 1.01e-1); tolerance 6e-2.
TEST(SimStaticSolve, ClampedStretchNearLinearElasticForce) {
  Bar bar;
  const double eps = 1e-3;
  bar.hold_ends([&](Eigen::Vector3d p, bool pulled) {
    if (pulled) p.z() += eps * Bar::kL;
    return p;
  });
  Eigen::MatrixXd X;
  const StaticSolveSummary s = bar.solve("clamped", tight(), X);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  const auto [f, dL] = bar.force_and_stretch(X);
  const double expected = Bar::modulus() * Bar::kA * dL / Bar::kL;
  std::printf("clamped: force %.6e N, E* A dL / L %.6e N, relative error %.2e; against E A dL / L "
              "%.2e\n",
              f, expected, f / expected - 1, f / (Bar::kE * 1e-6 * Bar::kA * dL / Bar::kL) - 1);
  EXPECT_NEAR(f / expected, 1, 6e-2);
}

// 30% compression between clamped faces, in one solve from the rest shape.
TEST(SimStaticSolve, ThirtyPercentCompressionConvergesWithoutInversion) {
  Bar bar;
  bar.compress_ends(0.3);
  Eigen::MatrixXd X;
  const StaticSolveSummary s = bar.solve("compress 30%", StaticSolveOptions{}, X);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  EXPECT_GT(s.min_J, 0);
  EXPECT_EQ(s.min_J, bar.model.min_jacobian(X));
  const auto [f, dL] = bar.force_and_stretch(X);
  EXPECT_NEAR(dL, -0.3 * Bar::kL, 0.05 * Bar::kL);  // the springs are much stiffer than the bar
  EXPECT_LT(f, 0);
}

// A quarter-plus twist (1.5 rad) of one face in one solve: the full Newton step inverts a tet,
// the line search halves it, and the solve still converges. Measured: 8 iterations, one
// inversion halving, min J 0.959.
TEST(SimStaticSolve, TwistHalvesInvertingStepAndConverges) {
  Bar bar;
  const Eigen::Vector3d axis(2.5, 2.5, 0);
  bar.hold_ends([&](Eigen::Vector3d p, bool pulled) {
    if (pulled) p = Eigen::AngleAxisd(1.5, Eigen::Vector3d::UnitZ()) * (p - axis) + axis;
    return p;
  });
  Eigen::MatrixXd X;
  const StaticSolveSummary s = bar.solve("twist 1.5 rad", StaticSolveOptions{}, X);
  ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
  EXPECT_GT(s.inversion_halvings, 0);
  EXPECT_GT(bar.model.min_jacobian(X), 0);
}

// A twist in five steps with one solver kept across them, as hsim's frames: CG on the last
// factorization (StaticSolveOptions::reuse_factorization) gives the solution that a new
// factorization every Newton step gives, with fewer factorizations. Measured: 2 factorizations
// and 476 CG iterations for 51 Newton steps, against 48 factorizations for 48 steps; positions
// 2.8e-7 mm apart (both solves stop at a relative gradient of 1e-10).
TEST(SimStaticSolve, ReusedFactorizationGivesTheSameTwistWithFewerFactorizations) {
  const Eigen::Vector3d axis(2.5, 2.5, 0);
  Eigen::MatrixXd X[2];
  int factorizations[2] = {0, 0}, iterations[2] = {0, 0}, cg = 0;
  for (int reuse = 0; reuse < 2; ++reuse) {
    StaticSolveOptions o = tight();
    o.reuse_factorization = reuse == 1;
    CholmodSolver chol;
    X[reuse] = Bar().box.V;
    for (int step = 1; step <= 5; ++step) {
      Bar bar;
      bar.hold_ends([&](Eigen::Vector3d p, bool pulled) {
        if (pulled) p = Eigen::AngleAxisd(0.25 * step, Eigen::Vector3d::UnitZ()) * (p - axis) + axis;
        return p;
      });
      const StaticSolveSummary s = static_solve(bar.model, bar.springs, o, X[reuse], {}, &chol);
      print(reuse ? "twist step, reused factorization" : "twist step, factorized every step", s);
      ASSERT_EQ(s.status, SolveStatus::Converged) << s.message;
      factorizations[reuse] += s.factorizations;
      iterations[reuse] += s.iterations;
      if (reuse) cg += s.cg_iterations;
    }
  }
  const double apart = (X[0] - X[1]).rowwise().norm().maxCoeff();
  std::printf("factorizations %d (reused) and %d (every step) for %d and %d Newton steps, %d CG iterations; "
              "positions %.2e mm apart\n", factorizations[1], factorizations[0], iterations[1], iterations[0], cg, apart);
  EXPECT_EQ(factorizations[0], iterations[0]);
  EXPECT_LE(factorizations[1], 3);
  EXPECT_LT(apart, 4.5e-7);
}

// Beyond about 40% compression StVK softens (its 1D stress peaks at stretch 1/sqrt 3) and with
// nu = 0.3 the volume term is too weak to stop the collapse: the minimiser lies past J = 0.
// (nu = 0.495 measured the same at 50% and 70%.) Whatever the status, the line search must
// stop at the barrier and never accept an inverted tet. Measured (nu = 0.3, 50%):
// line_search_failed after 32 iterations, every halving for inversion, min J > 0.
TEST(SimStaticSolve, CollapseStopsAtInversionBarrier) {
  Bar bar;
  bar.compress_ends(0.5);
  StaticSolveOptions o;
  o.max_iterations = 12;
  Eigen::MatrixXd X;
  const StaticSolveSummary s = bar.solve("compress 50%, nu 0.3", o, X);
  EXPECT_GT(s.min_J, 0);
  EXPECT_GT(bar.model.min_jacobian(X), 0);
}

// Without the projection a strongly compressed start has an indefinite Hessian: reported as
// a status from CHOLMOD, not a crash.
TEST(SimStaticSolve, IndefiniteHessianIsAStatus) {
  Bar bar;
  bar.compress_ends(0.6);
  Eigen::MatrixXd X = bar.box.V;
  X.col(2) *= 0.4;
  for (Spring& s : bar.springs) s.target = X.row(s.vertex).transpose();
  StaticSolveOptions o;
  o.project_hessian = false;
  const StaticSolveSummary s = static_solve(bar.model, bar.springs, o, X);
  print("unprojected, 60% compressed start", s);
  EXPECT_EQ(s.status, SolveStatus::FactorizationFailed) << s.message;
  EXPECT_NE(s.message.find("not positive definite"), std::string::npos) << s.message;
}

TEST(SimStaticSolve, RestIsConvergedAtOnce) {
  Bar bar;
  bar.hold_ends([](Eigen::Vector3d p, bool) { return p; });
  Eigen::MatrixXd X = bar.box.V;
  const StaticSolveSummary s = static_solve(bar.model, bar.springs, tight(), X);
  EXPECT_EQ(s.status, SolveStatus::Converged);
  EXPECT_EQ(s.iterations, 0);
  EXPECT_EQ(X, bar.box.V);
}

TEST(SimStaticSolve, InvertedStartIsAStatusAndBadSpringThrows) {
  Bar bar;
  bar.hold_ends([](Eigen::Vector3d p, bool) { return p; });
  Eigen::MatrixXd X = bar.box.V;
  X.col(2) *= -1;
  EXPECT_EQ(static_solve(bar.model, bar.springs, tight(), X).status, SolveStatus::InvertedStart);
  bar.springs.push_back({100000, Eigen::Vector3d::Zero(), 10});
  X = bar.box.V;
  EXPECT_THROW(static_solve(bar.model, bar.springs, tight(), X), Error);
}

}  // namespace
}  // namespace hand::sim
