#include "raster.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>

namespace hand::phantom {

float tissue_intensity(int t) {
  // PD-weighted contrast as in the paper's Figure 3: marrow and fat bright, muscle
  // intermediate, cortical bone as dark as tendon, almost nothing from the mold.
  static const float I[kTissueCount] = {20.f,   // background (mold)
                                        620.f,  // skin
                                        1000.f, // fat
                                        480.f,  // muscle
                                        90.f,   // tendon
                                        70.f,   // cortical bone
                                        880.f,  // cancellous bone
                                        560.f}; // cartilage, synovial fluid
  return t >= 0 && t < kTissueCount ? I[t] : 0.f;
}

std::uint64_t mix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

namespace {
double uniform01(std::uint64_t h) { return ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

// A smooth field in [-1, 1]: three plane waves of 18-32 cm wavelength, random directions.
struct BiasField {
  Eigen::Vector3d k[3];
  double phase[3];
  explicit BiasField(std::uint64_t seed) {
    for (int m = 0; m < 3; ++m) {
      std::uint64_t h = mix64(seed * 31 + m);
      double u1 = uniform01(h), u2 = uniform01(mix64(h)), u3 = uniform01(mix64(h + 1));
      double z = 2 * u1 - 1, phi = 2 * M_PI * u2;
      Eigen::Vector3d dir(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
      double wavelength = 180 + 140 * u3;
      k[m] = dir * (2 * M_PI / wavelength);
      phase[m] = 2 * M_PI * uniform01(mix64(h + 2));
    }
  }
  double operator()(const Eigen::Vector3d& p) const {
    double g = 0;
    for (int m = 0; m < 3; ++m) g += std::cos(k[m].dot(p) + phase[m]);
    return g / 3.0;
  }
};
}  // namespace

Volume pose_grid(const Scene& scene, double voxel, const Eigen::Matrix3d& direction, double margin) {
  Eigen::AlignedBox3d local;
  const Eigen::AlignedBox3d& b = scene.bounds();
  for (int c = 0; c < 8; ++c)
    local.extend(direction.transpose() * b.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c)));
  local.min().array() -= margin;
  local.max().array() += margin;
  Volume g;
  for (int a = 0; a < 3; ++a) g.dims[a] = static_cast<int>(std::ceil(local.sizes()[a] / voxel)) + 1;
  g.spacing = Eigen::Vector3d::Constant(voxel);
  g.direction = direction;
  // Snap the origin to the voxel lattice of the grid frame: neighbouring poses share it.
  Eigen::Vector3d lo = (local.min() / voxel).array().floor().matrix() * voxel;
  g.origin = direction * lo;
  return g;
}

PoseImages rasterise(const Scene& scene, const Volume& grid, const std::vector<int>& labels,
                     const RasterOptions& o) {
  PoseImages out;
  auto like = [&](VoxelKind kind) {
    Volume v(grid.dims, grid.spacing, 0.f);
    v.origin = grid.origin;
    v.direction = grid.direction;
    v.kind = kind;
    return v;
  };
  out.mri = like(VoxelKind::Intensity);
  out.cancellous = like(VoxelKind::Label);
  out.full = like(VoxelKind::Label);
  out.tissue = like(VoxelKind::Label);
  const BiasField bias(o.seed * 2 + 1);
  const double sigma = o.noise * tissue_intensity(kFat);
  const double h = grid.spacing.maxCoeff();
  const double pv_margin = 0.87 * h;  // half the voxel diagonal
  const int n = std::max(1, o.supersample);
  const Eigen::Matrix3d step = grid.direction * grid.spacing.asDiagonal();
  std::atomic<std::size_t> supersampled{0};

  tbb::parallel_for(tbb::blocked_range<int>(0, grid.dims.z()), [&](const tbb::blocked_range<int>& r) {
    std::size_t local_ss = 0;
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < grid.dims.y(); ++j)
        for (int i = 0; i < grid.dims.x(); ++i) {
          std::size_t idx = grid.index(i, j, k);
          Eigen::Vector3d p = grid.world(i, j, k);
          Sample s = scene.sample(p);
          double value = tissue_intensity(s.tissue);
          if (s.margin < pv_margin && n > 1) {
            double sum = 0;
            for (int c = 0; c < n; ++c)
              for (int b = 0; b < n; ++b)
                for (int a = 0; a < n; ++a) {
                  Eigen::Vector3d off((a + 0.5) / n - 0.5, (b + 0.5) / n - 0.5, (c + 0.5) / n - 0.5);
                  sum += tissue_intensity(scene.sample(p + step * off).tissue);
                }
            value = sum / (n * n * n);
            ++local_ss;
          }
          value *= 1.0 + o.bias * bias(p);
          if (sigma > 0) {
            // Rician: the magnitude of a complex signal with Gaussian noise on both channels.
            std::uint64_t hsh = mix64(o.seed ^ mix64(idx));
            double u1 = uniform01(hsh), u2 = uniform01(mix64(hsh ^ 0x5bd1e995ull));
            double u3 = uniform01(mix64(hsh + 7)), u4 = uniform01(mix64(hsh + 11));
            double g1 = std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
            double g2 = std::sqrt(-2 * std::log(u3)) * std::cos(2 * M_PI * u4);
            double re = value + sigma * g1, im = sigma * g2;
            value = std::sqrt(re * re + im * im);
          }
          out.mri.data[idx] = static_cast<float>(value);
          out.tissue.data[idx] = static_cast<float>(s.tissue);
          if (s.bone >= 0) {
            out.full.data[idx] = static_cast<float>(labels[s.bone]);
            if (s.cancellous) out.cancellous.data[idx] = static_cast<float>(labels[s.bone]);
          }
        }
    supersampled += local_ss;
  });
  out.supersampled_fraction = static_cast<double>(supersampled) / std::max<std::size_t>(1, grid.size());
  return out;
}

}  // namespace hand::phantom
