#include "hand/tet/tet_stats.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <vector>

namespace hand::tet {

double signed_volume(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                     const Eigen::Vector3d& d) {
  return (b - a).dot((c - a).cross(d - a)) / 6.0;
}

double radius_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& d) {
  double vol = std::abs(signed_volume(a, b, c, d));
  auto tri = [](const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& r) {
    return 0.5 * (q - p).cross(r - p).norm();
  };
  double area = tri(a, b, c) + tri(a, b, d) + tri(a, c, d) + tri(b, c, d);
  if (vol <= 0 || area <= 0) return 0;
  double r_in = 3 * vol / area;
  // Circumradius from the products of opposite edge lengths (a triangle's "sides").
  double p = (a - b).norm() * (c - d).norm(), q = (a - c).norm() * (b - d).norm(),
         r = (a - d).norm() * (b - c).norm();
  double h = (p + q + r) * (p + q - r) * (p - q + r) * (-p + q + r);
  if (h <= 0) return 0;
  double r_circ = std::sqrt(h) / (24 * vol);
  return std::clamp(3 * r_in / r_circ, 0.0, 1.0);
}

double min_dihedral_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                          const Eigen::Vector3d& d) {
  const Eigen::Vector3d p[4] = {a, b, c, d};
  // The angle at edge (i, j) between the faces (i, j, k) and (i, j, l).
  static const int kEdges[6][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}, {1, 2, 0, 3}, {1, 3, 0, 2}, {2, 3, 0, 1}};
  double best = 180;
  for (const auto& e : kEdges) {
    const Eigen::Vector3d u = (p[e[1]] - p[e[0]]).normalized();
    Eigen::Vector3d x = p[e[2]] - p[e[0]], y = p[e[3]] - p[e[0]];
    x -= x.dot(u) * u;
    y -= y.dot(u) * u;
    const double nx = x.norm(), ny = y.norm();
    if (!(nx > 0 && ny > 0)) return 0;
    best = std::min(best, std::acos(std::clamp(x.dot(y) / (nx * ny), -1.0, 1.0)) * 180.0 / M_PI);
  }
  return best;
}

double radius_edge_ratio(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                         const Eigen::Vector3d& d) {
  const double vol = std::abs(signed_volume(a, b, c, d));
  const double p = (a - b).norm() * (c - d).norm(), q = (a - c).norm() * (b - d).norm(),
               r = (a - d).norm() * (b - c).norm();
  const double h = (p + q + r) * (p + q - r) * (p - q + r) * (-p + q + r);
  const double shortest = std::min({(a - b).norm(), (a - c).norm(), (a - d).norm(), (b - c).norm(),
                                    (b - d).norm(), (c - d).norm()});
  if (!(vol > 0) || !(h > 0) || !(shortest > 0)) return std::numeric_limits<double>::infinity();
  return std::sqrt(h) / (24 * vol) / shortest;
}

TetStats tet_stats(const Eigen::MatrixXd& V, const Eigen::MatrixXi& T) {
  TetStats s;
  s.vertices = static_cast<int>(V.rows());
  s.tets = static_cast<int>(T.rows());
  std::vector<char> used(V.rows(), 0);
  std::map<std::array<int, 3>, int> faces;
  double quality_sum = 0;
  s.min_radius_ratio = 1;
  s.min_dihedral_deg = 180;
  s.min_volume = std::numeric_limits<double>::infinity();
  s.max_volume = -s.min_volume;
  for (int t = 0; t < T.rows(); ++t) {
    Eigen::Vector3d p[4];
    double longest = 0;
    for (int k = 0; k < 4; ++k) {
      used[T(t, k)] = 1;
      p[k] = V.row(T(t, k));
    }
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) longest = std::max(longest, (p[i] - p[j]).norm());
    double vol = signed_volume(p[0], p[1], p[2], p[3]);
    s.volume += vol;
    s.min_volume = std::min(s.min_volume, vol);
    s.max_volume = std::max(s.max_volume, vol);
    if (vol < 0) ++s.inverted;
    if (std::abs(vol) <= 1e-9 * longest * longest * longest) ++s.degenerate;
    double q = radius_ratio(p[0], p[1], p[2], p[3]);
    const double dihedral = min_dihedral_angle(p[0], p[1], p[2], p[3]);
    s.min_dihedral_deg = std::min(s.min_dihedral_deg, dihedral);
    s.dihedral_below_5deg += dihedral < 5;
    s.dihedral_below_10deg += dihedral < 10;
    s.max_radius_edge = std::max(s.max_radius_edge, radius_edge_ratio(p[0], p[1], p[2], p[3]));
    quality_sum += q;
    if (q < s.min_radius_ratio || s.worst_tet < 0) {
      s.min_radius_ratio = q;
      s.worst_tet = t;
    }
    static const int kFaces[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
    for (const auto& f : kFaces) {
      std::array<int, 3> key = {T(t, f[0]), T(t, f[1]), T(t, f[2])};
      std::sort(key.begin(), key.end());
      ++faces[key];
    }
  }
  for (const auto& [key, n] : faces) {
    if (n == 1) ++s.boundary_faces;
    if (n > 2) ++s.nonmanifold_faces;
  }
  bool first = true;
  for (int v = 0; v < V.rows(); ++v) {
    if (!used[v]) {
      ++s.unreferenced_vertices;
      continue;
    }
    Eigen::Vector3d x = V.row(v);
    s.lo = first ? x : Eigen::Vector3d(s.lo.cwiseMin(x));
    s.hi = first ? x : Eigen::Vector3d(s.hi.cwiseMax(x));
    first = false;
  }
  if (s.tets == 0) s.min_volume = s.max_volume = s.min_radius_ratio = s.min_dihedral_deg = 0;
  s.mean_radius_ratio = s.tets ? quality_sum / s.tets : 0;
  return s;
}

}  // namespace hand::tet
