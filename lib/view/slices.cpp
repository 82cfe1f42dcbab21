// Orthogonal slices of a scan with its label map blended in (hview's segmentation pictures).
#include <algorithm>
#include <cmath>
#include <map>

#include "hand/core/error.h"
#include "hand/seg/label_files.h"
#include "hand/view/colours.h"
#include "hand/view/scene.h"

namespace hand::view {
namespace {

using Colours = std::map<int, Eigen::Vector3d>;

// Per axis, the slice with the most labelled voxels (the middle slice without labels).
Eigen::Vector3i busiest_slices(const Volume& grid, const Volume* labels) {
  Eigen::Vector3i best = grid.dims / 2;
  if (!labels) return best;
  std::vector<std::size_t> count[3] = {std::vector<std::size_t>(grid.dims.x()), std::vector<std::size_t>(grid.dims.y()),
                                       std::vector<std::size_t>(grid.dims.z())};
  for (int k = 0; k < grid.dims.z(); ++k)
    for (int j = 0; j < grid.dims.y(); ++j)
      for (int i = 0; i < grid.dims.x(); ++i)
        if (labels->at(i, j, k) > 1.5f) ++count[0][i], ++count[1][j], ++count[2][k];
  for (int a = 0; a < 3; ++a) {
    const auto it = std::max_element(count[a].begin(), count[a].end());
    if (*it > 0) best[a] = static_cast<int>(it - count[a].begin());
  }
  return best;
}

// Grey levels from the 1st to the 99.5th percentile of a sample of the voxels.
std::pair<float, float> window(const Volume* mri) {
  if (!mri || mri->data.empty()) return {0.f, 1.f};
  std::vector<float> s;
  for (std::size_t i = 0; i < mri->data.size(); i += 7)
    if (std::isfinite(mri->data[i])) s.push_back(mri->data[i]);
  if (s.empty()) return {0.f, 1.f};
  auto at = [&](double q) {
    auto it = s.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(s.size() - 1));
    std::nth_element(s.begin(), it, s.end());
    return *it;
  };
  const float lo = at(0.01), hi = at(0.995);
  return {lo, hi > lo ? hi : lo + 1.f};
}

// The block of voxels that holds the hand: tissue brighter than a quarter of the grey window,
// and the labels, with 3 mm around; the whole grid when there is neither.
void crop(const Volume& grid, const Volume* mri, const Volume* labels, std::pair<float, float> grey,
          Eigen::Vector3i& lo, Eigen::Vector3i& hi) {
  lo = grid.dims, hi = Eigen::Vector3i::Constant(-1);
  const float bright = grey.first + 0.25f * (grey.second - grey.first);
  for (int k = 0; k < grid.dims.z(); ++k)
    for (int j = 0; j < grid.dims.y(); ++j)
      for (int i = 0; i < grid.dims.x(); ++i)
        if ((mri && mri->at(i, j, k) > bright) || (labels && labels->at(i, j, k) > 1.5f)) {
          lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
          hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
        }
  if (hi.x() < 0) {
    lo.setZero(), hi = grid.dims - Eigen::Vector3i::Ones();
    return;
  }
  const Eigen::Vector3i pad = (3.0 / grid.spacing.array()).ceil().cast<int>();
  lo = (lo - pad).cwiseMax(Eigen::Vector3i::Zero());
  hi = (hi + pad).cwiseMin(grid.dims - Eigen::Vector3i::Ones());
}

float trilinear(const Volume& v, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = p.cwiseMax(Eigen::Vector3d::Zero()).cwiseMin((v.dims.array() - 1).cast<double>().matrix());
  const Eigen::Vector3i a = q.array().floor().cast<int>();
  const Eigen::Vector3i b = (a.array() + 1).min(v.dims.array() - 1);
  const Eigen::Vector3d t = q - a.cast<double>();
  float out = 0;
  for (int c = 0; c < 8; ++c) {
    const int i = c & 1 ? b.x() : a.x(), j = c & 2 ? b.y() : a.y(), k = c & 4 ? b.z() : a.z();
    const double w = (c & 1 ? t.x() : 1 - t.x()) * (c & 2 ? t.y() : 1 - t.y()) * (c & 4 ? t.z() : 1 - t.z());
    out += static_cast<float>(w) * v.at(i, j, k);
  }
  return out;
}

// One slice: picture axes (h, v) are grid axes; `fixed` the third axis at index `at`. Pixel
// (x, y) of the w x h block at (x0, y0) samples index h = x / scale_h, v grows upwards.
struct SliceView {
  int h_axis, v_axis, fixed_axis, at, x0, y0, w, h;
};

struct SliceInputs {
  const Volume& grid;
  const Volume* mri;
  const Volume* labels;
  std::pair<float, float> grey;
  const Colours& colours;
  double px_per_mm;
  Eigen::Vector3i cross;
  Eigen::Vector3i lo;  ///< the first voxel of the cropped block shown
};

Eigen::Vector3d slice_index(const SliceInputs& in, const SliceView& s, int x, int y) {
  Eigen::Vector3d p;
  p[s.fixed_axis] = s.at;
  p[s.h_axis] = in.lo[s.h_axis] + (x + 0.5) / (in.px_per_mm * in.grid.spacing[s.h_axis]) - 0.5;
  p[s.v_axis] = in.lo[s.v_axis] + (s.h - 1 - y + 0.5) / (in.px_per_mm * in.grid.spacing[s.v_axis]) - 0.5;
  return p;
}

int label_at(const SliceInputs& in, const Eigen::Vector3d& p) {
  if (!in.labels) return 0;
  const Eigen::Vector3i q = p.array().round().cast<int>();
  if (!in.labels->contains(q.x(), q.y(), q.z())) return 0;
  return static_cast<int>(std::lround(in.labels->at(q.x(), q.y(), q.z())));
}

void draw_slice(const SliceInputs& in, const SliceView& s, io::Image& img) {
  std::vector<int> lab(static_cast<std::size_t>(s.w) * s.h);
  for (int y = 0; y < s.h; ++y)
    for (int x = 0; x < s.w; ++x) lab[static_cast<std::size_t>(y) * s.w + x] = label_at(in, slice_index(in, s, x, y));
  const double cross_h = (in.cross[s.h_axis] - in.lo[s.h_axis] + 0.5) * in.px_per_mm * in.grid.spacing[s.h_axis];
  const double cross_v = s.h - (in.cross[s.v_axis] - in.lo[s.v_axis] + 0.5) * in.px_per_mm * in.grid.spacing[s.v_axis];
  for (int y = 0; y < s.h; ++y)
    for (int x = 0; x < s.w; ++x) {
      const float g = in.mri ? trilinear(*in.mri, slice_index(in, s, x, y)) : 0.f;
      const float grey = std::clamp((g - in.grey.first) / (in.grey.second - in.grey.first), 0.f, 1.f);
      Eigen::Vector3d c = Eigen::Vector3d::Constant(grey);
      const int l = lab[static_cast<std::size_t>(y) * s.w + x];
      const auto col = in.colours.find(l);
      if (l > 1 && col != in.colours.end()) {
        bool edge = false;
        for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          const int u = std::clamp(x + dx, 0, s.w - 1), v = std::clamp(y + dy, 0, s.h - 1);
          edge |= lab[static_cast<std::size_t>(v) * s.w + u] != l;
        }
        const double a = edge ? 0.9 : 0.42;
        c = (1 - a) * c + a * col->second;
      }
      if (std::abs(x - cross_h) < 0.5 || std::abs(y - cross_v) < 0.5) c = 0.55 * c + 0.45 * Eigen::Vector3d(1, 0.9, 0.3);
      const auto rgb = to_rgb8(c);
      std::copy(rgb.begin(), rgb.end(), img.pixel(s.x0 + x, s.y0 + y));
    }
}

