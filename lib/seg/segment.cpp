#include "hand/seg/segment.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <set>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/mesh/voxelize.h"

namespace hand::seg {
namespace {

struct Box {
  Eigen::Vector3i lo, hi;  // inclusive
  Eigen::Vector3i dims() const { return hi - lo + Eigen::Vector3i::Ones(); }
  std::size_t size() const { return static_cast<std::size_t>(dims().prod()); }
};

// Copies a box of a float volume (x fastest).
template <typename T, typename F>
std::vector<T> crop(const Volume& v, const Box& b, F convert) {
  std::vector<T> out;
  out.reserve(b.size());
  for (int k = b.lo.z(); k <= b.hi.z(); ++k)
    for (int j = b.lo.y(); j <= b.hi.y(); ++j)
      for (int i = b.lo.x(); i <= b.hi.x(); ++i) out.push_back(convert(v.at(i, j, k)));
  return out;
}

Box expand(const Box& b, double margin_mm, const Volume& v) {
  Box r = b;
  for (int a = 0; a < 3; ++a) {
    int m = static_cast<int>(std::ceil(margin_mm / v.spacing[a]));
    r.lo[a] = std::max(0, b.lo[a] - m);
    r.hi[a] = std::min(v.dims[a] - 1, b.hi[a] + m);
  }
  return r;
}

std::uint64_t hash_seeds(const Volume& seeds, const Box& b) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a over (position, label) of every seed
  for (int k = b.lo.z(); k <= b.hi.z(); ++k)
    for (int j = b.lo.y(); j <= b.hi.y(); ++j)
      for (int i = b.lo.x(); i <= b.hi.x(); ++i) {
        float s = seeds.at(i, j, k);
        if (s == 0.f) continue;
        for (std::uint64_t x : {static_cast<std::uint64_t>(seeds.index(i, j, k)), static_cast<std::uint64_t>(s)}) {
          h ^= x;
          h *= 1099511628211ull;
        }
      }
  return h;
}

}  // namespace

std::pair<double, double> robust_intensity_range(const Volume& v) {
  std::vector<float> s;
  std::size_t step = std::max<std::size_t>(1, v.size() / 2000000);
  for (std::size_t i = 0; i < v.size(); i += step) s.push_back(v.data[i]);
  std::sort(s.begin(), s.end());
  double lo = s[static_cast<std::size_t>(0.01 * (s.size() - 1))];
  double hi = s[static_cast<std::size_t>(0.99 * (s.size() - 1))];
  if (!(hi > lo)) hi = lo + 1;
  return {lo, hi};
}

void check_segmentation_input(const Volume& mri, const Volume& seeds, const std::string& mri_name,
                              const std::string& seeds_name) {
  if (mri.empty()) throw Error(mri_name, "the volume is empty");
  if (seeds.dims != mri.dims)
    throw Error(seeds_name, "seeds are on another grid (" + std::to_string(seeds.dims.x()) + "x" +
                                std::to_string(seeds.dims.y()) + "x" + std::to_string(seeds.dims.z()) +
                                " voxels, the volume has " + std::to_string(mri.dims.x()) + "x" +
                                std::to_string(mri.dims.y()) + "x" + std::to_string(mri.dims.z()) + ")");
  if (!seeds.same_grid(mri, 0.01 * mri.spacing.minCoeff()))
    throw Error(seeds_name, "seeds are on another grid (same size, different world placement)");
  std::size_t nan = 0;
  for (float x : mri.data) nan += !std::isfinite(x);
  if (nan) throw Error(mri_name, std::to_string(nan) + " voxels are NaN or infinite");
  for (float s : seeds.data)
    if (!std::isfinite(s) || s < 0 || s != std::floor(s))
      throw Error(seeds_name, "seed labels must be non-negative integers");
}

void check_seed_labels(const Volume& seeds, const rig::Skeleton& skeleton, const std::string& seeds_name) {
  std::set<int> labels;
  for (float v : seeds.data)
    if (v >= 2) labels.insert(static_cast<int>(v));
  for (int label : labels)
    if (skeleton.bone_with_label(label) < 0)
      throw Error(seeds_name, "seed label " + std::to_string(label) + " is not a bone of the skeleton (" +
                                  skeleton.name + ")");
}

