#include "hand/seg/cortical.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <queue>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/gaussian_blur.h"
#include "hand/seg/segment.h"

namespace hand::seg {

Volume segment_full(const Volume& mri, const Volume& canc, const CorticalOptions& o, CorticalSummary* summary) {
  auto t0 = std::chrono::steady_clock::now();
  if (!canc.same_grid(mri, 0.01 * mri.spacing.minCoeff()))
    throw Error("cancellous labels", "not on the grid of the volume");
  const Eigen::Vector3i dims = mri.dims;
  const std::size_t N = mri.size();
  const float inf = std::numeric_limits<float>::infinity();

  // 1. Distance to the nearest cancellous voxel and its bone (26-neighbour Dijkstra).
  std::vector<float> dist(N, inf);
  std::vector<float> near(N, 0.f);
  struct Item {
    float d;
    std::size_t v;
    bool operator>(const Item& other) const { return d > other.d; }
  };
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> pq;
  std::size_t cancellous_voxels = 0;
  for (std::size_t v = 0; v < N; ++v)
    if (canc.data[v] > 0) {
      dist[v] = 0;
      near[v] = canc.data[v];
      pq.push({0.f, v});
      ++cancellous_voxels;
    }
  if (cancellous_voxels == 0) throw Error("cancellous labels", "no bone voxel to start from");
  struct Step {
    int di, dj, dk;
    float cost;
  };
  std::vector<Step> steps;
  for (int dk = -1; dk <= 1; ++dk)
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di)
        if (di || dj || dk)
          steps.push_back({di, dj, dk,
                           static_cast<float>(Eigen::Vector3d(di * mri.spacing.x(), dj * mri.spacing.y(),
                                                              dk * mri.spacing.z())
                                                  .norm())});
  auto ijk = [&](std::size_t v) {
    return Eigen::Vector3i(static_cast<int>(v % dims.x()), static_cast<int>(v / dims.x() % dims.y()),
                           static_cast<int>(v / (static_cast<std::size_t>(dims.x()) * dims.y())));
  };
  while (!pq.empty()) {
    Item it = pq.top();
    pq.pop();
    if (it.d > dist[it.v]) continue;
    Eigen::Vector3i p = ijk(it.v);
    for (const Step& s : steps) {
      int i = p.x() + s.di, j = p.y() + s.dj, k = p.z() + s.dk;
      if (!mri.contains(i, j, k)) continue;
      std::size_t u = mri.index(i, j, k);
      float d = it.d + s.cost;
      if (d < dist[u] && d <= o.band_mm) {
        dist[u] = d;
        near[u] = near[it.v];
        pq.push({d, u});
      }
    }
  }
  std::vector<std::size_t> band;
  for (std::size_t v = 0; v < N; ++v)
    if (dist[v] > 0 && dist[v] <= o.band_mm) band.push_back(v);

