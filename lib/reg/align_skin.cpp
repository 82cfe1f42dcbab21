// The optical skin fitted to the MRI's skin surface (rigid ICP onto the thresholded scan).
#include "hand/reg/align_skin.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <deque>
#include <vector>

#include "hand/core/error.h"
#include "hand/mesh/surface_distance.h"
#include "hand/reg/icp.h"
#include "hand/seg/label_surface.h"

namespace hand::reg {
namespace {

// Otsu's threshold of the finite voxels (256 bins).
double otsu(const Volume& v) {
  float lo = INFINITY, hi = -INFINITY;
  for (float x : v.data)
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(hi > lo)) return lo;
  std::vector<double> h(256, 0);
  for (float x : v.data)
    if (std::isfinite(x)) h[std::min(255, static_cast<int>((x - lo) / (hi - lo) * 256))] += 1;
  double total = 0, sum = 0;
  for (int i = 0; i < 256; ++i) total += h[i], sum += i * h[i];
  double w0 = 0, s0 = 0, best = -1;
  int at = 0;
  for (int i = 0; i < 255; ++i) {
    w0 += h[i];
    s0 += i * h[i];
    if (w0 == 0 || w0 == total) continue;
    const double m0 = s0 / w0, m1 = (sum - s0) / (total - w0), between = w0 * (total - w0) * (m0 - m1) * (m0 - m1);
    if (between > best) best = between, at = i;
  }
  return lo + (at + 1) * (hi - lo) / 256.0;
}

// 1 inside the hand: not background reachable from the border through voxels below t.
Volume hand_mask(const Volume& v, double t) {
  Volume m = v;
  m.kind = VoxelKind::Label;
  std::fill(m.data.begin(), m.data.end(), 1.f);
  const Eigen::Vector3i d = v.dims;
  std::deque<std::size_t> queue;
  auto visit = [&](int i, int j, int k) {
    const std::size_t n = v.index(i, j, k);
    if (m.data[n] == 0.f || !(v.data[n] < t)) return;  // NaN counts as tissue
    m.data[n] = 0.f;
    queue.push_back(n);
  };
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i)
        if (i == 0 || j == 0 || k == 0 || i == d.x() - 1 || j == d.y() - 1 || k == d.z() - 1) visit(i, j, k);
  while (!queue.empty()) {
    const std::size_t n = queue.front();
    queue.pop_front();
    const int i = static_cast<int>(n % d.x()), j = static_cast<int>((n / d.x()) % d.y()),
              k = static_cast<int>(n / (static_cast<std::size_t>(d.x()) * d.y()));
    if (i > 0) visit(i - 1, j, k);
    if (i + 1 < d.x()) visit(i + 1, j, k);
    if (j > 0) visit(i, j - 1, k);
    if (j + 1 < d.y()) visit(i, j + 1, k);
    if (k > 0) visit(i, j, k - 1);
    if (k + 1 < d.z()) visit(i, j, k + 1);
  }
  return m;
}

}  // namespace

Eigen::Isometry3d align_skin(const TriMesh& skin, const Volume& mri, const SkinAlignOptions& o,
                             const std::string& what, SkinAlignSummary* summary) {
  SkinAlignSummary s;
  s.threshold = otsu(mri);
  const Volume mask = hand_mask(mri, s.threshold);
  seg::LabelSurfaceOptions lo;
  lo.facet_size_mm = o.facet_mm;
  lo.approximation_mm = 0.1 * o.facet_mm;
  lo.check_self_intersections = false;
  const TriMesh scan = seg::label_surface(mask, 1, lo);
  if (scan.F.rows() == 0) throw Error(what, "no skin surface in the scan (nothing above its Otsu threshold)");
  s.scan_skin_faces = static_cast<int>(scan.F.rows());
  const IcpTarget target(scan.V, scan.F);
  IcpOptions io;
  io.max_distance_mm = o.max_distance_mm;
  io.trim_fraction = o.trim_fraction;
  io.coarse_points = 2000;
  IcpSummary after;
  const Eigen::Isometry3d T = icp(skin.V, target, Eigen::Isometry3d::Identity(), io, &after);
  if (after.status == IcpStatus::TooFewPairs)
    throw Error(what, "does not overlap the scan's skin surface (no pairs within " +
                          std::to_string(o.max_distance_mm) + " mm): not in the MRI's frame?");
  Eigen::VectorXd d0, d1;
  mesh::point_mesh_distances(scan.V, scan.F, skin.V, d0);
  const Eigen::MatrixXd moved = (skin.V * T.linear().transpose()).rowwise() + T.translation().transpose();
  mesh::point_mesh_distances(scan.V, scan.F, moved, d1);
  s.mean_before_mm = d0.mean();
  s.mean_after_mm = d1.mean();
  s.icp_rms_mm = after.rms_mm;
  s.rotation_deg = Eigen::AngleAxisd(T.linear()).angle() * 180 / M_PI;
  s.translation_mm = T.translation().norm();
  s.iterations = after.iterations;
  s.status = status_name(after.status);
  if (summary) *summary = s;
  return T;
}

}  // namespace hand::reg
