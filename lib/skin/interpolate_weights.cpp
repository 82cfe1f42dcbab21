#include <tbb/parallel_for.h>

#include <algorithm>
#include <string>

#include "hand/core/error.h"
#include "hand/skin/skin_weights.h"
#include "weight_rows.h"

namespace hand::skin {
namespace {

// Serially, so that the message is the first bad point's and no exception crosses TBB.
void check_points(const Eigen::VectorXi& tet_of_point, const Eigen::MatrixX4d& barycentric,
                  Eigen::Index num_tets) {
  if (barycentric.rows() != tet_of_point.size())
    throw Error("interpolate_weights: " + std::to_string(tet_of_point.size()) + " tets but " +
                std::to_string(barycentric.rows()) + " rows of barycentric coordinates");
  for (Eigen::Index p = 0; p < tet_of_point.size(); ++p) {
    const std::string what = "interpolate_weights: point " + std::to_string(p);
    if (tet_of_point[p] < 0 || tet_of_point[p] >= num_tets)
      throw Error(what + " in tet " + std::to_string(tet_of_point[p]) + ", outside the " +
                  std::to_string(num_tets) + " tets");
    if (!barycentric.row(p).allFinite())
      throw Error(what + ": a non-finite barycentric coordinate");
    if (!(barycentric.row(p).maxCoeff() > 0))
      throw Error(what + ": no positive barycentric coordinate");
  }
}

// The coordinates with negatives clamped to 0, summing to 1.
Eigen::Vector4d clamped_barycentric(const Eigen::MatrixX4d& barycentric, Eigen::Index p) {
  const Eigen::Vector4d l = barycentric.row(p).transpose().cwiseMax(0.0);
  return l / l.sum();
}

// sum_k l_k W(corner k, :), merged by bone.
WeightRow blend_corners(const WeightMatrix& W, const Eigen::Vector4i& corners,
                        const Eigen::Vector4d& l) {
  WeightRow row;
  for (int k = 0; k < 4; ++k) {
    if (l[k] == 0) continue;
    for (WeightMatrix::InnerIterator it(W, corners[k]); it; ++it) {
      const int bone = static_cast<int>(it.col());
      auto e = std::find_if(row.begin(), row.end(), [&](const auto& r) { return r.first == bone; });
      if (e == row.end())
        row.emplace_back(bone, l[k] * it.value());
      else
        e->second += l[k] * it.value();
    }
  }
  return row;
}

}  // namespace

SkinWeights interpolate_weights(const SkinWeights& tet_weights, const Eigen::MatrixXi& T,
                                const Eigen::VectorXi& tet_of_point,
                                const Eigen::MatrixX4d& barycentric, const WeightOptions& options) {
  const WeightMatrix& W = tet_weights.W;
  if (T.size() && (T.cols() != 4 || T.minCoeff() < 0 || T.maxCoeff() >= W.rows()))
    throw Error("interpolate_weights: tets must be #T by 4 indices of the " +
                std::to_string(W.rows()) + " weighted vertices");
  check_points(tet_of_point, barycentric, T.rows());
  const std::size_t n = static_cast<std::size_t>(tet_of_point.size());
  std::vector<WeightRow> rows(n);
  tbb::parallel_for(std::size_t(0), n, [&](std::size_t i) {
    const Eigen::Index p = static_cast<Eigen::Index>(i);
    rows[i] =
        blend_corners(W, T.row(tet_of_point[p]).transpose(), clamped_barycentric(barycentric, p));
    finish_row(rows[i], options);
  });
  SkinWeights out;
  out.W = to_matrix(rows, static_cast<int>(W.cols()));
  return out;
}

}  // namespace hand::skin