Volume segment_bones(const Volume& mri, const Volume& seeds, const rig::Skeleton& skeleton,
                     const SegmentOptions& o, SegmentSummary* summary, const PreviousRun* previous,
                     std::vector<BoneProbability>* probabilities) {
  auto t0 = std::chrono::steady_clock::now();
  check_segmentation_input(mri, seeds, "volume", "seeds");
  if (!(o.beta > 0) || !(o.margin_mm > 0)) throw Error("options", "beta and margin must be positive");
  SegmentSummary S;

  // Seed boxes per label.
  std::map<int, Box> seed_box;
  std::map<int, std::size_t> seed_count;
  for (int k = 0; k < seeds.dims.z(); ++k)
    for (int j = 0; j < seeds.dims.y(); ++j)
      for (int i = 0; i < seeds.dims.x(); ++i) {
        int l = static_cast<int>(seeds.at(i, j, k));
        if (l < 2) continue;
        const Eigen::Vector3i p(i, j, k);
        auto [it, fresh] = seed_box.try_emplace(l, Box{p, p});
        if (!fresh) {
          it->second.lo = it->second.lo.cwiseMin(p);
          it->second.hi = it->second.hi.cwiseMax(p);
        }
        ++seed_count[l];
      }
  check_seed_labels(seeds, skeleton, "seeds");

  auto [lo, hi] = robust_intensity_range(mri);
  S.normalise_lo = lo;
  S.normalise_hi = hi;
  std::vector<float> g(mri.size());
  for (std::size_t v = 0; v < mri.size(); ++v) g[v] = static_cast<float>((mri.data[v] - lo) / (hi - lo));

  // Previous run: per label, the box and seed hash it was solved with.
  std::map<int, std::pair<Box, std::uint64_t>> before;
  if (previous && previous->labels) {
    if (!previous->labels->same_grid(mri)) throw Error("--init", "the previous label map is on another grid");
    const auto& rec = previous->record;
    bool same_options = rec.value("beta", -1.0) == o.beta && rec.value("margin_mm", -1.0) == o.margin_mm;
    if (same_options && rec.contains("bones"))
      for (const auto& b : rec["bones"]) {
        Box bx{Eigen::Vector3i(b["lo"][0].get<int>(), b["lo"][1].get<int>(), b["lo"][2].get<int>()),
               Eigen::Vector3i(b["hi"][0].get<int>(), b["hi"][1].get<int>(), b["hi"][2].get<int>())};
        before[b["label"].get<int>()] = {bx, std::stoull(b["seed_hash"].get<std::string>())};
      }
  }

  // One problem per bone with seeds, the largest first (better balance over the threads).
  struct Job {
    int bone;
    Box box;
  };
  std::vector<Job> jobs;
  std::string unseeded;  // one warning for all of them (a label map of one object has 26)
  int unseeded_count = 0;
  for (std::size_t b = 0; b < skeleton.bones.size(); ++b) {
    BoneOutcome out;
    out.name = skeleton.bones[b].name;
    out.label = skeleton.bones[b].label;
    auto it = seed_box.find(out.label);
    if (it == seed_box.end()) {
      if (o.strict) throw Error("seeds", "bone '" + out.name + "' (label " + std::to_string(out.label) + ") has no seeds");
      unseeded += (unseeded.empty() ? "" : ", ") + out.name + " (" + std::to_string(out.label) + ")";
      ++unseeded_count;
      out.skipped = true;
    } else {
      Box box = expand(it->second, o.margin_mm, mri);
      out.lo = box.lo;
      out.hi = box.hi;
      out.seed_voxels = seed_count[out.label];
      out.seed_hash = hash_seeds(seeds, box);
      auto prev = before.find(out.label);
      out.reused = prev != before.end() && prev->second.first.lo == box.lo &&
                   prev->second.first.hi == box.hi && prev->second.second == out.seed_hash;
      jobs.push_back({static_cast<int>(b), box});
    }
    S.bones.push_back(out);
  }
  if (unseeded_count)
    log::warn(std::to_string(unseeded_count) + (unseeded_count == 1 ? " bone" : " bones") +
              " of the skeleton without seeds, skipped: " + unseeded);
  std::sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) { return a.box.size() > b.box.size(); });

  // Solve: each bone's own seeds (class 1) against every other seed (class 2).
  std::vector<std::vector<std::uint8_t>> mask(skeleton.bones.size());
  if (probabilities) probabilities->clear();
  std::vector<BoneProbability> probs(skeleton.bones.size());
  Progress progress("random walks", jobs.size());
  WalkerOptions wo;
  wo.solver = o.solver;
  wo.tolerance = o.tolerance;
  wo.max_iterations = o.max_iterations;
  tbb::parallel_for(std::size_t(0), jobs.size(), std::size_t(1), [&](std::size_t n) {
    const Job& job = jobs[n];
    BoneOutcome& out = S.bones[job.bone];
    const float label = static_cast<float>(out.label);
    if (out.reused) {
      mask[job.bone] = crop<std::uint8_t>(*previous->labels, job.box, [&](float x) { return x == label; });
      progress.advance();
      return;
    }
    WalkerProblem P;
    P.dims = job.box.dims();
    P.spacing = mri.spacing;
    P.beta = o.beta;
    P.classes = 2;
    std::vector<float> gi;
    gi.reserve(job.box.size());
    for (int k = job.box.lo.z(); k <= job.box.hi.z(); ++k)
      for (int j = job.box.lo.y(); j <= job.box.hi.y(); ++j)
        for (int i = job.box.lo.x(); i <= job.box.hi.x(); ++i) gi.push_back(g[mri.index(i, j, k)]);
    std::vector<int> si = crop<int>(seeds, job.box, [&](float s) { return s == 0.f ? 0 : s == label ? 1 : 2; });
    // The domain: voxels of the box within the margin of this bone's own seeds (a box alone
    // wastes most of its voxels on oblique bones such as the thumb's).
    {
      const Eigen::Vector3i d = job.box.dims();
      std::vector<std::uint8_t> near(si.size(), 0);
      Eigen::Vector3i r;
      for (int a = 0; a < 3; ++a) r[a] = static_cast<int>(std::ceil(o.margin_mm / mri.spacing[a]));
      std::vector<std::ptrdiff_t> ball;
      for (int c = -r.z(); c <= r.z(); ++c)
        for (int b = -r.y(); b <= r.y(); ++b)
          for (int a = -r.x(); a <= r.x(); ++a) {
            Eigen::Vector3d mm(a * mri.spacing.x(), b * mri.spacing.y(), c * mri.spacing.z());
            if (mm.norm() <= o.margin_mm) ball.push_back(a + static_cast<std::ptrdiff_t>(d.x()) * (b + static_cast<std::ptrdiff_t>(d.y()) * c));
          }
      for (int k = 0; k < d.z(); ++k)
        for (int j = 0; j < d.y(); ++j)
          for (int i = 0; i < d.x(); ++i) {
            std::size_t v = i + static_cast<std::size_t>(d.x()) * (j + static_cast<std::size_t>(d.y()) * k);
            if (si[v] != 1) continue;
            const bool inner = i >= r.x() && j >= r.y() && k >= r.z() && i + r.x() < d.x() &&
                               j + r.y() < d.y() && k + r.z() < d.z();
            if (inner) {
              for (std::ptrdiff_t off : ball) near[v + off] = 1;
              continue;
            }
            for (int c = -r.z(); c <= r.z(); ++c)
              for (int b = -r.y(); b <= r.y(); ++b)
                for (int a = -r.x(); a <= r.x(); ++a) {
                  int x = i + a, y = j + b, z = k + c;
                  if (x < 0 || y < 0 || z < 0 || x >= d.x() || y >= d.y() || z >= d.z()) continue;
                  Eigen::Vector3d mm(a * mri.spacing.x(), b * mri.spacing.y(), c * mri.spacing.z());
                  if (mm.norm() <= o.margin_mm)
                    near[x + static_cast<std::size_t>(d.x()) * (y + static_cast<std::size_t>(d.y()) * z)] = 1;
                }
          }
      // The domain's rim is background: the bone is taken to lie within the margin of its
      // strokes, so a region with few background strokes cannot leak to the rim.
      for (int k = 0; k < d.z(); ++k)
        for (int j = 0; j < d.y(); ++j)
          for (int i = 0; i < d.x(); ++i) {
            std::size_t v = i + static_cast<std::size_t>(d.x()) * (j + static_cast<std::size_t>(d.y()) * k);
            if (!near[v] || si[v] != 0) continue;
            bool rim = i == 0 || j == 0 || k == 0 || i + 1 == d.x() || j + 1 == d.y() || k + 1 == d.z() ||
                       !near[v - 1] || !near[v + 1] || !near[v - d.x()] || !near[v + d.x()] ||
                       !near[v - static_cast<std::size_t>(d.x()) * d.y()] ||
                       !near[v + static_cast<std::size_t>(d.x()) * d.y()];
            if (rim) si[v] = 2;
          }
      for (std::size_t v = 0; v < si.size(); ++v)
        if (!near[v]) si[v] = -1;
    }
    P.intensity = gi.data();
    P.seeds = si.data();
    WalkerResult r = solve_random_walker(P, wo);
    out.unknowns = r.unknowns;
    out.iterations = r.iterations;
    out.residual = r.residual;
    out.converged = r.converged;
    out.seconds = r.seconds;
    std::vector<std::uint8_t> m(job.box.size());
    for (std::size_t v = 0; v < m.size(); ++v) m[v] = si[v] >= 0 && r.probability[2 * v] > 0.5f;
    mask[job.bone] = std::move(m);
    if (o.keep_probabilities) {
      Volume pv(job.box.dims(), mri.spacing);
      pv.direction = mri.direction;
      pv.origin = mri.world(job.box.lo.x(), job.box.lo.y(), job.box.lo.z());
      for (std::size_t v = 0; v < pv.size(); ++v) pv.data[v] = r.probability[2 * v];
      probs[job.bone] = {out.label, std::move(pv)};
    }
    progress.advance();
  });
  progress.finish();

  // Merge: a voxel claimed by one bone is that bone's; by several, a conflict.
  Volume labels(mri.dims, mri.spacing, 0.f);
  labels.origin = mri.origin;
  labels.direction = mri.direction;
  labels.kind = VoxelKind::Label;
  std::vector<std::uint8_t> claims(mri.size(), 0);
  std::vector<std::int16_t> owner(mri.size(), -1);
  for (const Job& job : jobs) {
    const auto& m = mask[job.bone];
    std::size_t q = 0;
    for (int k = job.box.lo.z(); k <= job.box.hi.z(); ++k)
      for (int j = job.box.lo.y(); j <= job.box.hi.y(); ++j)
        for (int i = job.box.lo.x(); i <= job.box.hi.x(); ++i, ++q)
          if (m[q]) {
            std::size_t v = mri.index(i, j, k);
            if (claims[v] < 255) ++claims[v];
            owner[v] = static_cast<std::int16_t>(job.bone);
          }
  }
  std::vector<std::size_t> conflicts;
  for (std::size_t v = 0; v < mri.size(); ++v) {
    if (claims[v] == 1) labels.data[v] = static_cast<float>(skeleton.bones[owner[v]].label);
    if (claims[v] > 1) conflicts.push_back(v);
  }
  S.conflict_voxels = conflicts.size();

  // Conflicts: 26-connected regions, each solved again with every bone that claims part of it
  // (and background) as classes; the voxels around it keep their labels as seeds.
  std::vector<int> region(mri.size(), -1);
  int nregions = 0;
  for (std::size_t start : conflicts) {
    if (region[start] >= 0) continue;
    std::vector<std::size_t> members{start}, stack{start};
    region[start] = nregions;
    while (!stack.empty()) {
      std::size_t v = stack.back();
      stack.pop_back();
      int i = static_cast<int>(v % mri.dims.x()), j = static_cast<int>(v / mri.dims.x() % mri.dims.y()),
          k = static_cast<int>(v / (static_cast<std::size_t>(mri.dims.x()) * mri.dims.y()));
      for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            if (!mri.contains(i + di, j + dj, k + dk)) continue;
            std::size_t u = mri.index(i + di, j + dj, k + dk);
            if (claims[u] > 1 && region[u] < 0) {
              region[u] = nregions;
              members.push_back(u);
              stack.push_back(u);
            }
          }
    }
    Box box{Eigen::Vector3i::Constant(1 << 30), Eigen::Vector3i::Constant(-1)};
    for (std::size_t v : members) {
      Eigen::Vector3i p(static_cast<int>(v % mri.dims.x()), static_cast<int>(v / mri.dims.x() % mri.dims.y()),
                        static_cast<int>(v / (static_cast<std::size_t>(mri.dims.x()) * mri.dims.y())));
      box.lo = box.lo.cwiseMin(p);
      box.hi = box.hi.cwiseMax(p);
    }
    box = expand(box, o.conflict_margin_mm, mri);
    // Candidate bones: those claiming any voxel of the region (through their masks).
    std::vector<int> cand;
    for (const Job& job : jobs) {
      bool hit = false;
      for (std::size_t v : members) {
        int i = static_cast<int>(v % mri.dims.x()), j = static_cast<int>(v / mri.dims.x() % mri.dims.y()),
            k = static_cast<int>(v / (static_cast<std::size_t>(mri.dims.x()) * mri.dims.y()));
        if ((Eigen::Vector3i(i, j, k).array() < job.box.lo.array()).any() ||
            (Eigen::Vector3i(i, j, k).array() > job.box.hi.array()).any())
          continue;
        Eigen::Vector3i d = job.box.dims(), q = Eigen::Vector3i(i, j, k) - job.box.lo;
        if (mask[job.bone][q.x() + static_cast<std::size_t>(d.x()) * (q.y() + static_cast<std::size_t>(d.y()) * q.z())]) {
          hit = true;
          break;
        }
      }
      if (hit) cand.push_back(job.bone);
    }
    std::map<int, int> cls;  // bone -> class (1..), background = cand.size() + 1
    for (std::size_t c = 0; c < cand.size(); ++c) cls[cand[c]] = static_cast<int>(c) + 1;
    const int bg = static_cast<int>(cand.size()) + 1;
    WalkerProblem P;
    P.dims = box.dims();
    P.spacing = mri.spacing;
    P.beta = o.beta;
    P.classes = bg;
    std::vector<float> gi;
    std::vector<int> si;
    std::vector<std::size_t> where;
    for (int k = box.lo.z(); k <= box.hi.z(); ++k)
      for (int j = box.lo.y(); j <= box.hi.y(); ++j)
        for (int i = box.lo.x(); i <= box.hi.x(); ++i) {
          std::size_t v = mri.index(i, j, k);
          where.push_back(v);
          gi.push_back(g[v]);
          if (claims[v] > 1) {
            si.push_back(0);
          } else if (claims[v] == 1 && cls.count(owner[v])) {
            si.push_back(cls[owner[v]]);
          } else {
            si.push_back(bg);
          }
        }
    P.intensity = gi.data();
    P.seeds = si.data();
    WalkerResult r = solve_random_walker(P, wo);
    for (std::size_t q = 0; q < where.size(); ++q) {
      if (si[q] != 0) continue;
      const float* p = &r.probability[q * bg];
      int best = static_cast<int>(std::max_element(p, p + bg) - p);
      labels.data[where[q]] = best + 1 == bg ? 0.f : static_cast<float>(skeleton.bones[cand[best]].label);
    }
    ++nregions;
  }
  S.conflict_regions = nregions;

  for (auto& b : S.bones) {
    b.voxels = 0;
    if (b.reused) ++S.reused;
    else if (!b.skipped) ++S.solved;
  }
  for (float x : labels.data)
    if (x > 0) {
      int b = skeleton.bone_with_label(static_cast<int>(x));
      if (b >= 0) ++S.bones[b].voxels;
    }
  if (probabilities)
    for (auto& p : probs)
      if (p.label) probabilities->push_back(std::move(p));
  S.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (summary) *summary = S;
  return labels;
}