  // 2. Gradient magnitude of the smoothed volume, quantised.
  std::vector<float> sm = gaussian_blur(mri, o.sigma_mm);
  std::vector<int> level(N, -1);
  std::vector<float> grad(band.size());
  for (std::size_t q = 0; q < band.size(); ++q) {
    Eigen::Vector3i p = ijk(band[q]);
    Eigen::Vector3d g;
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3i lo = p, hi = p;
      lo[a] = std::max(0, p[a] - 1);
      hi[a] = std::min(dims[a] - 1, p[a] + 1);
      g[a] = (sm[mri.index(hi.x(), hi.y(), hi.z())] - sm[mri.index(lo.x(), lo.y(), lo.z())]) /
             ((hi[a] - lo[a]) * mri.spacing[a]);
    }
    grad[q] = static_cast<float>(g.norm());
  }
  std::vector<float> sorted(grad);
  std::sort(sorted.begin(), sorted.end());
  float top = sorted.empty() ? 1.f : std::max(1e-6f, sorted[static_cast<std::size_t>(0.99 * (sorted.size() - 1))]);
  for (std::size_t q = 0; q < band.size(); ++q)
    level[band[q]] = std::min(o.levels - 1, static_cast<int>(grad[q] / top * (o.levels - 1)));

  // 3. Watershed: regional minima (plateaus with no lower band neighbour) flooded in level
  // order, first come first served within a level.
  static const int n6[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  std::vector<int> basin(N, 0);
  std::vector<std::uint8_t> seen(N, 0);
  int basins = 0;
  std::vector<std::deque<std::size_t>> queue(o.levels);
  for (std::size_t v0 : band) {
    if (seen[v0]) continue;
    std::vector<std::size_t> plateau{v0};
    seen[v0] = 1;
    bool minimum = true;
    for (std::size_t q = 0; q < plateau.size(); ++q) {
      Eigen::Vector3i p = ijk(plateau[q]);
      for (const auto& d : n6) {
        int i = p.x() + d[0], j = p.y() + d[1], k = p.z() + d[2];
        if (!mri.contains(i, j, k)) continue;
        std::size_t u = mri.index(i, j, k);
        if (level[u] < 0) continue;
        if (level[u] < level[v0]) minimum = false;
        if (level[u] == level[v0] && !seen[u]) {
          seen[u] = 1;
          plateau.push_back(u);
        }
      }
    }
    if (!minimum) continue;
    ++basins;
    for (std::size_t v : plateau) {
      basin[v] = basins;
      queue[level[v]].push_back(v);
    }
  }
  for (int l = 0; l < o.levels; ++l)
    while (!queue[l].empty()) {
      std::size_t v = queue[l].front();
      queue[l].pop_front();
      Eigen::Vector3i p = ijk(v);
      for (const auto& d : n6) {
        int i = p.x() + d[0], j = p.y() + d[1], k = p.z() + d[2];
        if (!mri.contains(i, j, k)) continue;
        std::size_t u = mri.index(i, j, k);
        if (level[u] < 0 || basin[u] != 0) continue;
        basin[u] = basin[v];
        queue[std::max(l, level[u])].push_back(u);
      }
    }

  // 4. Per bone, the threshold between its dark shell and what lies around it: Otsu's on the
  // intensities of its band (fat, muscle and tendon around bones differ too much for one
  // global threshold). A basin touching the bone's cancellous region is its cortex when most
  // of its voxels are below that threshold.
  const int nlabels = static_cast<int>(*std::max_element(canc.data.begin(), canc.data.end())) + 1;
  std::vector<std::vector<float>> band_values(nlabels);
  for (std::size_t v : band) band_values[static_cast<int>(near[v])].push_back(mri.data[v]);
  std::vector<float> threshold(nlabels, -inf);
  for (int l = 1; l < nlabels; ++l) {
    auto& x = band_values[l];
    if (x.size() < 16) continue;
    auto [mn, mx] = std::minmax_element(x.begin(), x.end());
    const int bins = 256;
    std::vector<double> h(bins, 0);
    double w = (*mx - *mn) / bins + 1e-12;
    for (float y : x) h[std::min(bins - 1, static_cast<int>((y - *mn) / w))] += 1;
    double total = static_cast<double>(x.size()), sum_all = 0;
    for (int i = 0; i < bins; ++i) sum_all += i * h[i];
    double w0 = 0, s0 = 0, best = -1;
    int cut = bins / 2;
    for (int i = 0; i < bins; ++i) {
      w0 += h[i];
      s0 += i * h[i];
      if (w0 == 0 || w0 == total) continue;
      double m0 = s0 / w0, m1 = (sum_all - s0) / (total - w0);
      double between = w0 * (total - w0) * (m0 - m1) * (m0 - m1);
      if (between > best) best = between, cut = i;
    }
    threshold[l] = static_cast<float>(*mn + (cut + 1) * w);
  }
  std::vector<std::size_t> dark_count(basins + 1, 0), count(basins + 1, 0);
  std::vector<std::vector<float>> touches(basins + 1);
  for (std::size_t v : band) {
    int b = basin[v];
    ++count[b];
    dark_count[b] += mri.data[v] < threshold[static_cast<int>(near[v])];
    Eigen::Vector3i p = ijk(v);
    for (const auto& d : n6) {
      int i = p.x() + d[0], j = p.y() + d[1], k = p.z() + d[2];
      if (!mri.contains(i, j, k)) continue;
      float l = canc.data[mri.index(i, j, k)];
      if (l > 0 && std::find(touches[b].begin(), touches[b].end(), l) == touches[b].end()) touches[b].push_back(l);
    }
  }
  Volume full = canc;
  full.kind = VoxelKind::Label;
  CorticalSummary S;
  std::vector<std::uint8_t> cortical(basins + 1, 0);
  for (int b = 1; b <= basins; ++b)
    if (count[b] && 2 * dark_count[b] > count[b] && !touches[b].empty()) {
      cortical[b] = 1;
      ++S.cortical_basins;
    }
  for (std::size_t v : band) {
    int b = basin[v];
    if (!cortical[b]) continue;
    // Beyond max_cortex_mm only clearly dark voxels: the thick shaft cortex.
    if (dist[v] > o.max_cortex_mm &&
        !(dist[v] <= o.dark_cortex_mm && mri.data[v] < o.dark_fraction * threshold[static_cast<int>(near[v])]))
      continue;
    if (std::find(touches[b].begin(), touches[b].end(), near[v]) == touches[b].end()) continue;
    full.data[v] = near[v];
    ++S.cortical_voxels;
  }
  // 5. Partial-volume voxels of the shell's outer edge often fall in the basin outside it:
  // grow into band voxels below the bone's threshold next to the bone (two passes), then
  // close: a voxel whose 6 neighbours are at least 4 of one bone joins it.
  for (int pass = 0; pass < o.grow_passes + 1; ++pass) {
    std::vector<std::size_t> add;
    std::vector<float> add_label;
    for (std::size_t v : band) {
      if (full.data[v] > 0 || dist[v] > o.max_cortex_mm) continue;
      const float l = near[v];
      Eigen::Vector3i p = ijk(v);
      int same = 0;
      for (const auto& d : n6) {
        int i = p.x() + d[0], j = p.y() + d[1], k = p.z() + d[2];
        if (mri.contains(i, j, k) && full.data[mri.index(i, j, k)] == l) ++same;
      }
      bool grow = pass < o.grow_passes && same >= 1 && mri.data[v] < threshold[static_cast<int>(l)];
      if (grow || same >= 4) {
        add.push_back(v);
        add_label.push_back(l);
      }
    }
    for (std::size_t q = 0; q < add.size(); ++q) full.data[add[q]] = add_label[q];
    S.cortical_voxels += add.size();
  }
  S.basins = basins;
  S.band_voxels = band.size();
  S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = S;
  return full;
}

}  // namespace hand::seg
