#include "hand/core/distance_transform.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace hand {
namespace {

// Squared distance transform along one line: d[q] = min_p f[p] + s2 (q - p)², by the lower
// envelope of the parabolas rooted at every p.
void edt_line(const std::vector<double>& f, double s2, std::vector<double>& d, std::vector<int>& v,
              std::vector<double>& z) {
  const int n = static_cast<int>(f.size());
  const double inf = std::numeric_limits<double>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -inf;
  z[1] = inf;
  auto meet = [&](int q, int p) {
    return ((f[q] + s2 * q * q) - (f[p] + s2 * p * p)) / (2 * s2 * (q - p));
  };
  for (int q = 1; q < n; ++q) {
    double s = meet(q, v[k]);
    while (s <= z[k]) s = meet(q, v[--k]);  // stops at k = 0: z[0] = -inf, s is finite
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = inf;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    d[q] = s2 * (q - v[k]) * (q - v[k]) + f[v[k]];
  }
}

}  // namespace

std::vector<double> distance_transform(const Eigen::Vector3i& n, const std::vector<char>& feature,
                                       const Eigen::Vector3d& spacing) {
  const double big = 1e20;  // finite: keeps the parabola intersections free of inf - inf
  std::vector<double> d(feature.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = feature[i] ? 0.0 : big;
  const std::size_t sy = n.x(), sz = static_cast<std::size_t>(n.x()) * n.y();
  for (int axis = 0; axis < 3; ++axis) {
    const int len = n[axis];
    if (len <= 0) return d;
    const std::size_t stride = axis == 0 ? 1 : axis == 1 ? sy : sz;
    const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
    std::vector<double> f(len), out(len), z(len + 1);
    std::vector<int> v(len);
    const double s2 = spacing[axis] * spacing[axis];
    for (int b = 0; b < n[a2]; ++b)
      for (int a = 0; a < n[a1]; ++a) {
        Eigen::Vector3i p = Eigen::Vector3i::Zero();
        p[a1] = a;
        p[a2] = b;
        const std::size_t base = p.x() + sy * p.y() + sz * p.z();
        for (int t = 0; t < len; ++t) f[t] = d[base + t * stride];
        edt_line(f, s2, out, v, z);
        for (int t = 0; t < len; ++t) d[base + t * stride] = std::min(out[t], big);
      }
  }
  for (double& x : d) x = std::sqrt(x);
  return d;
}

}  // namespace hand
