#include "hand/reg/image_refine.h"

#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "hand/core/distance_transform.h"
#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/io/gaussian_blur.h"

namespace hand::reg {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

struct Box {
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max());
  Eigen::Vector3i hi = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
  bool empty() const { return lo.x() > hi.x(); }
};

// Trilinear value and world gradient of a volume at a world point; false outside the index
// box [first, last] (default: the grid) or where the values are not finite.
class Sampler {
 public:
  explicit Sampler(const Volume& v) : Sampler(v, Eigen::Vector3i::Zero(), v.dims - Eigen::Vector3i::Ones()) {}
  Sampler(const Volume& v, const Eigen::Vector3i& first, const Eigen::Vector3i& last) : v_(v) {
    const Eigen::Matrix3d M = v.direction * v.spacing.asDiagonal();
    Minv_ = M.inverse();
    MinvT_ = Minv_.transpose();
    lo_ = first.cwiseMax(0).cast<double>();
    top_ = last.cwiseMin(v.dims - Eigen::Vector3i::Ones()).cast<double>();
  }
  bool operator()(const Eigen::Vector3d& y, double& value, Eigen::Vector3d& grad) const {
    return at_index(Minv_ * (y - v_.origin), value, grad);
  }
  /// Continuous voxel index of world points moved by T: u = A p + b.
  void index_map(const Eigen::Isometry3d& T, Eigen::Matrix3d& A, Eigen::Vector3d& b) const {
    A = Minv_ * T.linear();
    b = Minv_ * (T.translation() - v_.origin);
  }
  /// As operator(), at the continuous voxel index u.
  bool at_index(const Eigen::Vector3d& u, double& value, Eigen::Vector3d& grad) const {
    // Written so that a NaN coordinate fails too.
    if (!((u.array() >= lo_.array()).all() && (u.array() <= top_.array()).all())) return false;
    int i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      i0[a] = std::min(static_cast<int>(u[a]), std::max(0, v_.dims[a] - 2));
      f[a] = u[a] - i0[a];
    }
    // Strides to the far corners (0 along an axis of one voxel).
    const std::size_t nx = static_cast<std::size_t>(v_.dims.x()), nxy = nx * static_cast<std::size_t>(v_.dims.y());
    const std::size_t di = i0[0] + 1 < v_.dims.x() ? 1 : 0, dj = i0[1] + 1 < v_.dims.y() ? nx : 0,
                      dk = i0[2] + 1 < v_.dims.z() ? nxy : 0;
    const float* p = v_.data.data() + (static_cast<std::size_t>(i0[0]) + nx * static_cast<std::size_t>(i0[1]) +
                                       nxy * static_cast<std::size_t>(i0[2]));
    const double c000 = p[0], c100 = p[di], c010 = p[dj], c110 = p[di + dj], c001 = p[dk],
                 c101 = p[di + dk], c011 = p[dj + dk], c111 = p[di + dj + dk];
    const double fx = f[0], fy = f[1], fz = f[2];
    const double c00 = c000 + fx * (c100 - c000), c10 = c010 + fx * (c110 - c010),
                 c01 = c001 + fx * (c101 - c001), c11 = c011 + fx * (c111 - c011);
    const double c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    value = c0 + fz * (c1 - c0);
    Eigen::Vector3d g;
    g.z() = c1 - c0;
    g.y() = (1 - fz) * (c10 - c00) + fz * (c11 - c01);
    const double dx00 = c100 - c000, dx10 = c110 - c010, dx01 = c101 - c001, dx11 = c111 - c011;
    g.x() = (1 - fz) * ((1 - fy) * dx00 + fy * dx10) + fz * ((1 - fy) * dx01 + fy * dx11);
    grad = MinvT_ * g;
    return std::isfinite(value) && grad.allFinite();
  }

 private:
  const Volume& v_;
  Eigen::Matrix3d Minv_, MinvT_;
  Eigen::Vector3d lo_, top_;
};

