// Intensity refinement of a rigid bone motion on scans rendered in code: a bone-like shape
// (bright marrow, dark shell, intermediate surroundings, with partial volumes) scanned in a
// neutral and a moved pose; the refinement must recover the known motion from a start a few
// degrees off, with noise, a different bias field and a foreign structure near the bone.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <set>
#include <tuple>
#include <random>

#include "hand/core/error.h"
#include "hand/reg/image_refine.h"
#include "hand/reg/register_pose.h"

using namespace hand;

namespace {

constexpr double kPi = 3.14159265358979323846;

double capsule(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  const Eigen::Vector3d ab = b - a;
  const double h = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - h * ab).norm() - r;
}

// Signed distance-like function of a small bone without symmetries (mm, < 0 inside).
double bone(const Eigen::Vector3d& p) {
  double d = capsule(p, Eigen::Vector3d(-7, 0, 0), Eigen::Vector3d(7, 0, 0), 3.0);
  d = std::min(d, (p - Eigen::Vector3d(6.5, 1.0, 0.5)).norm() - 4.0);
  d = std::min(d, (p - Eigen::Vector3d(-5, -1, 2.5)).norm() - 2.2);
  return d;
}

// Tissue intensity at a point of the bone's own frame: marrow 1.0 deeper than 1 mm, shell 0.15,
// soft tissue 0.55.
double tissue(const Eigen::Vector3d& p) {
  const double d = bone(p);
  return d < -1.0 ? 1.0 : d < 0 ? 0.15 : 0.55;
}

Eigen::Isometry3d motion(double degrees, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
  M.linear() = Eigen::AngleAxisd(degrees * kPi / 180, axis.normalized()).toRotationMatrix();
  M.translation() = t;
  return M;
}

// A 0.5 mm scan of the scene `value` (world point -> intensity), 4x4x4 samples per voxel
// (partial volumes), times `bias`, plus Gaussian noise of sigma `noise`.
Volume scan(const std::function<double(const Eigen::Vector3d&)>& value, double noise, unsigned seed,
            const std::function<double(const Eigen::Vector3d&)>& bias = nullptr) {
  Volume v(Eigen::Vector3i(56, 50, 32), Eigen::Vector3d::Constant(0.5));
  v.origin = Eigen::Vector3d(-13.75, -8.75, -7.75);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, noise);
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i) {
        double s = 0;
        for (int q = 0; q < 64; ++q) {
          const Eigen::Vector3d off((q % 4 - 1.5) / 4, (q / 4 % 4 - 1.5) / 4, (q / 16 - 1.5) / 4);
          s += value(v.world(Eigen::Vector3d(i, j, k) + off));
        }
        const Eigen::Vector3d x = v.world(i, j, k);
        v.at(i, j, k) = static_cast<float>(s / 64 * (bias ? bias(x) : 1.0) + (noise > 0 ? n(rng) : 0.0));
      }
  return v;
}

// The neutral scene's cancellous label (label 7), on the grid of `like`.
Volume labels_of(const Volume& like) {
  Volume l = like;
  l.kind = VoxelKind::Label;
  for (int k = 0; k < l.dims.z(); ++k)
    for (int j = 0; j < l.dims.y(); ++j)
      for (int i = 0; i < l.dims.x(); ++i) l.at(i, j, k) = bone(l.world(i, j, k)) < -1.0 ? 7.f : 0.f;
  return l;
}

struct Errors {
  double deg, mm;
};
Errors errors(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B, const Eigen::Vector3d& at) {
  return {Eigen::AngleAxisd(A.linear() * B.linear().transpose()).angle() * 180 / kPi, (A * at - B * at).norm()};
}

struct Case {
  Volume neutral, labels;
  Eigen::Isometry3d truth = motion(25, Eigen::Vector3d(0.3, 1, 0.4), Eigen::Vector3d(0.8, -0.6, 0.4));
  Eigen::Isometry3d start = motion(3, Eigen::Vector3d(1, -0.2, 0.5), Eigen::Vector3d(0.3, 0.2, -0.2)) * truth;
};

Case make_case(double noise) {
  Case c;
  c.neutral = scan(tissue, noise, 1);
  c.labels = labels_of(c.neutral);
  return c;
}

