#include "hand/io/gaussian_blur.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace hand {

std::vector<float> gaussian_blur(const Volume& v, double sigma_mm) {
  return gaussian_blur(v, Eigen::Vector3d::Constant(sigma_mm));
}

std::vector<float> gaussian_blur(const Volume& v, const Eigen::Vector3d& sigma_mm) {
  std::vector<float> a(v.data);
  if (v.empty()) return a;
  std::vector<float> b(v.size());
  const int n[3] = {v.dims.x(), v.dims.y(), v.dims.z()};
  const std::size_t stride[3] = {1, static_cast<std::size_t>(n[0]), static_cast<std::size_t>(n[0]) * n[1]};
  for (int axis = 0; axis < 3; ++axis) {
    if (!(sigma_mm[axis] > 0)) continue;
    const double s = sigma_mm[axis] / v.spacing[axis];
    const int r = std::max(1, static_cast<int>(std::ceil(3 * s)));
    // Single precision throughout (twice the lanes of double; a 7-25-tap sum of floats keeps
    // about 1e-7 relative error, far below any scan's noise).
    std::vector<double> wd(2 * r + 1);
    double sum = 0;
    for (int t = -r; t <= r; ++t) sum += wd[t + r] = std::exp(-0.5 * t * t / (s * s));
    std::vector<float> w(wd.size());
    for (std::size_t t = 0; t < wd.size(); ++t) w[t] = static_cast<float>(wd[t] / sum);
    const int len = n[axis];
    if (axis == 0) {
      // Along x, line by line: copy a line out, padded by r clamped values at both ends.
      std::vector<float> line(len + 2 * r);
      for (std::size_t base = 0; base < a.size(); base += len) {
        for (int t = 0; t < len + 2 * r; ++t) line[t] = a[base + std::clamp(t - r, 0, len - 1)];
        for (int c = 0; c < len; ++c) {
          float acc = 0;
          const float* x = line.data() + c;
          for (int t = 0; t <= 2 * r; ++t) acc += w[t] * x[t];
          b[base + c] = acc;
        }
      }
    } else {
      // Along y or z, a whole x-row at a time: each output row is the weighted sum of the
      // input rows r before to r after it (clamped at the ends), contiguous in memory.
      const std::size_t nx = static_cast<std::size_t>(n[0]);
      const int other = axis == 1 ? n[2] : n[1];
      std::vector<float> acc(nx);
      for (int q = 0; q < other; ++q)
        for (int c = 0; c < len; ++c) {
          std::fill(acc.begin(), acc.end(), 0.0f);
          for (int t = -r; t <= r; ++t) {
            const std::size_t row = axis == 1 ? static_cast<std::size_t>(std::clamp(c + t, 0, len - 1)) * stride[1] + q * stride[2]
                                              : static_cast<std::size_t>(q) * stride[1] + std::clamp(c + t, 0, len - 1) * stride[2];
            const float* x = a.data() + row;
            const float wt = w[t + r];
            for (std::size_t i = 0; i < nx; ++i) acc[i] += wt * x[i];
          }
          const std::size_t out = axis == 1 ? static_cast<std::size_t>(c) * stride[1] + q * stride[2]
                                            : static_cast<std::size_t>(q) * stride[1] + c * stride[2];
          std::copy(acc.begin(), acc.end(), b.begin() + static_cast<std::ptrdiff_t>(out));
        }
    }
    std::swap(a, b);
  }
  return a;
}

}  // namespace hand