nlohmann::json segmentation_record(const SegmentOptions& o, const SegmentSummary& s) {
  nlohmann::json bones = nlohmann::json::array();
  for (const auto& b : s.bones) {
    if (b.skipped) continue;
    bones.push_back({{"name", b.name},
                     {"label", b.label},
                     {"lo", {b.lo.x(), b.lo.y(), b.lo.z()}},
                     {"hi", {b.hi.x(), b.hi.y(), b.hi.z()}},
                     {"seed_hash", std::to_string(b.seed_hash)}});
  }
  return {{"beta", o.beta}, {"margin_mm", o.margin_mm}, {"bones", bones}};
}

void count_bone_voxels(const Volume& labels, const rig::Skeleton& skeleton, SegmentSummary& S) {
  for (auto& b : S.bones) b.voxels = 0;
  if (S.bones.empty())
    for (const auto& b : skeleton.bones) S.bones.push_back({b.name, b.label});
  for (float x : labels.data)
    if (x > 0) {
      const int b = skeleton.bone_with_label(static_cast<int>(x));
      if (b >= 0) ++S.bones[b].voxels;
    }
}

std::vector<std::pair<std::string, double>> bone_dice(const Volume& labels, const Volume& ref,
                                                      const rig::Skeleton& skeleton) {
  std::vector<std::pair<std::string, double>> dice;
  for (const auto& b : skeleton.bones) {
    const float l = static_cast<float>(b.label);
    if (std::find(ref.data.begin(), ref.data.end(), l) == ref.data.end()) continue;
    dice.emplace_back(b.name, mesh::dice(labels, l, ref, l));
  }
  return dice;
}

}  // namespace hand::seg