// Refines the case's start on `pose`, prints and returns the errors against the truth.
Errors refine(const Case& c, const Volume& pose, const char* what, reg::ImageRefineSummary& s) {
  const auto t = reg::image_templates(c.neutral, c.labels, {7});
  const Eigen::Isometry3d T = reg::refine_with_image(t[0], pose, c.start, {}, &s);
  const Errors e = errors(T, c.truth, t[0].centroid);
  std::printf("%s: %.4f deg, %.5f mm after %d iterations (%s)\n", what, e.deg, e.mm, s.iterations,
              s.accepted ? "accepted" : s.message.c_str());
  return e;
}

}  // namespace

TEST(ImageRefine, TemplateHoldsTheBandAroundTheLabelOnly) {
  const Case c = make_case(0);
  reg::ImageRefineOptions o;
  const auto t = reg::image_templates(c.neutral, c.labels, {7, 9}, o);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[1].points.cols(), 0);  // label 9 has no voxel
  ASSERT_GT(t[0].points.cols(), 1000);
  for (Eigen::Index k = 0; k < t[0].points.cols(); ++k) {
    // Label boundary at bone = -1: inside at most inner_mm (+ half a voxel's diagonal), outside
    // at most outer_mm.
    const double d = bone(t[0].points.col(k)) + 1.0;
    ASSERT_GT(d, -o.inner_mm - 0.5) << k;
    ASSERT_LT(d, o.outer_mm + 0.5) << k;
  }
}

// Completeness, by brute force: the template holds exactly the label's voxels within inner_mm
// of an outside voxel and the outside voxels within outer_mm of a label voxel (voxel-centre
// distances; one label, so none is dropped for a neighbour). The nearest voxel of the other
// class always lies on the boundary (a step from it towards the voxel would be nearer), so
// only boundary voxels are searched.
TEST(ImageRefine, TemplateHoldsTheWholeBand) {
  const Case c = make_case(0);
  reg::ImageRefineOptions o;
  const auto t = reg::image_templates(c.neutral, c.labels, {7}, o);
  const Volume& L = c.labels;
  auto inside = [&](int i, int j, int k) { return L.at(i, j, k) == 7.f; };
  std::vector<Eigen::Vector3d> edge_in, edge_out;  // voxels with a 6-neighbour of the other class
  for (int k = 0; k < L.dims.z(); ++k)
    for (int j = 0; j < L.dims.y(); ++j)
      for (int i = 0; i < L.dims.x(); ++i) {
        const Eigen::Vector3i v(i, j, k);
        bool edge = false;
        for (int a = 0; a < 3 && !edge; ++a)
          for (int d : {-1, 1}) {
            Eigen::Vector3i u = v;
            u[a] += d;
            if ((u.array() < 0).any() || (u.array() >= L.dims.array()).any()) continue;
            if (inside(u.x(), u.y(), u.z()) != inside(i, j, k)) edge = true;
          }
        if (edge) (inside(i, j, k) ? edge_in : edge_out).push_back(L.world(i, j, k));
      }
  ASSERT_GT(edge_in.size(), 100u);
  std::set<std::tuple<int, int, int>> want, got;
  for (int k = 0; k < L.dims.z(); ++k)
    for (int j = 0; j < L.dims.y(); ++j)
      for (int i = 0; i < L.dims.x(); ++i) {
        const Eigen::Vector3d x = L.world(i, j, k);
        const bool in = inside(i, j, k);
        const double limit = in ? o.inner_mm : o.outer_mm;
        bool near = false;
        for (const Eigen::Vector3d& y : in ? edge_out : edge_in)
          if ((x - y).squaredNorm() <= limit * limit + 1e-9) {
            near = true;
            break;
          }
        if (near) want.insert({i, j, k});
      }
  for (Eigen::Index q = 0; q < t[0].points.cols(); ++q) {
    const Eigen::Vector3d u = L.continuous_index(t[0].points.col(q));
    got.insert({static_cast<int>(std::lround(u.x())), static_cast<int>(std::lround(u.y())),
                static_cast<int>(std::lround(u.z()))});
  }
  EXPECT_EQ(got.size(), static_cast<std::size_t>(t[0].points.cols()));  // no voxel twice
  EXPECT_EQ(got, want);
  std::printf("band: %zu voxels (%zu label voxels on the boundary)\n", want.size(), edge_in.size());
}

