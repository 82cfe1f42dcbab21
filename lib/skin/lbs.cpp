#include "hand/skin/lbs.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <string>

#include "hand/core/error.h"

namespace hand::skin {
namespace {

// (sum_b w_ib M_b) x for the nonzero weights of row i.
Eigen::Vector3d blend(const WeightMatrix& W, Eigen::Index i,
                      const std::vector<Eigen::Isometry3d>& M, const Eigen::Vector3d& x) {
  Eigen::Matrix<double, 3, 4> A = Eigen::Matrix<double, 3, 4>::Zero();
  for (WeightMatrix::InnerIterator it(W, i); it; ++it)
    A += it.value() * M[it.col()].matrix().topRows<3>();
  return A.leftCols<3>() * x + A.col(3);
}

}  // namespace

Eigen::MatrixXd lbs(const Eigen::MatrixXd& V_neutral, const SkinWeights& weights,
                    const std::vector<Eigen::Isometry3d>& bone_transforms) {
  const WeightMatrix& W = weights.W;
  if (V_neutral.cols() != 3 || W.rows() != V_neutral.rows() ||
      W.cols() != static_cast<Eigen::Index>(bone_transforms.size()))
    throw Error("lbs: " + std::to_string(V_neutral.rows()) + " points by " +
                std::to_string(V_neutral.cols()) + ", weights " + std::to_string(W.rows()) +
                " by " + std::to_string(W.cols()) + ", " + std::to_string(bone_transforms.size()) +
                " bone transforms");
  Eigen::MatrixXd X = V_neutral;
  const auto pose_range = [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i != r.end(); ++i)
      if (WeightMatrix::InnerIterator(W, i))  // an empty row keeps its neutral position
        X.row(i) = blend(W, i, bone_transforms, V_neutral.row(i).transpose()).transpose();
  };
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, V_neutral.rows(), 1024), pose_range);
  return X;
}

}  // namespace hand::skin