io::Image draw_slices(const Volume* mri, const Volume* labels, const Colours& colours, int width, int height) {
  const Volume& grid = mri ? *mri : *labels;
  const std::pair<float, float> grey = window(mri);
  Eigen::Vector3i lo, last;
  crop(grid, mri, labels, grey, lo, last);
  const Eigen::Vector3d mm = (last - lo + Eigen::Vector3i::Ones()).cast<double>().cwiseProduct(grid.spacing);
  const double gap_mm = 0.02 * std::max(mm.y() + mm.z(), mm.x() + mm.z());
  const double total_w = mm.y() + gap_mm + mm.z(), total_h = mm.x() + gap_mm + mm.z();
  const double px = std::min(width / total_w, height / total_h);
  const int wj = static_cast<int>(mm.y() * px), wk = static_cast<int>(mm.z() * px), hi = static_cast<int>(mm.x() * px);
  const int gap = static_cast<int>(gap_mm * px);
  io::Image img(std::max(1, wj + gap + wk), std::max(1, hi + gap + wk), 3, 255);
  const SliceInputs in{grid, mri, labels, grey, colours, px, busiest_slices(grid, labels), lo};
  draw_slice(in, {1, 0, 2, in.cross.z(), 0, 0, wj, hi}, img);         // k slice: j right, i up
  draw_slice(in, {2, 0, 1, in.cross.y(), wj + gap, 0, wk, hi}, img);   // j slice: k right, i up
  draw_slice(in, {1, 2, 0, in.cross.x(), 0, hi + gap, wj, wk}, img);   // i slice: j right, k up
  return img;
}

Colours label_colours(const Volume& labels, const rig::Skeleton& skeleton) {
  Colours c;
  for (float v : labels.data) {
    const int l = static_cast<int>(std::lround(v));
    if (l < 2 || c.count(l)) continue;
    const int b = skeleton.bone_with_label(l);
    if (b >= 0) {
      c[l] = bone_colour(skeleton.bones[b].name);
    } else {
      unsigned char rgb[3];
      seg::label_colour(l, rgb);
      c[l] = Eigen::Vector3d(rgb[0], rgb[1], rgb[2]) / 255.0;
    }
  }
  return c;
}

}  // namespace

ImageItem slices_item(std::shared_ptr<const Volume> mri, std::shared_ptr<const Volume> labels,
                      const rig::Skeleton& skeleton, const std::string& labels_what) {
  if (!mri && !labels) throw Error("slices: no volume");
  if (mri && labels && !labels->same_grid(*mri, 0.01))
    throw Error(labels_what, "the label map is not on the scan's grid (dims, spacing, origin or direction differ)");
  const Colours colours = labels ? label_colours(*labels, skeleton) : Colours{};
  return ImageItem{[mri, labels, colours](int w, int h) { return draw_slices(mri.get(), labels.get(), colours, w, h); }};
}

std::vector<LegendEntry> label_legend(const Volume& labels, const rig::Skeleton& skeleton) {
  std::vector<LegendEntry> out;
  for (const auto& [l, c] : label_colours(labels, skeleton)) {
    const int b = skeleton.bone_with_label(l);
    out.push_back({b >= 0 ? skeleton.bones[b].name : "label " + std::to_string(l), c});
  }
  return out;
}

}  // namespace hand::view