TEST(ImageRefine, RecoversAKnownMotionWithoutNoise) {
  const Case c = make_case(0);
  const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0, 2);
  reg::ImageRefineSummary s;
  const Errors e = refine(c, pose, "no noise", s);
  EXPECT_TRUE(s.accepted) << s.message;
  EXPECT_LT(s.residual_final, s.residual_initial);
  EXPECT_GT(errors(c.start, c.truth, Eigen::Vector3d::Zero()).deg, 2.9);
  // Measured: 0.026° / 0.002 mm from a 3° / 0.4 mm start.
  EXPECT_LT(e.deg, 0.06);
  EXPECT_LT(e.mm, 0.005);
}

TEST(ImageRefine, RecoversAKnownMotionThroughNoiseAndAnotherBiasField) {
  const Case c = make_case(0.03);
  // The pose scan: other noise, and a bias field that varies 20% across the bone.
  const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0.03, 2,
                           [](const Eigen::Vector3d& x) { return 1.1 + 0.1 * x.x() / 10 - 0.05 * x.y() / 10; });
  reg::ImageRefineSummary s;
  const Errors e = refine(c, pose, "noise and bias", s);
  EXPECT_TRUE(s.accepted) << s.message;
  // Measured: 0.064° / 0.005 mm.
  EXPECT_LT(e.deg, 0.3) << s.iterations << " iterations";
  EXPECT_LT(e.mm, 0.03);
}

TEST(ImageRefine, ToleratesAForeignStructureInTheBand) {
  const Case c = make_case(0.03);
  // A dark tendon-like rod that is not in the neutral scan passes along the bone in the pose.
  const Volume pose = scan(
      [&](const Eigen::Vector3d& y) {
        const Eigen::Vector3d p = c.truth.inverse() * y;
        return capsule(p, Eigen::Vector3d(-8, 0, 4.6), Eigen::Vector3d(2, 0, 4.6), 1.0) < 0 ? 0.15 : tissue(p);
      },
      0.03, 2);
  reg::ImageRefineSummary s;
  const Errors e = refine(c, pose, "foreign structure", s);
  EXPECT_TRUE(s.accepted) << s.message;
  // Measured: 0.17° / 0.002 mm.
  EXPECT_LT(e.deg, 0.7);
  EXPECT_LT(e.mm, 0.05);
}

TEST(ImageRefine, KeepsTheStartWhenTheScanHasNothingToMatch) {
  const Case c = make_case(0);
  const auto t = reg::image_templates(c.neutral, c.labels, {7});
  Volume flat = c.neutral;
  std::fill(flat.data.begin(), flat.data.end(), 0.5f);
  reg::ImageRefineSummary s;
  // A flat pose scan: nothing to match.
  Eigen::Isometry3d T = reg::refine_with_image(t[0], flat, c.start, {}, &s);
  EXPECT_FALSE(s.accepted);
  EXPECT_FALSE(s.message.empty());
  EXPECT_TRUE(T.isApprox(c.start));
  // A start that puts the bone outside the pose scan.
  T = reg::refine_with_image(t[0], c.neutral, motion(0, Eigen::Vector3d::UnitX(), Eigen::Vector3d(500, 0, 0)), {}, &s);
  EXPECT_FALSE(s.accepted);
  EXPECT_NE(s.message.find("outside"), std::string::npos) << s.message;
}

TEST(ImageRefine, RejectsScansOnAnotherGridThanTheirLabels) {
  const Case c = make_case(0);
  Volume other = c.labels;
  other.origin.x() += 1.0;
  EXPECT_THROW(reg::image_templates(c.neutral, other, {7}), Error);
}

TEST(ImageRefine, RefinePoseRefinesEveryPlacedBone) {
  const Case c = make_case(0);
  const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0, 2);
  const auto t = reg::image_templates(c.neutral, c.labels, {7, 9});
  std::vector<reg::BoneRegistration> bones(2);
  bones[0].present = true;
  bones[0].summary.icp.status = reg::IcpStatus::Converged;
  bones[0].transform = c.start;
  bones[1].present = true;  // empty template: left alone
  bones[1].summary.icp.status = reg::IcpStatus::Converged;
  reg::refine_pose(t, pose, bones);
  EXPECT_TRUE(bones[0].image_tried);
  EXPECT_TRUE(bones[0].image.accepted);
  EXPECT_LT(errors(bones[0].transform, c.truth, t[0].centroid).deg, 0.06);
  EXPECT_FALSE(bones[1].image_tried);
  EXPECT_THROW(reg::refine_pose({t[0]}, pose, bones), Error);
}

