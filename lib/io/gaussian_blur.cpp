#include "hand/io/gaussian_blur.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace hand {

std::vector<float> gaussian_blur(const Volume& v, double sigma_mm) {
  std::vector<float> a(v.data);
  if (!(sigma_mm > 0) || v.empty()) return a;
  std::vector<float> b(v.size());
  const int n[3] = {v.dims.x(), v.dims.y(), v.dims.z()};
  const std::size_t stride[3] = {1, static_cast<std::size_t>(n[0]), static_cast<std::size_t>(n[0]) * n[1]};
  for (int axis = 0; axis < 3; ++axis) {
    const double s = sigma_mm / v.spacing[axis];
    const int r = std::max(1, static_cast<int>(std::ceil(3 * s)));
    std::vector<double> w(2 * r + 1);
    double sum = 0;
    for (int t = -r; t <= r; ++t) sum += w[t + r] = std::exp(-0.5 * t * t / (s * s));
    for (auto& x : w) x /= sum;
    // Line by line: copy a line out, padded by r clamped values at both ends, convolve it.
    const int len = n[axis];
    const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
    std::vector<double> line(len + 2 * r);
    for (int q2 = 0; q2 < n[a2]; ++q2)
      for (int q1 = 0; q1 < n[a1]; ++q1) {
        const std::size_t base = q1 * stride[a1] + q2 * stride[a2];
        for (int t = 0; t < len + 2 * r; ++t) line[t] = a[base + std::clamp(t - r, 0, len - 1) * stride[axis]];
        for (int c = 0; c < len; ++c) {
          double acc = 0;
          const double* x = line.data() + c;
          for (int t = 0; t <= 2 * r; ++t) acc += w[t] * x[t];
          b[base + c * stride[axis]] = static_cast<float>(acc);
        }
      }
    std::swap(a, b);
  }
  return a;
}

}  // namespace hand
