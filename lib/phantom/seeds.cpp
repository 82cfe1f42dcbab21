// Seed strokes as a person draws them in ITK-SNAP: a stroke along each bone's cancellous
// core on each of three slices, and background strokes around it (cortical shell,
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
  // Slices are taken across the axis along which a bone is thinnest, so that it shows long
  // in them, as a person picks the view to stroke a bone in. In-plane coordinates (a, b) and
  // slice s map to voxel indices through the axis permutation.
  struct Plane {
    int ax, u, w;
    Eigen::Vector3i voxel(int a, int b, int s) const {
      Eigen::Vector3i p;
      p[u] = a;
      p[w] = b;
      p[ax] = s;
      return p;
    }
  };
  using Ok = std::function<bool(const Eigen::Vector3i&)>;
  // A straight stroke through (a, b) on slice s along (da, db), up to `half` voxels each
  // way, kept while `ok` holds.
  auto stroke = [&](const Plane& pl, int a, int b, int s, double da, double db, int half, float label,
                    const Ok& ok) {
    int drawn = 0;
    for (int dir : {-1, 1})
      for (int t = (dir < 0 ? 0 : 1); t <= half; ++t) {
        Eigen::Vector3i p = pl.voxel(static_cast<int>(std::lround(a + dir * t * da)),
                                     static_cast<int>(std::lround(b + dir * t * db)), s);
        if (!canc.contains(p.x(), p.y(), p.z()) || !ok(p)) break;
        put(p.x(), p.y(), p.z(), label);
        ++drawn;
      }
    return drawn;
  };

  for (int bi = 0; bi < nb; ++bi) {
    const SliceBox& bx = box[bi];
    if (bx.empty()) {
      ++st.bones_without_seeds;
      continue;
    }
    const float label = static_cast<float>(labels[bi]);
    Eigen::Vector3i ext = bx.hi - bx.lo;
    Plane pl;
    ext.minCoeff(&pl.ax);
    pl.u = (pl.ax + 1) % 3;
    pl.w = (pl.ax + 2) % 3;
    auto deep_inside = [&](double depth) -> Ok {
      return [&, depth](const Eigen::Vector3i& p) {
        return canc.at(p.x(), p.y(), p.z()) == label &&
               scene.bone_cancellous(bi, canc.world(p.x(), p.y(), p.z())) < -depth;
      };
    };
    const Ok in_cortex = [&](const Eigen::Vector3i& q) {
      Eigen::Vector3d p = canc.world(q.x(), q.y(), q.z());
      return full.at(q.x(), q.y(), q.z()) == label && canc.at(q.x(), q.y(), q.z()) == 0.f &&
             scene.bone_outer(bi, p) < -0.15 && scene.bone_cancellous(bi, p) > 0.15;
    };
    int bone_strokes = 0;
    for (double frac : {0.3, 0.5, 0.7}) {
      int s = bx.lo[pl.ax] + static_cast<int>(std::lround(frac * (bx.hi[pl.ax] - bx.lo[pl.ax])));
      // The bone's deep cancellous voxels on this slice, their centroid and main direction.
      std::vector<Eigen::Vector2d> pts;
      for (double depth : {0.6, 0.3}) {
        Ok ok = deep_inside(depth);
        for (int b = bx.lo[pl.w]; b <= bx.hi[pl.w]; ++b)
          for (int a = bx.lo[pl.u]; a <= bx.hi[pl.u]; ++a)
            if (ok(pl.voxel(a, b, s))) pts.emplace_back(a, b);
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
      // Along the bone, as a person strokes it: over about 90% of its length on this slice, in
      // two pieces (a bowed or flexed bone leaves a single straight stroke early).
      double lo = 1e9, hi = -1e9;
      for (const auto& q : pts) {
        double t = (q - c).dot(dir);
        lo = std::min(lo, t);
        hi = std::max(hi, t);
      }
      for (double at : {0.275, 0.725}) {
        const Eigen::Vector2d aim = c + (lo + at * (hi - lo)) * dir;
        const Eigen::Vector2d* start = &pts[0];
        for (const auto& q : pts)
          if ((q - aim).squaredNorm() < (*start - aim).squaredNorm()) start = &q;
        if (stroke(pl, static_cast<int>((*start)[0]), static_cast<int>((*start)[1]), s, dir[0], dir[1],
                   std::max(2, static_cast<int>(0.225 * (hi - lo))), label, deep_inside(0.3)) > 0)
          ++bone_strokes;
      }

      // Background around the bone on the same slice: two cortical strokes and two in the
      // tendons or fat next to it, as a person outlines a bone's neighbourhood.
      std::vector<Eigen::Vector2i> cortex, around;
      int pad = static_cast<int>(std::ceil(3.0 / h));
      for (int b = bx.lo[pl.w] - pad; b <= bx.hi[pl.w] + pad; ++b)
        for (int a = bx.lo[pl.u] - pad; a <= bx.hi[pl.u] + pad; ++a) {
          Eigen::Vector3i p = pl.voxel(a, b, s);
          if (!canc.contains(p.x(), p.y(), p.z())) continue;
          if (in_cortex(p)) cortex.emplace_back(a, b);
          int t = static_cast<int>(tissue.at(p.x(), p.y(), p.z()));
          if ((t == kTendon || t == kFat || t == kCartilage) && canc.at(p.x(), p.y(), p.z()) == 0.f &&
              full.at(p.x(), p.y(), p.z()) == 0.f)
            around.emplace_back(a, b);
        }
      for (int n = 0; n < 2 && !cortex.empty(); ++n) {
        const auto& q = cortex[rnd() % cortex.size()];
        stroke(pl, q.x(), q.y(), s, dir[0], dir[1], 1, 1.f, in_cortex);
      }
      for (int n = 0; n < 2 && !around.empty(); ++n) {
        const auto& q = around[rnd() % around.size()];
        Eigen::Vector3i p0 = pl.voxel(q.x(), q.y(), s);
        int t0 = static_cast<int>(tissue.at(p0.x(), p0.y(), p0.z()));
        stroke(pl, q.x(), q.y(), s, dir[0], dir[1], 2, 1.f, [&](const Eigen::Vector3i& p) {
          return static_cast<int>(tissue.at(p.x(), p.y(), p.z())) == t0 && canc.at(p.x(), p.y(), p.z()) == 0.f &&
                 full.at(p.x(), p.y(), p.z()) == 0.f;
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
      const Plane xy{2, 0, 1};
      stroke(xy, i, j, k, along_i ? 1 : 0, along_i ? 0 : 1, 3, 1.f, [&](const Eigen::Vector3i& p) {
        return static_cast<int>(tissue.at(p.x(), p.y(), p.z())) == q.t && canc.at(p.x(), p.y(), p.z()) == 0.f &&
               full.at(p.x(), p.y(), p.z()) == 0.f;
      });
      ++st.background_strokes;
    }
  }
  st.fraction = static_cast<double>(st.bone_voxels + st.background_voxels) / std::max<std::size_t>(1, seeds.size());
  if (stats) *stats = st;
  return seeds;
}

}  // namespace hand::phantom