double median_abs(std::vector<double> v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The moved region sampled in the pose scan: values, gradients, and the closed-form
// intensity map (a + b.(x - c)) J + o fitted with weights w.
struct Evaluation {
  std::vector<int> index;  // template sample of each valid entry
  std::vector<double> J;
  std::vector<Eigen::Vector3d> G;
  std::vector<Eigen::Vector3d> D;  // template offset from the centroid / radius (the map's basis)
  Eigen::Matrix<double, 5, 1> map = Eigen::Matrix<double, 5, 1>::Zero();  // a, b (3), o
  std::vector<double> r;   // residual of each valid entry
};

void sample(const ImageTemplate& t, const Sampler& S, const Eigen::Isometry3d& T, Evaluation& e) {
  e.index.clear();
  e.J.clear();
  e.G.clear();
  e.D.clear();
  const std::size_t n = static_cast<std::size_t>(t.points.cols());
  e.index.reserve(n);
  e.J.reserve(n);
  e.G.reserve(n);
  e.D.reserve(n);
  const double inv_radius = 1 / std::max(t.radius, 1e-9);
  Eigen::Matrix3d A;
  Eigen::Vector3d b;
  S.index_map(T, A, b);
  for (Eigen::Index k = 0; k < t.points.cols(); ++k) {
    const Eigen::Vector3d p = t.points.col(k);
    double v;
    Eigen::Vector3d g;
    if (!S.at_index(A * p + b, v, g)) continue;
    e.index.push_back(static_cast<int>(k));
    e.J.push_back(v);
    e.G.push_back(g);
    e.D.push_back((p - t.centroid) * inv_radius);
  }
}

// The map's basis at a sample: J, J d (d: Evaluation::D), 1.
Eigen::Matrix<double, 5, 1> basis(const Eigen::Vector3d& d, double J) {
  Eigen::Matrix<double, 5, 1> phi;
  phi << J, J * d.x(), J * d.y(), J * d.z(), 1.0;
  return phi;
}

// A += w v v^T on the upper triangle only (symmetric_from_upper completes A after a sum).
template <int N>
inline void add_upper(Eigen::Matrix<double, N, N>& A, const Eigen::Matrix<double, N, 1>& v, double w) {
  for (int c = 0; c < N; ++c) {
    const double wc = w * v[c];
    for (int r = 0; r <= c; ++r) A(r, c) += wc * v[r];
  }
}
template <int N>
void symmetric_from_upper(Eigen::Matrix<double, N, N>& A) {
  for (int c = 0; c < N; ++c)
    for (int r = c + 1; r < N; ++r) A(r, c) = A(c, r);
}

// Weighted least-squares intensity map, then residuals.
void fit_map(const ImageTemplate& t, Evaluation& e, const std::vector<double>* w) {
  Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Zero();
  Eigen::Matrix<double, 5, 1> rhs = Eigen::Matrix<double, 5, 1>::Zero();
  for (std::size_t i = 0; i < e.index.size(); ++i) {
    const auto phi = basis(e.D[i], e.J[i]);
    const double wi = w ? (*w)[i] : 1.0;
    add_upper(A, phi, wi);
    rhs.noalias() += wi * t.values[e.index[i]] * phi;
  }
  symmetric_from_upper(A);
  A.diagonal().array() += 1e-12 * std::max(1.0, A.diagonal().maxCoeff());
  e.map = A.ldlt().solve(rhs);
  e.r.resize(e.index.size());
  for (std::size_t i = 0; i < e.index.size(); ++i)
    e.r[i] = basis(e.D[i], e.J[i]).dot(e.map) - t.values[e.index[i]];
}

// Huber's threshold: 1.345 robust sigmas (1.4826 MAD about zero) of the residuals.
double huber_scale(const std::vector<double>& r, double sd) {
  std::vector<double> a(r.size());
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = std::abs(r[i]);
  return std::max(1.345 * 1.4826 * median_abs(std::move(a)), 1e-12 * sd);
}

double huber_weight(double r, double delta) { return std::abs(r) <= delta ? 1.0 : delta / std::abs(r); }

// Gauss-Newton normal equations of the Huber-weighted residuals over the rigid update
// (w: small rotation about the moved centroid c, then t), and the weighted sum of squared
// residuals and of weights.
struct NormalEquations {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  double ss = 0, ws = 0;
};

double huber(double r, double delta) {
  const double a = std::abs(r);
  return a <= delta ? 0.5 * r * r : delta * (a - 0.5 * delta);
}

// The rotation is about the moved centroid c = T x̄: a sample's moved offset y - c is
// R (x - x̄) = R D radius (Evaluation::D).
NormalEquations normal_equations(const ImageTemplate& t, const Evaluation& e, const Eigen::Isometry3d& T,
                                 double delta) {
  NormalEquations n;
  const Eigen::Matrix3d Rs = T.linear() * std::max(t.radius, 1e-9);
  for (std::size_t i = 0; i < e.index.size(); ++i) {
    const Eigen::Vector3d gy = basis(e.D[i], 1.0).head<4>().dot(e.map.head<4>()) * e.G[i];
    Eigen::Matrix<double, 6, 1> row;
    row.head<3>() = (Rs * e.D[i]).cross(gy);  // d/dw of gy . (w x (y - c))
    row.tail<3>() = gy;
    const double wi = huber_weight(e.r[i], delta);
    add_upper(n.H, row, wi);
    n.g.noalias() += wi * e.r[i] * row;
    n.ss += wi * e.r[i] * e.r[i];
    n.ws += wi;
  }
  symmetric_from_upper(n.H);
  return n;
}

// Mean Huber cost over all n template samples: those not in the scan (outside it, or at
// non-finite voxels) are charged as residuals of 3 delta, so that no step gains by moving
// samples out of view.
double mean_cost(const std::vector<double>& r, Eigen::Index n, double delta) {
  double c = 0;
  for (double x : r) c += huber(x, delta);
  c += static_cast<double>(n - static_cast<Eigen::Index>(r.size())) * huber(3 * delta, delta);
  return c / static_cast<double>(std::max<Eigen::Index>(1, n));
}

// Robust RMS of the residuals in units of sd: sqrt(2 mean_cost) with Huber's rho at delta,
// the map refitted by iteratively reweighted least squares (equals the RMS without outliers
// and with every sample in view).
double robust_rms(const ImageTemplate& t, Evaluation& e, double delta, double sd) {
  fit_map(t, e, nullptr);
  std::vector<double> w(e.index.size());
  for (int round = 0; round < 3; ++round) {
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = huber_weight(e.r[i], delta);
    fit_map(t, e, &w);
  }
  return std::sqrt(2 * mean_cost(e.r, t.points.cols(), delta)) / sd;
}

double sigma_of(const Volume& v, const ImageRefineOptions& o) {
  if (!std::isfinite(o.sigma_mm) || o.sigma_mm > 10)
    throw Error("image refinement: sigma_mm must be finite and at most 10 mm (< 0: one voxel), not " +
                std::to_string(o.sigma_mm));
  return o.sigma_mm < 0 ? v.spacing.minCoeff() : o.sigma_mm;
}

// The template's blur per axis. Trilinear interpolation of the pose scan at an offset f from
// a voxel centre smooths by a variance of f (1 - f) voxels², 1/6 on average over f; the
// template, sampled at voxel centres, gets that much more blur (match_interpolation), so
// that the two are smoothed alike on average rather than the pose scan more.
Eigen::Vector3d template_sigma(const Volume& v, const ImageRefineOptions& o) {
  const double s = sigma_of(v, o);
  Eigen::Vector3d sigma = Eigen::Vector3d::Constant(s);
  if (o.match_interpolation)
    for (int a = 0; a < 3; ++a) sigma[a] = std::sqrt(s * s + v.spacing[a] * v.spacing[a] / 6);
  return sigma;
}

// Voxels lo..hi (inclusive, clipped to the grid) of v, blurred by sigma_mm (ImageRefineOptions):
// the crop is grown by the kernel's reach first, so its values equal the whole volume's blur.
// first: the crop's voxel (0, 0, 0) in v.
Volume blurred_crop(const Volume& v, Eigen::Vector3i lo, Eigen::Vector3i hi, const Eigen::Vector3d& sigma_mm,
                    Eigen::Vector3i* first = nullptr) {
  for (int a = 0; a < 3; ++a) {
    const int pad = static_cast<int>(std::ceil(3 * std::max(0.0, sigma_mm[a]) / v.spacing[a])) + 1;
    lo[a] = std::clamp(lo[a] - pad, 0, v.dims[a] - 1);
    hi[a] = std::clamp(hi[a] + pad, 0, v.dims[a] - 1);
  }
  Volume c(hi - lo + Eigen::Vector3i::Ones(), v.spacing);
  c.direction = v.direction;
  c.origin = v.world(lo.x(), lo.y(), lo.z());
  for (int k = 0; k < c.dims.z(); ++k)
    for (int j = 0; j < c.dims.y(); ++j)
      for (int i = 0; i < c.dims.x(); ++i) c.at(i, j, k) = v.at(lo.x() + i, lo.y() + j, lo.z() + k);
  c.data = gaussian_blur(c, sigma_mm);
  if (first) *first = lo;
  return c;
}

// The pose scan around a template moved by T: the box of the moved voxels grown by margin_mm,
// blurred (the crop is padded by the kernel's reach, which the box excludes). False when the
// box misses the scan.
struct PoseView {
  Volume crop;
  Eigen::Vector3i lo, hi, first;  // the box and the crop's first voxel, in the scan's grid
};

bool pose_view(const ImageTemplate& t, const Volume& pose, const Eigen::Isometry3d& T, double margin_mm,
               const ImageRefineOptions& o, PoseView& view) {
  Eigen::Vector3d blo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), bhi = -blo;
  for (Eigen::Index k = 0; k < t.points.cols(); ++k) {
    const Eigen::Vector3d u = pose.continuous_index(T * t.points.col(k).eval());
    blo = blo.cwiseMin(u);
    bhi = bhi.cwiseMax(u);
  }
  const Eigen::Vector3d mvox = (margin_mm * pose.spacing.cwiseInverse());
  Eigen::Vector3i lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[a] = static_cast<int>(std::floor(std::clamp(blo[a] - mvox[a], -1.0, double(pose.dims[a]))));
    hi[a] = static_cast<int>(std::ceil(std::clamp(bhi[a] + mvox[a], -1.0, double(pose.dims[a]))));
  }
  if ((lo.array() > hi.array()).any() || (hi.array() < 0).any() || (lo.array() >= pose.dims.array()).any())
    return false;
  view.lo = lo.cwiseMax(0);
  view.hi = hi.cwiseMin(pose.dims - Eigen::Vector3i::Ones());
  view.crop = blurred_crop(pose, view.lo, view.hi, Eigen::Vector3d::Constant(sigma_of(pose, o)), &view.first);
  return true;
}

