#pragma once
// Bone segmentation of a hand MRI from seed strokes (the paper's section 3.1): every bone by
// a two-label random walk in a box around its seeds, in parallel; the per-bone results
// merged; voxels claimed by several bones solved again by a multi-label random walk in a box
// around each conflict.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/io/volume.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/random_walker.h"

namespace hand::seg {

struct SegmentOptions {
  double beta = 100;              ///< edge-weight contrast on intensities normalised to [p1, p99]
  double margin_mm = 8;           ///< the domain: voxels within this of the bone's seeds
  double conflict_margin_mm = 2;  ///< box around each conflict region
  Solver solver = Solver::ConjugateGradient;
  double tolerance = 1e-4;
  int max_iterations = 3000;
  bool strict = false;            ///< a skeleton bone without seeds is an error, not a warning
  bool keep_probabilities = false;
};

/// What happened to one bone.
struct BoneOutcome {
  std::string name;
  int label = 0;
  std::size_t seed_voxels = 0;
  Eigen::Vector3i lo = Eigen::Vector3i::Zero(), hi = Eigen::Vector3i::Zero();  ///< box, inclusive
  int unknowns = 0, iterations = 0;
  bool converged = true, reused = false, skipped = false;
  double residual = 0, seconds = 0;
  std::size_t voxels = 0;        ///< in the final label map
  std::uint64_t seed_hash = 0;   ///< of every seed in the box (for incremental runs)
};

struct SegmentSummary {
  std::vector<BoneOutcome> bones;
  std::size_t conflict_voxels = 0;
  int conflict_regions = 0;
  double seconds = 0, normalise_lo = 0, normalise_hi = 1;
  int solved = 0, reused = 0;
};

/// A previous run, for incremental segmentation: its label map and its record.
struct PreviousRun {
  const Volume* labels = nullptr;
  nlohmann::json record;  ///< segmentation_record() of that run
};

/// Per-bone probability of a run (cropped to the bone's box; index -> world as in `mri`).
struct BoneProbability {
  int label = 0;
  Volume probability;
};

/// @param[in] mri      intensities (finite)
/// @param[in] seeds    same grid: 0 unlabeled, 1 background, bone label ids
/// @param[in] skeleton names the bones and their labels
/// @param[in] previous optional: bones whose box and seeds are unchanged keep their voxels
/// Returns the label map (bone label ids, 0 elsewhere) on the grid of `mri`. Throws
/// hand::Error for inconsistent input (grids differ, NaN voxels, an empty volume, a seed label
/// the skeleton lacks, with `strict` a bone without seeds).
Volume segment_bones(const Volume& mri, const Volume& seeds, const rig::Skeleton& skeleton,
                     const SegmentOptions& options, SegmentSummary* summary = nullptr,
                     const PreviousRun* previous = nullptr,
                     std::vector<BoneProbability>* probabilities = nullptr);

/// Robust intensity normalisation range: the 1st and 99th percentiles of the voxels.
std::pair<double, double> robust_intensity_range(const Volume& volume);

/// The record an incremental run compares against: options, and per bone box and seed hash.
nlohmann::json segmentation_record(const SegmentOptions& options, const SegmentSummary& summary);

/// Checks that `mri` and `seeds` can be segmented together; throws hand::Error naming
/// `mri_name` / `seeds_name`.
void check_segmentation_input(const Volume& mri, const Volume& seeds, const std::string& mri_name,
                              const std::string& seeds_name);

/// Throws hand::Error(seeds_name, ...) for a seed label (>= 2) that no bone of `skeleton` has.
void check_seed_labels(const Volume& seeds, const rig::Skeleton& skeleton, const std::string& seeds_name);

/// Sets summary.bones[b].voxels to the voxels of skeleton bone b in `labels` (labels of no
/// bone are not counted); bones are added, in skeleton order, when summary.bones is empty.
/// For a label map made another way than segment_bones (the full bone of segment_full).
void count_bone_voxels(const Volume& labels, const rig::Skeleton& skeleton, SegmentSummary& summary);

/// Dice of each skeleton bone that `reference` holds, between `labels` and `reference` (same
/// grid), in skeleton order: (bone name, Dice).
std::vector<std::pair<std::string, double>> bone_dice(const Volume& labels, const Volume& reference,
                                                      const rig::Skeleton& skeleton);

}  // namespace hand::seg
