#include "hand/seg/slicer_seeds.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>

#include "hand/core/error.h"

namespace hand::seg {

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

/// The seed label of each segment (1 background, else its bone's label).
std::vector<int> segment_labels(const io::SlicerSegmentation& seg, const rig::Skeleton& skeleton,
                                const std::string& path) {
  std::map<std::string, int> by_name{{"background", 1}, {"bg", 1}};
  for (const auto& b : skeleton.bones) by_name[lower(b.name)] = b.label;
  std::vector<int> labels;
  std::map<int, std::string> taken;
  for (const auto& s : seg.segments) {
    auto it = by_name.find(lower(s.name));
    if (it == by_name.end())
      throw Error(path, "segment '" + s.name + "' (" + s.id + ") names no bone of the skeleton: name each segment "
                        "after its bone (" + skeleton.bones.front().name + ", " + skeleton.bones.back().name +
                        ", ...) or 'background'");
    if (it->second != 1 && taken.count(it->second))
      throw Error(path, "segments '" + taken[it->second] + "' and '" + s.name + "' name the same bone");
    taken[it->second] = s.name;
    labels.push_back(it->second);
  }
  return labels;
}

/// The whole-voxel offset of `layer`'s index 0 in the grid of `mri`; throws when the grids differ.
Eigen::Vector3i grid_offset(const Volume& layer, const Volume& mri, const std::string& path) {
  const double spacing = ((layer.spacing - mri.spacing).array().abs() / mri.spacing.array()).maxCoeff();
  const double direction = (layer.direction - mri.direction).cwiseAbs().maxCoeff();
  const Eigen::Vector3d at = mri.continuous_index(layer.origin);
  const Eigen::Vector3d whole = at.array().round();
  if (!at.allFinite() || whole.cwiseAbs().maxCoeff() > (1 << 30) || spacing > 1e-4 || direction > 1e-4 ||
      (at - whole).cwiseAbs().maxCoeff() > 1e-3)
    throw Error(path, "not on the scan's voxel grid (spacing, directions or origin differ: save the segmentation "
                      "with the scan as its reference geometry in Slicer)");
  return whole.cast<int>();
}

}  // namespace

Volume seeds_from_slicer(const io::SlicerSegmentation& seg, const rig::Skeleton& skeleton, const Volume& mri,
                         const std::string& path, SlicerSeedReport* report) {
  const std::vector<int> labels = segment_labels(seg, skeleton, path);
  Volume seeds(mri.dims, mri.spacing, 0.f);  // the scan's grid, not a copy of its voxels
  seeds.origin = mri.origin;
  seeds.direction = mri.direction;
  seeds.kind = VoxelKind::Label;
  std::vector<char> conflict(seeds.size(), 0);
  SlicerSeedReport r;
  for (std::size_t L = 0; L < seg.layers.size(); ++L) {
    const Volume& layer = seg.layers[L];
    std::map<int, int> seed_of;  // value in this layer -> seed label
    for (std::size_t s = 0; s < seg.segments.size(); ++s)
      if (seg.segments[s].layer == static_cast<int>(L)) seed_of[seg.segments[s].label] = labels[s];
    const Eigen::Vector3i off = grid_offset(layer, mri, path);
    for (int k = 0; k < layer.dims.z(); ++k)
      for (int j = 0; j < layer.dims.y(); ++j)
        for (int i = 0; i < layer.dims.x(); ++i) {
          const float v = layer.at(i, j, k);
          if (v == 0) continue;
          auto it = seed_of.find(static_cast<int>(std::lround(v)));
          if (it == seed_of.end()) continue;  // a value no segment claims: not a seed
          const Eigen::Vector3i q = off + Eigen::Vector3i(i, j, k);
          if (!mri.contains(q.x(), q.y(), q.z())) {
            ++r.outside;
            continue;
          }
          const std::size_t at = mri.index(q.x(), q.y(), q.z());
          if (seeds.data[at] != 0 && seeds.data[at] != static_cast<float>(it->second)) conflict[at] = 1;
          seeds.data[at] = static_cast<float>(it->second);
        }
  }
  for (std::size_t i = 0; i < seeds.size(); ++i) {
    if (conflict[i]) {
      seeds.data[i] = 0;
      ++r.overlapping;
    } else if (seeds.data[i] != 0) {
      ++r.voxels;
    }
  }
  if (report) *report = r;
  return seeds;
}

}  // namespace hand::seg