// Two bones side by side (labels 7 and 8, 1.5 mm apart along the shaft): when both move alike, the second pass
// adds the neighbour's voxels to each; when the neighbour moves otherwise, it does not.
TEST(ImageRefine, SecondPassUsesNeighboursThatMovedAlike) {
  auto other = [](const Eigen::Vector3d& p) {
    return std::min(capsule(p, Eigen::Vector3d(-6, 7, 0), Eigen::Vector3d(2, 7, 0), 2.5),
                    (p - Eigen::Vector3d(-2, 7, 3.3)).norm() - 1.6);
  };
  auto scene = [&](const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
    return [=](const Eigen::Vector3d& y) {
      const Eigen::Vector3d p = A.inverse() * y, q = B.inverse() * y;
      const double d = other(q);
      if (d < 0) return d < -1.0 ? 1.0 : 0.15;
      return tissue(p);
    };
  };
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const Volume neutral = scan(scene(I, I), 0.03, 1);
  Volume labels = labels_of(neutral);
  for (int k = 0; k < labels.dims.z(); ++k)
    for (int j = 0; j < labels.dims.y(); ++j)
      for (int i = 0; i < labels.dims.x(); ++i)
        if (other(labels.world(i, j, k)) < -1.0) labels.at(i, j, k) = 8.f;
  const auto t = reg::image_templates(neutral, labels, {7, 8});
  ASSERT_GT((t[0].neighbour.array() == 8).count(), 0);  // voxels of 7's band nearer to 8
  std::printf("own %ld, nearer 8: %ld\n", static_cast<long>((t[0].neighbour.array() == 0).count()),
              static_cast<long>((t[0].neighbour.array() == 8).count()));
  const Eigen::Isometry3d truth = motion(6, Eigen::Vector3d(0.2, 0.3, 1), Eigen::Vector3d(0.4, -0.3, 0.2));
  for (const bool alike : {true, false}) {
    const Eigen::Isometry3d B = alike ? truth : motion(15, Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 0, 1)) * truth;
    const Volume pose = scan(scene(truth, B), 0.03, 2);
    std::vector<reg::BoneRegistration> bones(2);
    for (int b = 0; b < 2; ++b) {
      bones[b].present = true;
      bones[b].summary.icp.status = reg::IcpStatus::Converged;
      bones[b].transform = motion(2, Eigen::Vector3d(1, 1, 0), Eigen::Vector3d(0.1, 0, 0)) * (b ? B : truth);
    }
    reg::refine_pose(t, pose, bones);
    ASSERT_TRUE(bones[0].image.accepted) << bones[0].image.message;
    std::printf("%s: 7 %.3f deg, 8 %.3f deg\n", alike ? "alike" : "apart", errors(bones[0].transform, truth, t[0].centroid).deg, errors(bones[1].transform, B, t[1].centroid).deg);
    EXPECT_EQ(bones[0].image.neighbours, alike ? 1 : 0) << (alike ? "alike" : "apart");
    EXPECT_LT(errors(bones[0].transform, truth, t[0].centroid).deg, 0.5) << (alike ? "alike" : "apart");
    EXPECT_LT(errors(bones[1].transform, B, t[1].centroid).deg, 1.0) << (alike ? "alike" : "apart");
  }
}

// NaN voxels in the pose scan (a corrupt or masked scan) are left out, not fatal to the bone.
TEST(ImageRefine, SkipsNonFiniteVoxelsOfThePoseScan) {
  const Case c = make_case(0);
  Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0, 2);
  // One voxel in 10,000; the blur spreads each over its kernel (7³ voxels): 3% of the scan.
  for (std::size_t i = 0; i < pose.data.size(); i += 9973) pose.data[i] = std::numeric_limits<float>::quiet_NaN();
  reg::ImageRefineSummary s;
  const Errors e = refine(c, pose, "NaN voxels", s);
  EXPECT_TRUE(s.accepted) << s.message;
  EXPECT_LT(e.deg, 0.1);  // measured: 0.042° (0.026° without the NaNs)
  EXPECT_LT(e.mm, 0.01);
}

