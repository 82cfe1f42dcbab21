#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/surface_distance.h"
#include "hand/seg/label_surface.h"

using namespace hand;

namespace {
constexpr double kPi = 3.14159265358979323846;

// An ellipsoid in world space: centre, radii along the columns of `axes`.
struct Ellipsoid {
  Eigen::Vector3d c, r;
  Eigen::Matrix3d axes;
  Eigen::Vector3d local(const Eigen::Vector3d& p) const { return axes.transpose() * (p - c); }
  bool inside(const Eigen::Vector3d& p) const { return local(p).cwiseQuotient(r).squaredNorm() < 1; }
  // Distance to the surface to first order: (k - 1) / |grad k| with k = |q / r|; off by
  // O(d² / radius) (below 1e-3 mm here).
  double distance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d q = local(p);
    const double k = q.cwiseQuotient(r).norm();
    const double g = q.cwiseQuotient(r.cwiseProduct(r)).norm() / k;
    return (k - 1) / g;
  }
};

// A grid tilted against the world axes (oblique, like hphantom --oblique) covering `box`
// around `centre`, 0.5 mm voxels.
Volume oblique_grid(const Eigen::Vector3d& centre, double half, double h = 0.5) {
  const int n = static_cast<int>(std::ceil(2 * half / h)) + 1;
  Volume v(Eigen::Vector3i(n, n, n), Eigen::Vector3d::Constant(h), 0.f);
  v.kind = VoxelKind::Label;
  v.direction = (Eigen::AngleAxisd(0.45, Eigen::Vector3d(1, 2, 3).normalized()) *
                 Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
                    .toRotationMatrix();
  v.origin = centre - v.direction * Eigen::Vector3d::Constant(half);
  return v;
}

void paint(Volume& v, const Ellipsoid& e, int label) {
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i)
        if (e.inside(v.world(i, j, k))) v.at(i, j, k) = static_cast<float>(label);
}

Ellipsoid test_ellipsoid() {
  Ellipsoid e;
  e.c = Eigen::Vector3d(12.3, -40.1, 7.7);
  e.r = Eigen::Vector3d(7, 4.5, 3);
  e.axes = Eigen::AngleAxisd(0.7, Eigen::Vector3d(-1, 1, 0.5).normalized()).toRotationMatrix();
  return e;
}

struct VertexError {
  double mean = 0, max = 0, bias = 0;  // bias: mean signed (outside > 0)
};
VertexError vertex_error(const TriMesh& m, const Ellipsoid& e) {
  VertexError r;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const double d = e.distance(m.V.row(i).transpose());
    r.mean += std::abs(d);
    r.bias += d;
    r.max = std::max(r.max, std::abs(d));
  }
  r.mean /= m.V.rows();
  r.bias /= m.V.rows();
  return r;
}
}  // namespace

TEST(LabelSurface, VoxelisedEllipsoidOnAnObliqueGridMeshesCloseToTheAnalyticSurface) {
  const Ellipsoid e = test_ellipsoid();
  Volume v = oblique_grid(e.c, 10);
  paint(v, e, 7);
  const double v_true = 4.0 / 3.0 * kPi * e.r.prod();
  // Measured (0.5 mm voxels, 0.4 mm facets, blur of one voxel), vertex to analytic surface:
  //   distance, no smoothing:  mean 0.035, max 0.178, bias -0.006 mm, volume -1.1%
  //   indicator, no smoothing: mean 0.039, max 0.187, bias -0.021 mm, volume -2.1%
  //   each smoothing step (lambda 1/2) shrinks by a further ~0.015 mm (h² / 4R at h ~ 0.45 mm)
  // The voxel centres pin the surface down to half a voxel (0.25 mm) where it runs along
  // the grid, far better on average.
  struct Case {
    seg::LabelImplicitKind kind;
    int smooth;
    double mean, max, bias_lo, bias_hi, volume;
  };
  const Case cases[] = {
      {seg::LabelImplicitKind::SignedDistance, 0, 0.045, 0.22, -0.02, 0.01, 0.02},
      {seg::LabelImplicitKind::SmoothedIndicator, 0, 0.05, 0.22, -0.035, 0.01, 0.03},
      {seg::LabelImplicitKind::SignedDistance, 2, 0.055, 0.22, -0.05, 0, 0.045},  // the defaults
      {seg::LabelImplicitKind::SmoothedIndicator, 2, 0.065, 0.22, -0.065, 0, 0.055},
  };
  for (const Case& c : cases) {
    seg::LabelSurfaceOptions o;
    o.kind = c.kind;
    o.smooth_iterations = c.smooth;
    seg::LabelSurfaceSummary s;
    const TriMesh m = seg::label_surface(v, 7, o, &s);
    const VertexError err = vertex_error(m, e);
    const std::string what = std::string(c.kind == seg::LabelImplicitKind::SignedDistance
                                             ? "distance"
                                             : "indicator") +
                             ", " + std::to_string(c.smooth) + " smoothing steps";
    RecordProperty(what + ": mean_mm", std::to_string(err.mean));
    RecordProperty(what + ": max_mm", std::to_string(err.max));
    EXPECT_LT(err.mean, c.mean) << what;
    EXPECT_LT(err.max, c.max) << what;
    EXPECT_GT(err.bias, c.bias_lo) << what;
    EXPECT_LT(err.bias, c.bias_hi) << what;
    EXPECT_EQ(s.status, seg::SurfaceStatus::Ok) << s.message;
    EXPECT_TRUE(s.closed && s.manifold && s.oriented) << what;
    EXPECT_EQ(s.self_intersections, 0) << what;
    EXPECT_EQ(s.faces, m.F.rows());
    const mesh::MeshStats st = mesh::mesh_stats(m.V, m.F);
    EXPECT_TRUE(st.closed && st.manifold && st.oriented) << what;
    EXPECT_EQ(st.components, 1) << what;
    EXPECT_EQ(st.euler, 2) << what;
    EXPECT_NEAR(st.volume, v_true, c.volume * v_true) << what;
  }
}

