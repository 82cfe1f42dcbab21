#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hand/core/error.h"
#include "hand/seg/random_walker.h"
#include "hand/seg/segment.h"

using namespace hand;
using namespace hand::seg;

namespace {
struct Grid {
  Eigen::Vector3i dims;
  std::vector<float> g;
  std::vector<int> seeds;
  explicit Grid(Eigen::Vector3i d) : dims(d), g(d.prod(), 0.f), seeds(d.prod(), 0) {}
  std::size_t at(int i, int j, int k) const { return i + dims.x() * (j + static_cast<std::size_t>(dims.y()) * k); }
  WalkerProblem problem(int classes = 2, double beta = 100, Eigen::Vector3d spacing = {1, 1, 1}) const {
    WalkerProblem P;
    P.dims = dims;
    P.spacing = spacing;
    P.intensity = g.data();
    P.seeds = seeds.data();
    P.classes = classes;
    P.beta = beta;
    return P;
  }
};
}  // namespace

TEST(RandomWalker, ConstantSeedsGiveAConstantSolution) {
  // The graph Laplacian annihilates constants: seeds of one class only -> 1 everywhere.
  Grid G({9, 7, 5});
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& x : G.g) x = u(rng);
  G.seeds[G.at(0, 0, 0)] = 1;
  G.seeds[G.at(8, 6, 4)] = 1;
  for (Solver s : {Solver::ConjugateGradient, Solver::Cholmod}) {
    WalkerOptions o;
    o.solver = s;
    o.tolerance = 1e-10;
    WalkerResult r = solve_random_walker(G.problem(), o);
    for (std::size_t v = 0; v < G.g.size(); ++v) EXPECT_NEAR(r.probability[2 * v], 1.0, 1e-6);
  }
}

TEST(RandomWalker, UniformIntensityIsHarmonicEvenWithAnisotropicSpacing) {
  // Seeds on the two z faces of a uniform box: the probability is linear in z, whatever the
  // spacing (the 1/h² weights make the discrete problem the continuous one).
  Grid G({4, 5, 11});
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 4; ++i) {
      G.seeds[G.at(i, j, 0)] = 1;
      G.seeds[G.at(i, j, 10)] = 2;
    }
  WalkerOptions o;
  o.tolerance = 1e-12;
  WalkerResult r = solve_random_walker(G.problem(2, 100, {0.5, 0.5, 2.0}), o);
  for (int k = 0; k <= 10; ++k) EXPECT_NEAR(r.probability[2 * G.at(2, 3, k)], 1.0 - k / 10.0, 1e-6) << k;  // stored as float
}

TEST(RandomWalker, BrightCubeIsSegmentedAndSolversAgree) {
  Grid G({24, 24, 24});
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0, 0.03f);
  auto inside = [](int i, int j, int k) { return i >= 6 && i < 18 && j >= 8 && j < 16 && k >= 5 && k < 19; };
  for (int k = 0; k < 24; ++k)
    for (int j = 0; j < 24; ++j)
      for (int i = 0; i < 24; ++i) G.g[G.at(i, j, k)] = (inside(i, j, k) ? 0.9f : 0.1f) + noise(rng);
  G.seeds[G.at(12, 12, 12)] = 1;
  G.seeds[G.at(1, 1, 1)] = 2;
  G.seeds[G.at(22, 20, 3)] = 2;
  WalkerOptions cg, ch;
  cg.tolerance = 1e-8;
  ch.solver = Solver::Cholmod;
  WalkerResult a = solve_random_walker(G.problem(), cg), b = solve_random_walker(G.problem(), ch);
  int wrong = 0;
  double diff = 0;
  for (int k = 0; k < 24; ++k)
    for (int j = 0; j < 24; ++j)
      for (int i = 0; i < 24; ++i) {
        std::size_t v = G.at(i, j, k);
        wrong += (a.probability[2 * v] > 0.5f) != inside(i, j, k);
        diff = std::max(diff, static_cast<double>(std::abs(a.probability[2 * v] - b.probability[2 * v])));
      }
  EXPECT_EQ(wrong, 0);
  EXPECT_LT(diff, 1e-4);
  EXPECT_GT(a.iterations, 0);
  EXPECT_TRUE(a.converged);
}

