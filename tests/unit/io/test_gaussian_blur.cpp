// hand::gaussian_blur against a direct evaluation of the same separable sum (clamped edges,
// truncated and normalised kernels), on anisotropic grids with odd sizes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "hand/io/gaussian_blur.h"

namespace hand {
namespace {

std::vector<double> kernel(double sigma_vox) {
  const int r = std::max(1, static_cast<int>(std::ceil(3 * sigma_vox)));
  std::vector<double> w(2 * r + 1);
  double sum = 0;
  for (int t = -r; t <= r; ++t) sum += w[t + r] = std::exp(-0.5 * t * t / (sigma_vox * sigma_vox));
  for (double& x : w) x /= sum;
  return w;
}

TEST(GaussianBlur, EqualsTheDirectSeparableSum) {
  Volume v(Eigen::Vector3i(13, 9, 7), Eigen::Vector3d(0.5, 0.7, 1.1));
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 2);
  for (float& x : v.data) x = u(rng);
  const double sigma = 0.9;
  const std::vector<float> got = gaussian_blur(v, sigma);
  ASSERT_EQ(got.size(), v.data.size());
  std::vector<double> w[3];
  for (int a = 0; a < 3; ++a) w[a] = kernel(sigma / v.spacing[a]);
  const int r[3] = {static_cast<int>(w[0].size() / 2), static_cast<int>(w[1].size() / 2),
                    static_cast<int>(w[2].size() / 2)};
  EXPECT_EQ(r[0], 6);  // the reach differs per axis
  EXPECT_EQ(r[2], 3);
  double worst = 0;
  for (int k = 0; k < v.dims.z(); ++k)
    for (int j = 0; j < v.dims.y(); ++j)
      for (int i = 0; i < v.dims.x(); ++i) {
        double want = 0;
        for (int c = -r[2]; c <= r[2]; ++c)
          for (int b = -r[1]; b <= r[1]; ++b)
            for (int a = -r[0]; a <= r[0]; ++a)
              want += w[0][a + r[0]] * w[1][b + r[1]] * w[2][c + r[2]] *
                      v.at(std::clamp(i + a, 0, v.dims.x() - 1), std::clamp(j + b, 0, v.dims.y() - 1),
                           std::clamp(k + c, 0, v.dims.z() - 1));
        worst = std::max(worst, std::abs(want - got[v.index(i, j, k)]));
      }
  EXPECT_LT(worst, 1e-5);  // float storage between the passes
}

TEST(GaussianBlur, KeepsAConstantAndZeroSigmaIsACopy) {
  Volume v(Eigen::Vector3i(5, 4, 3), Eigen::Vector3d(1, 1, 1));
  std::fill(v.data.begin(), v.data.end(), 2.5f);
  for (float x : gaussian_blur(v, 1.5)) EXPECT_NEAR(x, 2.5f, 1e-5);
  v.data[7] = 9;
  EXPECT_EQ(gaussian_blur(v, 0), v.data);
}

}  // namespace
}  // namespace hand