TEST(LabelSurface, CurvatureCorrectionRemovesTheBlurShrinkage) {
  const Ellipsoid e = test_ellipsoid();
  Volume v = oblique_grid(e.c, 10);
  paint(v, e, 3);
  seg::LabelSurfaceOptions o;
  o.sigma_mm = 1.0;  // two voxels: shrinks the 3 mm axis visibly (sigma² H ~ 0.2 mm)
  o.smooth_iterations = 0;
  const VertexError corrected = vertex_error(seg::label_surface(v, 3, o), e);
  o.curvature_correction = false;
  const VertexError blurred = vertex_error(seg::label_surface(v, 3, o), e);
  EXPECT_LT(blurred.bias, -0.08);  // inside
  EXPECT_LT(std::abs(corrected.bias), 0.03);
}

TEST(LabelSurface, ParallelMeshingIsDeterministicAndEqualsOneByOne) {
  Ellipsoid a = test_ellipsoid(), b = a, c = a;
  b.c += Eigen::Vector3d(0, 0, 8);
  b.r = Eigen::Vector3d(3, 2.5, 2);
  c.c += Eigen::Vector3d(-5, 5, -6);
  c.r = Eigen::Vector3d(2.5, 2.5, 2.5);
  Volume v = oblique_grid(a.c, 14);
  paint(v, a, 2);
  paint(v, b, 5);
  paint(v, c, 9);
  EXPECT_EQ(seg::present_labels(v), (std::vector<int>{2, 5, 9}));
  const std::vector<int> ids = {9, 2, 5};
  std::vector<seg::LabelSurfaceSummary> s1, s2;
  const std::vector<TriMesh> m1 = seg::label_surfaces(v, ids, {}, &s1);
  const std::vector<TriMesh> m2 = seg::label_surfaces(v, ids, {}, &s2);
  ASSERT_EQ(m1.size(), 3u);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    EXPECT_EQ(s1[i].label, ids[i]);
    EXPECT_EQ(s1[i].status, seg::SurfaceStatus::Ok) << s1[i].message;
    EXPECT_TRUE(m1[i].V == m2[i].V) << ids[i];  // bitwise
    EXPECT_TRUE(m1[i].F == m2[i].F) << ids[i];
    const TriMesh one = seg::label_surface(v, ids[i]);
    EXPECT_TRUE(one.V == m1[i].V) << ids[i];
    EXPECT_TRUE(one.F == m1[i].F) << ids[i];
  }
  // Each mesh is its own ellipsoid's (the others are millimetres away; the 2 mm axes
  // shrink most under smoothing).
  EXPECT_LT(vertex_error(m1[0], c).mean, 0.1);
  EXPECT_LT(vertex_error(m1[1], a).mean, 0.1);
  EXPECT_LT(vertex_error(m1[2], b).mean, 0.1);
}

TEST(LabelSurface, AnisotropicVoxels) {
  // 0.4 x 0.4 x 1 mm, axis-aligned: the blur and the distance transform follow the spacing.
  Ellipsoid e;
  e.c = Eigen::Vector3d(1, 2, 3);
  e.r = Eigen::Vector3d(5, 4, 6);
  e.axes = Eigen::Matrix3d::Identity();
  Volume v(Eigen::Vector3i(40, 36, 20), Eigen::Vector3d(0.4, 0.4, 1.0), 0.f);
  v.kind = VoxelKind::Label;
  v.origin = e.c - Eigen::Vector3d(0.4 * 19.5, 0.4 * 17.5, 9.5);
  paint(v, e, 4);
  seg::LabelSurfaceSummary s;
  const TriMesh m = seg::label_surface(v, 4, {}, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Ok) << s.message;
  // Measured 0.050 mm (0.058 with the smoothed indicator): hardly worse than at 0.5 mm.
  EXPECT_LT(vertex_error(m, e).mean, 0.07);
}