namespace {
// A bone-like problem on an n^3 box: a bright core inside a dark shell in a medium background,
// with noise; seeds: a line through the core (class 1) and the box's faces (class 2).
Grid shell_cube(int n) {
  Grid G({n, n, n});
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0, 0.04f);
  auto in = [n](int i, int j, int k, double f) {
    const double c = (n - 1) / 2.0, h = f * n;
    return std::abs(i - c) < h && std::abs(j - c) < 0.6 * h && std::abs(k - c) < 0.8 * h;
  };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        G.g[G.at(i, j, k)] = (in(i, j, k, 0.3) ? 0.9f : in(i, j, k, 0.36) ? 0.1f : 0.55f) + noise(rng);
        if (i == 0 || j == 0 || k == 0 || i == n - 1 || j == n - 1 || k == n - 1) G.seeds[G.at(i, j, k)] = 2;
      }
  for (int i = n / 4; i < 3 * n / 4; ++i) G.seeds[G.at(i, n / 2, n / 2)] = 1;
  return G;
}
}  // namespace

TEST(RandomWalker, MultigridPreconditionedCgAgreesWithCholmod) {
  // 32^3: a hierarchy of several levels below the fine one; a tolerance that makes the CG
  // solution exact to ~1e-9 (the double path), so the two must agree far below label accuracy.
  const Grid G = shell_cube(32);
  WalkerOptions mg, ch;
  mg.tolerance = 1e-10;
  ch.solver = Solver::Cholmod;
  const WalkerResult a = solve_random_walker(G.problem(), mg), b = solve_random_walker(G.problem(), ch);
  double diff = 0;
  for (std::size_t v = 0; v < G.g.size(); ++v)
    diff = std::max(diff, static_cast<double>(std::abs(a.probability[2 * v] - b.probability[2 * v])));
  EXPECT_TRUE(a.converged);
  EXPECT_LT(diff, 1e-6);
  // The float path at the default tolerance: the same labels wherever the answer is not a
  // coin toss.
  const WalkerResult f = solve_random_walker(G.problem());
  int differ = 0;
  for (std::size_t v = 0; v < G.g.size(); ++v)
    differ += std::abs(b.probability[2 * v] - 0.5f) > 1e-3f && (f.probability[2 * v] > 0.5f) != (b.probability[2 * v] > 0.5f);
  EXPECT_EQ(differ, 0);
}

TEST(RandomWalker, MultigridIterationsBarelyGrowWithTheGrid) {
  // Jacobi-preconditioned CG needs O(n) iterations on an n^3 grid; the V-cycle's count should
  // stay nearly flat from 16^3 to 64^3 (64 times the unknowns), and be a fraction of Jacobi's.
  int mg16 = 0, mg64 = 0, jacobi64 = 0;
  for (int n : {16, 64}) {
    const Grid G = shell_cube(n);
    const WalkerResult r = solve_random_walker(G.problem());
    EXPECT_TRUE(r.converged) << n;
    (n == 16 ? mg16 : mg64) = r.iterations;
    if (n == 64) {
      WalkerOptions j;
      j.preconditioner = Preconditioner::Jacobi;
      jacobi64 = solve_random_walker(G.problem(), j).iterations;
    }
  }
  EXPECT_LE(mg64, 2 * mg16 + 2) << mg16 << " -> " << mg64;
  EXPECT_LE(5 * mg64, jacobi64) << mg64 << " vs Jacobi " << jacobi64;
}

namespace {
// |b - L_U x| / |b| of class 1's system (WalkerProblem's definition, unit spacing) for the
// solver's returned probabilities x, in double.
double relative_residual(const Grid& G, const WalkerResult& r, double beta = 100) {
  const Eigen::Vector3i d = G.dims;
  double rr = 0, bb = 0;
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        const std::size_t v = G.at(i, j, k);
        if (G.seeds[v] != 0) continue;
        double res = 0, b = 0;
        const int c[3] = {i, j, k};
        for (int a = 0; a < 3; ++a)
          for (int s : {-1, 1}) {
            int n[3] = {c[0], c[1], c[2]};
            n[a] += s;
            if (n[a] < 0 || n[a] >= d[a]) continue;
            const std::size_t u = G.at(n[0], n[1], n[2]);
            if (G.seeds[u] < 0) continue;
            const double dg = G.g[v] - G.g[u];
            const double w = std::max(1e-6, std::exp(-beta * dg * dg));
            res += w * (r.probability[2 * u] - r.probability[2 * v]);
            if (G.seeds[u] == 1) b += w;
          }
        rr += res * res;
        bb += b * b;
      }
  return std::sqrt(rr / bb);
}
}  // namespace

