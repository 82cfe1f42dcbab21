#include "weight_rows.h"

#include <algorithm>

namespace hand::skin {

double finish_row(WeightRow& row, const WeightOptions& options) {
  double total = 0;
  for (auto& [bone, w] : row) total += (w = std::max(w, 0.0));
  if (total <= 0) {
    row.clear();
    return 0;
  }
  row.erase(std::remove_if(row.begin(), row.end(),
                           [&](const auto& e) { return e.second < options.min_weight; }),
            row.end());
  const auto heavier = [](const auto& a, const auto& b) {
    return a.second > b.second || (a.second == b.second && a.first < b.first);
  };
  const std::size_t k = static_cast<std::size_t>(options.max_influences);
  if (options.max_influences > 0 && row.size() > k) {
    std::nth_element(row.begin(), row.begin() + static_cast<std::ptrdiff_t>(k) - 1, row.end(),
                     heavier);
    row.resize(k);
  }
  double kept = 0;
  for (const auto& e : row) kept += e.second;
  if (kept <= 0) {
    row.clear();
    return 1;
  }
  for (auto& e : row) e.second /= kept;
  std::sort(row.begin(), row.end());
  return 1 - kept / total;
}

WeightMatrix to_matrix(const std::vector<WeightRow>& rows, int cols) {
  const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
  WeightMatrix W(n, cols);
  Eigen::VectorXi nnz(n);
  for (Eigen::Index i = 0; i < n; ++i) nnz[i] = static_cast<int>(rows[i].size());
  W.reserve(nnz);
  for (Eigen::Index i = 0; i < n; ++i)
    for (const auto& [bone, w] : rows[i]) W.insert(i, bone) = w;
  W.makeCompressed();
  return W;
}

}  // namespace hand::skin
