// Seed strokes as a person draws them in ITK-SNAP: a few short strokes inside each bone's
// cancellous core on a few slices, and background strokes around it (cortical shell,
// tendons, fat) and in muscle and joint gaps. No seed contradicts the truth: bone strokes
// stay where the truth cancellous label is that bone (with a margin), background strokes
// where no cancellous label is.
#include "seeds.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "raster.h"

namespace hand::phantom {
namespace {

struct SliceBox {
  Eigen::Vector3i lo{1 << 30, 1 << 30, 1 << 30}, hi{-1, -1, -1};
  bool empty() const { return hi.x() < 0; }
};

}  // namespace

Volume make_seeds(const Scene& scene, const PoseImages& img, const std::vector<int>& labels,
                  std::uint64_t seed, SeedStats* stats) {
  const Volume& canc = img.cancellous;
  const Volume& full = img.full;
  const Volume& tissue = img.tissue;
  Volume seeds = canc;
  std::fill(seeds.data.begin(), seeds.data.end(), 0.f);
  seeds.kind = VoxelKind::Label;
  const int nb = static_cast<int>(labels.size());
  const double h = canc.spacing.maxCoeff();
  SeedStats st;

  // Index boxes of every bone's full extent.
  std::vector<SliceBox> box(nb);
  std::vector<int> bone_of_label(*std::max_element(labels.begin(), labels.end()) + 1, -1);
  for (int b = 0; b < nb; ++b) bone_of_label[labels[b]] = b;
  for (int k = 0; k < full.dims.z(); ++k)
    for (int j = 0; j < full.dims.y(); ++j)
      for (int i = 0; i < full.dims.x(); ++i) {
        int l = static_cast<int>(full.at(i, j, k));
        if (l <= 0 || l >= static_cast<int>(bone_of_label.size()) || bone_of_label[l] < 0) continue;
        SliceBox& bx = box[bone_of_label[l]];
        Eigen::Vector3i p(i, j, k);
        bx.lo = bx.lo.cwiseMin(p);
        bx.hi = bx.hi.cwiseMax(p);
      }

  std::uint64_t counter = seed * 1000003ull;
  auto rnd = [&]() { return mix64(++counter); };
  auto put = [&](int i, int j, int k, float label) {
    float& s = seeds.at(i, j, k);
    if (s == 0.f) {
      s = label;
      if (label == 1.f)
        ++st.background_voxels;
      else
        ++st.bone_voxels;
    }
  };
  // A straight stroke through (i, j) on slice k along (di, dj), up to `half` voxels each
  // way, kept while `ok` holds.
  auto stroke = [&](int i, int j, int k, double di, double dj, int half, float label,
                    const std::function<bool(int, int, int)>& ok) {
    int drawn = 0;
    for (int dir : {-1, 1})
      for (int t = (dir < 0 ? 0 : 1); t <= half; ++t) {
        int a = static_cast<int>(std::lround(i + dir * t * di)), b = static_cast<int>(std::lround(j + dir * t * dj));
        if (!canc.contains(a, b, k) || !ok(a, b, k)) break;
        put(a, b, k, label);
        ++drawn;
      }
    return drawn;
  };

  for (int b = 0; b < nb; ++b) {
    if (box[b].empty()) {
      ++st.bones_without_seeds;
      continue;
    }
    const float label = static_cast<float>(labels[b]);
    auto deep_inside = [&](double depth) {
      return [&, depth](int i, int j, int k) {
        return canc.at(i, j, k) == label && scene.bone_cancellous(b, canc.world(i, j, k)) < -depth;
      };
    };
    auto in_cortex = [&](int i, int j, int k) {
      Eigen::Vector3d p = canc.world(i, j, k);
      return full.at(i, j, k) == label && canc.at(i, j, k) == 0.f &&
             scene.bone_outer(b, p) < -0.15 && scene.bone_cancellous(b, p) > 0.15;
    };
    int bone_strokes = 0;
    for (double frac : {0.3, 0.5, 0.7}) {
      int k = box[b].lo.z() + static_cast<int>(std::lround(frac * (box[b].hi.z() - box[b].lo.z())));
      // The bone's deep cancellous voxels on this slice, their centroid and main direction.
      std::vector<Eigen::Vector2d> pts;
      for (double depth : {0.6, 0.3}) {
        auto ok = deep_inside(depth);
        for (int j = box[b].lo.y(); j <= box[b].hi.y(); ++j)
          for (int i = box[b].lo.x(); i <= box[b].hi.x(); ++i)
            if (ok(i, j, k)) pts.emplace_back(i, j);
        if (!pts.empty()) break;
      }
      if (pts.empty()) continue;
      Eigen::Vector2d c = Eigen::Vector2d::Zero();
      for (const auto& q : pts) c += q;
      c /= pts.size();
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      for (const auto& q : pts) cov += (q - c) * (q - c).transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
      Eigen::Vector2d dir = es.eigenvectors().col(1);
      const Eigen::Vector2d* start = &pts[0];
      for (const auto& q : pts)
        if ((q - c).squaredNorm() < (*start - c).squaredNorm()) start = &q;
      auto ok = deep_inside(0.3);
      if (stroke(static_cast<int>((*start)[0]), static_cast<int>((*start)[1]), k, dir[0], dir[1],
                 std::max(2, static_cast<int>(4.0 * 0.5 / h)), label, ok) > 0)
        ++bone_strokes;

      // Background around the bone on the same slice: two cortical strokes and two in the
      // tendons or fat next to it, as a person outlines a bone's neighbourhood.
      std::vector<Eigen::Vector2i> cortex, around;
      int pad = static_cast<int>(std::ceil(3.0 / h));
      for (int j = box[b].lo.y() - pad; j <= box[b].hi.y() + pad; ++j)
        for (int i = box[b].lo.x() - pad; i <= box[b].hi.x() + pad; ++i) {
          if (!canc.contains(i, j, k)) continue;
          if (in_cortex(i, j, k)) cortex.emplace_back(i, j);
          int t = static_cast<int>(tissue.at(i, j, k));
          if ((t == kTendon || t == kFat || t == kCartilage) && canc.at(i, j, k) == 0.f &&
              full.at(i, j, k) == 0.f)
            around.emplace_back(i, j);
        }
      for (int n = 0; n < 2 && !cortex.empty(); ++n) {
        const auto& q = cortex[rnd() % cortex.size()];
        stroke(q.x(), q.y(), k, dir[0], dir[1], 1, 1.f, in_cortex);
      }
      for (int n = 0; n < 2 && !around.empty(); ++n) {
        const auto& q = around[rnd() % around.size()];
        int t0 = static_cast<int>(tissue.at(q.x(), q.y(), k));
        stroke(q.x(), q.y(), k, dir[0], dir[1], 2, 1.f, [&](int i, int j, int kk) {
          return static_cast<int>(tissue.at(i, j, kk)) == t0 && canc.at(i, j, kk) == 0.f &&
                 full.at(i, j, kk) == 0.f;
        });
      }
    }
    if (bone_strokes == 0) ++st.bones_without_seeds;
    st.bone_strokes += bone_strokes;
  }

  // Bulk background strokes: fat, muscle, joint gaps (cartilage), tendons, skin.
  struct Quota {
    Tissue t;
    int strokes;
  };
  const Quota quotas[] = {{kFat, 40}, {kMuscle, 25}, {kCartilage, 30}, {kTendon, 30}, {kSkin, 10}};
  for (const auto& q : quotas) {
    std::vector<std::size_t> cand;
    for (std::size_t v = 0; v < tissue.size(); ++v)
      if (static_cast<int>(tissue.data[v]) == q.t && canc.data[v] == 0.f && full.data[v] == 0.f)
        cand.push_back(v);
    for (int n = 0; n < q.strokes && !cand.empty(); ++n) {
      std::size_t v = cand[rnd() % cand.size()];
      int i = static_cast<int>(v % tissue.dims.x());
      int j = static_cast<int>((v / tissue.dims.x()) % tissue.dims.y());
      int k = static_cast<int>(v / (static_cast<std::size_t>(tissue.dims.x()) * tissue.dims.y()));
      bool along_i = rnd() & 1;
      stroke(i, j, k, along_i ? 1 : 0, along_i ? 0 : 1, 3, 1.f, [&](int a, int b, int c) {
        return static_cast<int>(tissue.at(a, b, c)) == q.t && canc.at(a, b, c) == 0.f &&
               full.at(a, b, c) == 0.f;
      });
      ++st.background_strokes;
    }
  }
  st.fraction = static_cast<double>(st.bone_voxels + st.background_voxels) / std::max<std::size_t>(1, seeds.size());
  if (stats) *stats = st;
  return seeds;
}

}  // namespace hand::phantom