TEST(RandomWalker, CoarseGridStartMeetsTheToleranceInFewerIterations) {
  // Starting from the cold start corrected on the coarsest level must save CG iterations (here
  // the start alone meets the tolerance), and both runs must meet the tolerance by the true
  // residual of the returned probabilities (not only by CG's recurrence, which carries L p
  // through the red-black grid's fused update), with the same labels. (The double path's
  // iterations with the start: MultigridPreconditionedCgAgreesWithCholmod.)
  Grid G = shell_cube(48);
  for (int k = 20; k < 28; ++k)  // a hole outside the domain: slots without edges inside the box
    for (int j = 6; j < 12; ++j)
      for (int i = 6; i < 12; ++i) G.seeds[G.at(i, j, k)] = -1;
  WalkerOptions with, without;
  without.coarse_grid_start = false;
  const WalkerResult a = solve_random_walker(G.problem(), with);
  const WalkerResult b = solve_random_walker(G.problem(), without);
  EXPECT_TRUE(a.converged);
  EXPECT_TRUE(b.converged);
  EXPECT_LT(a.iterations, b.iterations);
  EXPECT_LT(relative_residual(G, a), 1.2 * with.tolerance);
  EXPECT_LT(relative_residual(G, b), 1.2 * without.tolerance);
  int differ = 0;
  for (std::size_t v = 0; v < G.g.size(); ++v)
    differ += std::abs(b.probability[2 * v] - 0.5f) > 1e-3f &&
              (a.probability[2 * v] > 0.5f) != (b.probability[2 * v] > 0.5f);
  EXPECT_EQ(differ, 0);
  // Jacobi (no hierarchy, so no coarse start) meets it too.
  WalkerOptions jacobi;
  jacobi.preconditioner = Preconditioner::Jacobi;
  const WalkerResult c = solve_random_walker(G.problem(), jacobi);
  EXPECT_TRUE(c.converged);
  EXPECT_LT(relative_residual(G, c), 1.2 * jacobi.tolerance);
}

TEST(RandomWalker, MultigridHandlesAPartOfTheDomainWithoutSeeds) {
  // Two halves cut apart by a wall outside the domain, seeds in one only: the other half is a
  // singular block of L_U (zero right-hand side there), and so is its coarsest level's. The
  // solve must still converge, finite, with the unseeded half near its start value (0.5; CG's
  // round-off moves it by 1e-4), as before the multigrid.
  Grid G({40, 20, 20});
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& x : G.g) x = u(rng);
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j) {
      G.seeds[G.at(20, j, k)] = -1;
      G.seeds[G.at(0, j, k)] = 1;
      G.seeds[G.at(19, j, k)] = 2;
    }
  const WalkerResult r = solve_random_walker(G.problem());
  EXPECT_TRUE(r.converged);
  for (std::size_t v = 0; v < G.g.size(); ++v) EXPECT_TRUE(std::isfinite(r.probability[2 * v])) << v;
  EXPECT_NEAR(r.probability[2 * G.at(30, 10, 10)], 0.5, 1e-3);
}

TEST(RandomWalker, MultiLabelSumsToOneAndOutsideVoxelsAreCut) {
  Grid G({12, 4, 4});
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 4; ++j) {
      G.seeds[G.at(0, j, k)] = 1;
      G.seeds[G.at(11, j, k)] = 2;
      G.seeds[G.at(5, j, k)] = -1;  // a wall outside the domain between the two halves
    }
  G.seeds[G.at(8, 1, 1)] = 3;
  WalkerOptions o;
  o.tolerance = 1e-10;
  WalkerResult r = solve_random_walker(G.problem(3), o);
  for (int i = 1; i < 5; ++i) EXPECT_NEAR(r.probability[3 * G.at(i, 2, 2)], 1.0, 1e-6) << i;  // left: class 1 only
  for (int i = 6; i < 11; ++i) {
    const float* p = &r.probability[3 * G.at(i, 2, 2)];
    EXPECT_NEAR(p[0], 0.0, 1e-6);
    EXPECT_NEAR(p[0] + p[1] + p[2], 1.0, 1e-6);
  }
}

TEST(RandomWalker, BadProblemsAreErrors) {
  Grid G({3, 3, 3});
  EXPECT_THROW(solve_random_walker(G.problem()), Error);  // no seeds
  G.seeds[0] = 7;
  EXPECT_THROW(solve_random_walker(G.problem()), Error);  // class out of range
  EXPECT_THROW(parse_solver("lu"), Error);
}

