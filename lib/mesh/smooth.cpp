// Plain Eigen rather than OpenMesh's JacobiLaplaceSmootherT: that one hard-codes the step
// (0.5), needs a halfedge mesh (rejecting non-manifold input) and a copy in and out; the
// umbrella operator on an edge list is a dozen lines.
#include "hand/mesh/smooth.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/mesh_io.h"

namespace hand::mesh {
namespace {

// Signed enclosed volume and volume centroid (divergence theorem, about the vertex mean).
void volume_and_centroid(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, double& volume,
                         Eigen::RowVector3d& centroid) {
  const Eigen::RowVector3d o = V.colwise().mean();
  volume = 0;
  Eigen::RowVector3d moment = Eigen::RowVector3d::Zero();
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d a = V.row(F(f, 0)) - o, b = V.row(F(f, 1)) - o,
                             c = V.row(F(f, 2)) - o;
    const double v = a.dot(b.cross(c)) / 6.0;
    volume += v;
    moment += v * (a + b + c) / 4.0;
  }
  centroid = volume != 0 ? Eigen::RowVector3d(o + moment / volume) : o;
}

}  // namespace

void laplacian_smooth(Eigen::MatrixXd& V, const Eigen::MatrixXi& F, int iterations,
                      double lambda, bool preserve_volume) {
  if (V.cols() != 3 || F.cols() != 3)
    throw Error("laplacian_smooth: V must be #V by 3 and F #F by 3 (got " +
                std::to_string(V.cols()) + " and " + std::to_string(F.cols()) + " columns)");
  io::validate_mesh(V, F, "laplacian_smooth");
  if (iterations < 0)
    throw Error("laplacian_smooth: iterations " + std::to_string(iterations) + " must be >= 0");
  if (!(lambda > 0 && lambda <= 1))
    throw Error("laplacian_smooth: lambda " + std::to_string(lambda) + " must be in (0, 1]");
  if (iterations == 0 || F.rows() == 0) return;

  // Unique undirected neighbours of each vertex, as compressed rows.
  const Eigen::Index n = V.rows();
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(static_cast<std::size_t>(F.rows()) * 6);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      pairs.emplace_back(a, b);
      pairs.emplace_back(b, a);
    }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<int> start(n + 1, 0), nbr(pairs.size());
  for (std::size_t e = 0; e < pairs.size(); ++e) {
    ++start[pairs[e].first + 1];
    nbr[e] = pairs[e].second;
  }
  for (Eigen::Index i = 0; i < n; ++i) start[i + 1] += start[i];

  double volume0 = 0;
  Eigen::RowVector3d centroid;
  if (preserve_volume) {
    volume_and_centroid(V, F, volume0, centroid);
    if (!(std::abs(volume0) > 0) || !std::isfinite(volume0))
      throw Error("laplacian_smooth: preserve_volume needs a closed mesh with non-zero volume");
  }

  Eigen::MatrixXd next(n, 3);
  for (int it = 0; it < iterations; ++it) {
    for (Eigen::Index i = 0; i < n; ++i) {
      const int b = start[i], e = start[i + 1];
      if (b == e) {
        next.row(i) = V.row(i);
        continue;
      }
      Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
      for (int j = b; j < e; ++j) mean += V.row(nbr[j]);
      mean /= e - b;
      next.row(i) = V.row(i) + lambda * (mean - V.row(i));
    }
    V.swap(next);
    if (preserve_volume) {
      double volume = 0;
      volume_and_centroid(V, F, volume, centroid);
      if (!(volume / volume0 > 0))
        throw Error("laplacian_smooth: the enclosed volume changed sign at iteration " +
                    std::to_string(it + 1) + "; preserve_volume needs a closed mesh");
      const double s = std::cbrt(volume0 / volume);
      V = ((V.rowwise() - centroid) * s).rowwise() + centroid;
    }
  }
}

}  // namespace hand::mesh