TEST(LabelSurface, LabelTouchingTheVolumeBorderIsClosedJustBeyondIt) {
  Ellipsoid e = test_ellipsoid();
  Volume v = oblique_grid(e.c + e.axes.col(0) * 4, 6);  // cuts the ellipsoid off
  paint(v, e, 2);
  seg::LabelSurfaceSummary s;
  const TriMesh m = seg::label_surface(v, 2, {}, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Ok) << s.message;
  EXPECT_TRUE(s.closed);
  // Nothing beyond one voxel outside the grid.
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const Eigen::Vector3d q = v.continuous_index(m.V.row(i).transpose());
    for (int a = 0; a < 3; ++a) {
      EXPECT_GT(q[a], -1.0);
      EXPECT_LT(q[a], v.dims[a]);
    }
  }
}

TEST(LabelSurface, LargestComponentDropsSpecks) {
  Ellipsoid big = test_ellipsoid(), speck = big;
  speck.c += big.axes.col(2) * 6;
  speck.r = Eigen::Vector3d(1.2, 1.2, 1.2);
  Volume v = oblique_grid(big.c, 10);
  paint(v, big, 6);
  paint(v, speck, 6);
  seg::LabelSurfaceSummary s;
  const TriMesh one = seg::label_surface(v, 6, {}, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Ok);
  EXPECT_EQ(s.components, 2);
  EXPECT_EQ(s.dropped_components, 1);
  EXPECT_EQ(mesh::mesh_stats(one.V, one.F).components, 1);
  seg::LabelSurfaceOptions o;
  o.largest_component = false;
  const TriMesh both = seg::label_surface(v, 6, o, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Ok);
  EXPECT_EQ(s.components, 2);
  EXPECT_EQ(s.dropped_components, 0);
  EXPECT_GT(both.F.rows(), one.F.rows());
}

TEST(LabelSurface, PreserveVolumeKeepsTheUnsmoothedVolume) {
  const Ellipsoid e = test_ellipsoid();
  Volume v = oblique_grid(e.c, 10);
  paint(v, e, 2);
  seg::LabelSurfaceOptions o;
  o.smooth_iterations = 0;
  seg::LabelSurfaceSummary raw, plain, kept;
  seg::label_surface(v, 2, o, &raw);
  o.smooth_iterations = 4;
  seg::label_surface(v, 2, o, &plain);
  o.preserve_volume = true;
  seg::label_surface(v, 2, o, &kept);
  EXPECT_LT(plain.volume_mm3, raw.volume_mm3 - 1e-3 * raw.volume_mm3);  // plain smoothing shrinks
  EXPECT_NEAR(kept.volume_mm3, raw.volume_mm3, 1e-9 * raw.volume_mm3);
}

TEST(LabelSurface, MissingOrTinyLabelIsAStatusNotAnException) {
  Volume v = oblique_grid(Eigen::Vector3d::Zero(), 4);
  v.at(8, 8, 8) = 3;  // one voxel: nothing survives the blur
  seg::LabelSurfaceSummary s;
  TriMesh m = seg::label_surface(v, 3, {}, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Empty);
  EXPECT_EQ(s.voxels, 1u);
  EXPECT_EQ(m.F.rows(), 0);
  m = seg::label_surface(v, 4, {}, &s);
  EXPECT_EQ(s.status, seg::SurfaceStatus::Empty);
  EXPECT_EQ(s.voxels, 0u);
}

TEST(LabelSurface, RejectsVolumesThatAreNotLabelMaps) {
  Volume v = oblique_grid(Eigen::Vector3d::Zero(), 3);
  v.at(1, 1, 1) = 2;
  EXPECT_NO_THROW(seg::check_label_map(v));
  Volume intensity = v;
  intensity.kind = VoxelKind::Intensity;
  EXPECT_THROW(seg::label_surface(intensity, 2), Error);
  Volume nan = v;
  nan.at(2, 3, 4) = NAN;
  try {
    seg::present_labels(nan);
    ADD_FAILURE() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("(2, 3, 4)"), std::string::npos) << e.what();
  }
  Volume fraction = v;
  fraction.at(0, 0, 0) = 2.5f;
  EXPECT_THROW(seg::label_surfaces(fraction, {2}), Error);
  seg::LabelSurfaceOptions bad;
  bad.facet_size_mm = 0;
  EXPECT_THROW(seg::label_surface(v, 2, bad), Error);
  bad = {};
  bad.smooth_lambda = 1.5;
  EXPECT_THROW(seg::label_surface(v, 2, bad), Error);
}