namespace {
// Two bright bars (bones 2 and 3) with a dark shell, a dark gap between them.
struct TwoBones {
  Volume mri, seeds;
  rig::Skeleton skeleton;
  TwoBones() : mri({40, 20, 20}, {0.5, 0.5, 0.5}, 0.05f), seeds({40, 20, 20}, {0.5, 0.5, 0.5}, 0.f) {
    seeds.kind = VoxelKind::Label;
    std::mt19937 rng(9);
    std::normal_distribution<float> noise(0, 0.03f);
    for (int k = 0; k < 20; ++k)
      for (int j = 0; j < 20; ++j)
        for (int i = 0; i < 40; ++i) {
          bool shell = j >= 5 && j < 15 && k >= 5 && k < 15 && ((i >= 3 && i < 19) || (i >= 21 && i < 37));
          bool core = j >= 6 && j < 14 && k >= 6 && k < 14 && ((i >= 4 && i < 18) || (i >= 22 && i < 36));
          mri.at(i, j, k) = (core ? 0.9f : shell ? 0.05f : 0.6f) + noise(rng);
        }
    for (int i = 6; i < 16; ++i) seeds.at(i, 10, 10) = 2;
    for (int i = 24; i < 34; ++i) seeds.at(i, 10, 10) = 3;
    for (int i = 0; i < 40; ++i) seeds.at(i, 2, 2) = 1;
    skeleton = rig::skeleton_from_json(
        nlohmann::json::parse(R"({"bones": [{"name": "r", "label": 2, "parent": null},
                                            {"name": "c", "label": 3, "parent": "r"},
                                            {"name": "x", "label": 4, "parent": "r"}]})"),
        "two bones");
  }
};
}  // namespace

TEST(SegmentBones, TwoBonesSeparatedByTheirShells) {
  TwoBones T;
  SegmentOptions o;
  o.margin_mm = 6;
  SegmentSummary S;
  testing::internal::CaptureStderr();
  Volume labels = segment_bones(T.mri, T.seeds, T.skeleton, o, &S);
  const std::string warnings = testing::internal::GetCapturedStderr();
  // One warning names every bone without seeds (a label map of one object had printed 26).
  EXPECT_NE(warnings.find("1 bone of the skeleton without seeds, skipped: x (4)"), std::string::npos) << warnings;
  int wrong = 0;
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j)
      for (int i = 0; i < 40; ++i) {
        bool core = j >= 6 && j < 14 && k >= 6 && k < 14;
        float want = core && i >= 4 && i < 18 ? 2.f : core && i >= 22 && i < 36 ? 3.f : 0.f;
        wrong += labels.at(i, j, k) != want;
      }
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(S.solved, 2);
  EXPECT_TRUE(S.bones[2].skipped);  // bone x has no seeds: warned and skipped
  o.strict = true;
  EXPECT_THROW(segment_bones(T.mri, T.seeds, T.skeleton, o), Error);
}

TEST(SegmentBones, IncrementalRunReusesUnchangedBones) {
  TwoBones T;
  SegmentOptions o;
  o.margin_mm = 4;
  SegmentSummary S1, S2;
  Volume first = segment_bones(T.mri, T.seeds, T.skeleton, o, &S1);
  PreviousRun prev{&first, segmentation_record(o, S1)};
  T.seeds.at(35, 10, 10) = 3;  // a new stroke voxel of bone 3, far from bone 2's domain
  Volume second = segment_bones(T.mri, T.seeds, T.skeleton, o, &S2, &prev);
  EXPECT_EQ(S2.reused, 1);
  EXPECT_EQ(S2.solved, 1);
  EXPECT_TRUE(S2.bones[0].reused);
  EXPECT_FALSE(S2.bones[1].reused);
}

TEST(SegmentBones, BadInputIsNamed) {
  TwoBones T;
  Volume other({40, 20, 21}, {0.5, 0.5, 0.5});
  EXPECT_THROW(check_segmentation_input(T.mri, other, "m.nii", "s.nii"), Error);
  Volume moved = T.seeds;
  moved.origin.x() += 3;
  try {
    check_segmentation_input(T.mri, moved, "m.nii", "s.nii");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("s.nii"), std::string::npos);
  }
  Volume nan = T.mri;
  nan.at(1, 1, 1) = std::nanf("");
  EXPECT_THROW(check_segmentation_input(nan, T.seeds, "m.nii", "s.nii"), Error);
  Volume empty;
  EXPECT_THROW(check_segmentation_input(empty, empty, "m.nii", "s.nii"), Error);
  T.seeds.at(0, 0, 0) = 9;  // not a bone of the skeleton
  EXPECT_THROW(segment_bones(T.mri, T.seeds, T.skeleton, SegmentOptions{}), Error);
}