// The samples a refinement uses: the bone's own, and those of the neighbours named.
ImageTemplate samples_used(const ImageTemplate& region, const std::vector<int>& with_neighbours) {
  std::vector<Eigen::Index> use;
  for (Eigen::Index k = 0; k < region.points.cols(); ++k) {
    const int l = region.neighbour.size() ? region.neighbour[k] : 0;
    if (!l || std::find(with_neighbours.begin(), with_neighbours.end(), l) != with_neighbours.end())
      use.push_back(k);
  }
  ImageTemplate t;
  t.label = region.label;
  t.centroid = region.centroid;
  t.radius = region.radius;
  t.points.resize(3, static_cast<Eigen::Index>(use.size()));
  t.values.resize(static_cast<Eigen::Index>(use.size()));
  for (std::size_t i = 0; i < use.size(); ++i) {
    t.points.col(static_cast<Eigen::Index>(i)) = region.points.col(use[i]);
    t.values[static_cast<Eigen::Index>(i)] = region.values[use[i]];
  }
  return t;
}

}  // namespace

std::vector<ImageTemplate> image_templates(const Volume& mri, const Volume& labels,
                                           const std::vector<int>& label_ids,
                                           const ImageRefineOptions& o) {
  if (!mri.same_grid(labels))
    throw Error("image_templates: the neutral scan and its label map are on different grids");
  if (!(o.inner_mm >= 0 && o.outer_mm >= 0 && o.neighbour_mm >= 0))
    throw Error("image_templates: inner_mm, outer_mm and neighbour_mm must be >= 0");
  // Bounding box of every wanted label, in one pass.
  int top = 0;
  for (int id : label_ids) top = std::max(top, id);
  std::vector<int> slot(top + 1, -1);
  for (std::size_t i = 0; i < label_ids.size(); ++i)
    if (label_ids[i] > 0) slot[label_ids[i]] = static_cast<int>(i);
  std::vector<Box> boxes(label_ids.size());
  for (int k = 0; k < labels.dims.z(); ++k)
    for (int j = 0; j < labels.dims.y(); ++j)
      for (int i = 0; i < labels.dims.x(); ++i) {
        const float l = labels.at(i, j, k);
        if (!(l > 0) || l > top) continue;
        const int s = slot[static_cast<int>(l)];
        if (s < 0) continue;
        boxes[s].lo = boxes[s].lo.cwiseMin(Eigen::Vector3i(i, j, k));
        boxes[s].hi = boxes[s].hi.cwiseMax(Eigen::Vector3i(i, j, k));
      }

  std::vector<ImageTemplate> out(label_ids.size());
  // A kept voxel lies up to outer_mm beyond the label's box, and whether another label is
  // nearer needs labels up to outer_mm + neighbour_mm beyond that.
  const double reach = 2 * o.outer_mm + o.neighbour_mm;
  // Labels in parallel: each works on its own crop.
  tbb::parallel_for(std::size_t(0), label_ids.size(), [&](std::size_t s) {
    ImageTemplate& t = out[s];
    t.label = label_ids[s];
    if (boxes[s].empty()) return;
    Eigen::Vector3i lo, n;
    for (int a = 0; a < 3; ++a) {
      const int pad = static_cast<int>(std::ceil(reach / labels.spacing[a])) + 1;
      lo[a] = std::max(0, boxes[s].lo[a] - pad);
      n[a] = std::min(labels.dims[a] - 1, boxes[s].hi[a] + pad) - lo[a] + 1;
    }
    const std::size_t N = static_cast<std::size_t>(n.x()) * n.y() * n.z();
    std::vector<char> mine(N), other(N), outside(N);
    const float want = static_cast<float>(t.label);
    for (int k = 0; k < n.z(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          const std::size_t c = i + static_cast<std::size_t>(n.x()) * (j + static_cast<std::size_t>(n.y()) * k);
          const float l = labels.at(lo.x() + i, lo.y() + j, lo.z() + k);
          mine[c] = l == want;
          outside[c] = !mine[c];
          other[c] = l > 0 && l != want;
        }
    const std::vector<double> d_mine = distance_transform(n, mine, labels.spacing);
    const std::vector<double> d_out = distance_transform(n, outside, labels.spacing);
    const std::vector<double> d_other = distance_transform(n, other, labels.spacing);
    // Each other label in the crop, for the nearest one of the voxels they take.
    std::vector<int> others;
    for (std::size_t c = 0; c < N; ++c)
      if (other[c]) {
        const int l = static_cast<int>(labels.at(lo.x() + static_cast<int>(c % n.x()),
                                                 lo.y() + static_cast<int>(c / n.x() % n.y()),
                                                 lo.z() + static_cast<int>(c / (static_cast<std::size_t>(n.x()) * n.y()))));
        if (std::find(others.begin(), others.end(), l) == others.end()) others.push_back(l);
      }
    std::vector<std::vector<double>> d_each;
    for (int l : others) {
      std::vector<char> f(N);
      for (int k = 0; k < n.z(); ++k)
        for (int j = 0; j < n.y(); ++j)
          for (int i = 0; i < n.x(); ++i)
            f[i + static_cast<std::size_t>(n.x()) * (j + static_cast<std::size_t>(n.y()) * k)] =
                labels.at(lo.x() + i, lo.y() + j, lo.z() + k) == static_cast<float>(l);
      d_each.push_back(distance_transform(n, f, labels.spacing));
    }
    Eigen::Vector3i shift;
    const Volume blurred = blurred_crop(mri, lo, lo + n - Eigen::Vector3i::Ones(), template_sigma(mri, o), &shift);
    std::vector<Eigen::Vector3d> pts;
    std::vector<double> vals;
    std::vector<int> near;
    for (int k = 0; k < n.z(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          const std::size_t c = i + static_cast<std::size_t>(n.x()) * (j + static_cast<std::size_t>(n.y()) * k);
          const bool keep = mine[c] ? d_out[c] <= o.inner_mm + 1e-9 : d_mine[c] <= o.outer_mm + 1e-9;
          if (!keep) continue;
          int nearest = 0;
          if (d_other[c] < d_mine[c] + o.neighbour_mm) {
            std::size_t best = 0;
            for (std::size_t q = 1; q < others.size(); ++q)
              if (d_each[q][c] < d_each[best][c]) best = q;
            nearest = others[best];
          }
          const int I = lo.x() + i, J = lo.y() + j, K = lo.z() + k;
          const double v = blurred.at(I - shift.x(), J - shift.y(), K - shift.z());
          if (!std::isfinite(v))
            throw Error("image_templates: the neutral scan has a non-finite voxel at (" +
                        std::to_string(I) + ", " + std::to_string(J) + ", " + std::to_string(K) + ")");
          pts.push_back(mri.world(I, J, K));
          vals.push_back(v);
          near.push_back(nearest);
        }
    t.points.resize(3, static_cast<Eigen::Index>(pts.size()));
    t.values.resize(static_cast<Eigen::Index>(vals.size()));
    t.neighbour.resize(static_cast<Eigen::Index>(near.size()));
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int own = 0;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      t.points.col(static_cast<Eigen::Index>(k)) = pts[k];
      t.values[static_cast<Eigen::Index>(k)] = vals[k];
      t.neighbour[static_cast<Eigen::Index>(k)] = near[k];
      if (!near[k]) sum += pts[k], ++own;
    }
    if (own > 0) {
      t.centroid = sum / own;
      double r2 = 0;
      for (std::size_t k = 0; k < pts.size(); ++k)
        if (!near[k]) r2 += (pts[k] - t.centroid).squaredNorm();
      t.radius = std::sqrt(r2 / own);
    }
  });
  return out;
}

double image_residual(const ImageTemplate& region, const Volume& pose, const Eigen::Isometry3d& T, double scale,
                      const ImageRefineOptions& o) {
  if (!(scale > 0) || !std::isfinite(scale)) throw Error("image_residual: the scale must be positive");
  if (pose.empty()) throw Error("image_residual: empty pose scan");
  const ImageTemplate t = samples_used(region, {});
  const double inf = std::numeric_limits<double>::infinity();
  if (t.points.cols() < std::max(o.min_samples, 10)) return inf;
  const double sd = std::sqrt((t.values.array() - t.values.mean()).square().mean());
  if (!(sd > 0)) return inf;
  PoseView view;
  if (!pose_view(t, pose, T, 2 * pose.spacing.maxCoeff(), o, view)) return inf;
  const Sampler S(view.crop, view.lo - view.first, view.hi - view.first);
  Evaluation e;
  sample(t, S, T, e);
  if (static_cast<int>(e.index.size()) < o.min_samples) return inf;
  return robust_rms(t, e, scale * sd, sd);
}

Eigen::Isometry3d refine_with_image(const ImageTemplate& region, const Volume& pose, const Eigen::Isometry3d& initial,
                                    const ImageRefineOptions& o, ImageRefineSummary* summary,
                                    const std::vector<int>& with_neighbours) {
  Timer timer;
  ImageRefineSummary sum;
  sum.neighbours = static_cast<int>(with_neighbours.size());
  if (region.values.size() != region.points.cols() ||
      (region.neighbour.size() && region.neighbour.size() != region.points.cols()))
    throw Error("refine_with_image: the region's points, values and neighbour labels differ in count");
  if (!initial.matrix().allFinite()) throw Error("refine_with_image: non-finite start transform");
  const ImageTemplate t = samples_used(region, with_neighbours);
  auto finish = [&](const Eigen::Isometry3d& T) {
    sum.seconds = timer.seconds();
    if (summary) *summary = sum;
    return T;
  };
  if (pose.empty()) throw Error("refine_with_image: empty pose scan");
  if (t.points.cols() < std::max(o.min_samples, 10)) {
    sum.message = "region of " + std::to_string(t.points.cols()) + " voxels is too small";
    return finish(initial);
  }
  double mean = t.values.mean();
  const double sd = std::sqrt((t.values.array() - mean).square().mean());
  if (!(sd > 0)) {
    sum.message = "the region has no contrast";
    return finish(initial);
  }
  // The pose scan near the bone: the moved template's box, grown by the farthest an accepted
  // refinement may move a point, but by 6 mm at most (a bone that far off is not refined, it
  // is lost); samples beyond the box count as out of view (mean_cost).
  double reach = 0;
  for (Eigen::Index k = 0; k < t.points.cols(); ++k) reach = std::max(reach, (t.points.col(k) - t.centroid).norm());
  const double margin = std::min(o.max_change_mm + reach * o.max_change_deg / kDeg, 6.0) + 2 * pose.spacing.maxCoeff();
  PoseView view;
  if (!pose_view(t, pose, initial, margin, o, view)) {
    sum.message = "the moved region lies outside the pose scan";
    return finish(initial);
  }
  const Sampler S(view.crop, view.lo - view.first, view.hi - view.first);
  Evaluation e;
  sample(t, S, initial, e);
  if (static_cast<int>(e.index.size()) < o.min_samples) {
    sum.message = "the moved region leaves the pose scan";
    return finish(initial);
  }
  {
    double m = 0, m2 = 0;
    for (double v : e.J) m += v, m2 += v * v;
    m /= e.J.size();
    if (!(m2 / e.J.size() - m * m > 1e-12 * std::max(sd * sd, m * m))) {
      sum.message = "the pose scan has no contrast around the bone";
      return finish(initial);
    }
  }
  // The robust scale is fixed at the start's, so that the start and the result are judged alike.
  fit_map(t, e, nullptr);
  const double delta_ref = huber_scale(e.r, sd);
  sum.residual_initial = robust_rms(t, e, delta_ref, sd);
  sum.scale = delta_ref / sd;
  sum.found = initial;

  Eigen::Isometry3d T = initial;
  std::vector<double> w;
  Evaluation trial;
  const double R = std::max(t.radius, 1.0);
  int it = 0;
  bool converged = false;
  for (; it < o.max_iterations && !converged; ++it) {
    // Robust weights from the current residuals (Huber at 1.345 robust sigmas), map refit.
    const double delta = huber_scale(e.r, sd);
    w.resize(e.r.size());
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = huber_weight(e.r[i], delta);
    fit_map(t, e, &w);
    auto cost = [&](const Evaluation& x) { return mean_cost(x.r, t.points.cols(), delta); };
    const double c0 = cost(e);
    // Gauss-Newton normal equations with the weights of the refitted residuals.
    const Eigen::Vector3d c = T * t.centroid;
    const NormalEquations ne = normal_equations(t, e, T, delta);
    const Eigen::Matrix<double, 6, 6>& H = ne.H;
    const Eigen::Matrix<double, 6, 1>& g = ne.g;
    // Levenberg-Marquardt on the model (damping scaled by the diagonal: units do not matter).
    double lambda = 1e-4;
    bool stepped = false;
    for (int tries = 0; tries < 8 && !stepped; ++tries, lambda *= 10) {
      Eigen::Matrix<double, 6, 6> A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12 * H.diagonal().maxCoeff());
      const Eigen::Matrix<double, 6, 1> d = -A.ldlt().solve(g);
      if (!d.allFinite()) break;
      Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
      const double angle = d.head<3>().norm();
      if (angle > 0) step.linear() = Eigen::AngleAxisd(angle, d.head<3>() / angle).toRotationMatrix();
      step.translation() = c - step.linear() * c + d.tail<3>();
      const Eigen::Isometry3d Tn = step * T;
      sample(t, S, Tn, trial);
      if (static_cast<int>(trial.index.size()) < o.min_samples) continue;
      // Same weights rule, same delta: evaluate the trial's cost.
      trial.map = e.map;
      trial.r.resize(trial.index.size());
      for (std::size_t i = 0; i < trial.index.size(); ++i)
        trial.r[i] = basis(trial.D[i], trial.J[i]).dot(e.map) - t.values[trial.index[i]];
      if (cost(trial) <= c0) {
        T = Tn;
        std::swap(e, trial);
        stepped = true;
        // The step's largest displacement of a point at the region's radius, against the
        // tolerance at that radius.
        converged = angle * R + d.tail<3>().norm() < o.step_tolerance * R;
      }
    }
    if (!stepped) {
      converged = true;  // no descent from here: a (local) minimum of the model
      break;
    }
  }
  sum.iterations = it;
  sum.samples = static_cast<int>(e.index.size());
  sum.residual_final = robust_rms(t, e, delta_ref, sd);
  sum.found = T;
  // Uncertainty of the result: Cov = kappa s² H⁻¹ (Gauss-Newton at the result, Huber weights),
  // with kappa = (2 sqrt(pi) sigma)³ / (hx hy hz), the sum of the correlations between
  // neighbouring samples that the blur of white noise leaves (both scans are blurred alike).
  {
    const NormalEquations ne = normal_equations(t, e, T, huber_scale(e.r, sd));
    const Eigen::Matrix<double, 6, 6>& H = ne.H;
    const double sigma = sigma_of(pose, o);
    const double kappa = std::max(1.0, std::pow(2 * std::sqrt(3.14159265358979323846) * sigma, 3) / pose.spacing.prod());
    const double s2 = ne.ss / std::max(1.0, ne.ws - 6);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(H);
    if (es.info() == Eigen::Success && es.eigenvalues().minCoeff() > 0) {
      const Eigen::Matrix<double, 6, 6> C = kappa * s2 * es.eigenvectors() *
                                            es.eigenvalues().cwiseInverse().asDiagonal() *
                                            es.eigenvectors().transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> rw(C.topLeftCorner<3, 3>()), tw(C.bottomRightCorner<3, 3>());
      sum.sigma_deg = std::sqrt(std::max(0.0, rw.eigenvalues().maxCoeff())) * kDeg;
      sum.sigma_mm = std::sqrt(std::max(0.0, tw.eigenvalues().maxCoeff()));
    } else {
      sum.sigma_deg = sum.sigma_mm = std::numeric_limits<double>::infinity();
    }
  }
  const Eigen::Isometry3d D = T * initial.inverse();
  sum.change_deg = Eigen::AngleAxisd(D.linear()).angle() * kDeg;
  sum.change_mm = (T * t.centroid - initial * t.centroid).norm();
  if (sum.change_deg > o.max_change_deg || sum.change_mm > o.max_change_mm) {
    sum.message = "moved " + std::to_string(sum.change_deg) + " deg / " + std::to_string(sum.change_mm) +
                  " mm from the surface registration: rejected";
    return finish(initial);
  }
  if (!(sum.residual_final < sum.residual_initial)) {
    sum.message = it == 0 ? "no descent from the start: kept" : "the intensity residual did not drop: rejected";
    return finish(initial);
  }
  // Uncertain results are used only where the start is clearly worse: farther from the result
  // than significance sigmas (a start the scan contradicts).
  if (!(sum.sigma_deg <= o.max_sigma_deg) && !(sum.change_deg > o.significance * sum.sigma_deg)) {
    sum.too_uncertain = true;
    sum.message = "too uncertain (rotation sigma " + std::to_string(sum.sigma_deg) + " deg): start kept";
    return finish(initial);
  }
  sum.accepted = true;
  return finish(T);
}

}  // namespace hand::reg
