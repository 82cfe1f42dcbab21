#pragma once
// The per-point weight rows that harmonic_bone_weights and interpolate_weights both finish
// the same way (private to lib/skin).
#include <utility>
#include <vector>

#include "hand/skin/skin_weights.h"

namespace hand::skin {

/// One point's weights: (bone, weight) pairs, any order, each bone at most once.
using WeightRow = std::vector<std::pair<int, double>>;

/// Clamps negatives to 0, drops weights below options.min_weight, keeps the
/// options.max_influences largest (ties: the lower bone) and renormalises them to sum 1; the
/// row ends sorted by bone. Returns the share of the clamped weight mass that was dropped.
/// A row with no positive weight ends empty.
double finish_row(WeightRow& row, const WeightOptions& options);

/// The #rows by cols matrix of the rows.
WeightMatrix to_matrix(const std::vector<WeightRow>& rows, int cols);

}  // namespace hand::skin