// The same recovery on scans whose voxel axes are tilted against the world (oblique sform).
TEST(ImageRefine, RecoversAKnownMotionOnObliqueGrids) {
  Case c = make_case(0);
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  auto oblique = [&](const std::function<double(const Eigen::Vector3d&)>& f, unsigned seed) {
    // Rendered on a grid tilted about the scene's centre, noise-free.
    Volume v = scan([&](const Eigen::Vector3d& x) { return f(tilt * x); }, 0, seed);
    v.direction = tilt;
    v.origin = tilt * v.origin;
    return v;
  };
  c.neutral = oblique(tissue, 1);
  c.labels = labels_of(c.neutral);
  const Volume pose = oblique([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 2);
  reg::ImageRefineSummary s;
  const Errors e = refine(c, pose, "oblique grids", s);
  EXPECT_TRUE(s.accepted) << s.message;
  // Measured: 0.076° / 0.0009 mm (0.026° on the straight grid).
  EXPECT_LT(e.deg, 0.15);
  EXPECT_LT(e.mm, 0.005);
}

// The reported uncertainty grows with the noise, and a result less sure than max_sigma_deg,
// whose start is within `significance` sigmas, is not used: at fifty times the noise the small
// bone's rotation is no longer pinned. At low noise the residual is mostly model misfit
// (interpolation, partial volumes), so sigma is conservative: measured 0.36° against an actual
// error of 0.06°.
TEST(ImageRefine, TooUncertainResultsKeepTheStart) {
  reg::ImageRefineSummary quiet, loud;
  {
    const Case c = make_case(0.03);
    const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0.03, 2);
    refine(c, pose, "noise 0.03", quiet);
  }
  const Case c = make_case(1.5);
  const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 1.5, 2);
  const Eigen::Isometry3d T = reg::refine_with_image(reg::image_templates(c.neutral, c.labels, {7})[0], pose,
                                                     c.start, {}, &loud);
  std::printf("rotation sigma %.3f deg at noise 0.03, %.3f deg at 1.5 (%s)\n", quiet.sigma_deg, loud.sigma_deg,
              loud.message.c_str());
  EXPECT_TRUE(quiet.accepted);
  EXPECT_LT(quiet.sigma_deg, 0.6);
  EXPECT_GT(loud.sigma_deg, 2.5 * quiet.sigma_deg);
  EXPECT_GT(loud.sigma_deg, 2.0);
  EXPECT_FALSE(loud.accepted);
  EXPECT_NE(loud.message.find("uncertain"), std::string::npos) << loud.message;
  EXPECT_TRUE(T.isApprox(c.start));
}

// image_residual, which refine_pose uses to compare hypotheses at one robust scale: at the
// match found and the refinement's own scale it is the refinement's final residual; the start
// and a far motion score worse; a motion out of the scan scores +inf.
TEST(ImageRefine, ResidualAtOneScaleRanksMotions) {
  const Case c = make_case(0.03);
  const Volume pose = scan([&](const Eigen::Vector3d& y) { return tissue(c.truth.inverse() * y); }, 0.03, 5);
  const auto t = reg::image_templates(c.neutral, c.labels, {7});
  reg::ImageRefineSummary s;
  reg::refine_with_image(t[0], pose, c.start, {}, &s);
  ASSERT_TRUE(s.accepted) << s.message;
  ASSERT_GT(s.scale, 0);
  const double at_found = reg::image_residual(t[0], pose, s.found, s.scale);
  EXPECT_NEAR(at_found, s.residual_final, 1e-9 + 1e-6 * s.residual_final);
  EXPECT_NEAR(reg::image_residual(t[0], pose, c.start, s.scale), s.residual_initial, 1e-6 * s.residual_initial);
  EXPECT_GT(reg::image_residual(t[0], pose, c.start, s.scale), 1.1 * at_found);
  const Eigen::Isometry3d off = motion(10, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::Zero()) * s.found;
  EXPECT_GT(reg::image_residual(t[0], pose, off, s.scale), reg::image_residual(t[0], pose, c.start, s.scale));
  const Eigen::Isometry3d away = motion(0, Eigen::Vector3d::UnitX(), Eigen::Vector3d(1000, 0, 0)) * s.found;
  EXPECT_EQ(reg::image_residual(t[0], pose, away, s.scale), std::numeric_limits<double>::infinity());
  EXPECT_THROW(reg::image_residual(t[0], pose, s.found, 0), Error);
}
