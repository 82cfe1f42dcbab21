#include "hand/mesh/mesh_stats.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <numeric>
#include <unordered_map>
#include <vector>

namespace hand::mesh {
namespace {

struct UnionFind {
  std::vector<int> p;
  explicit UnionFind(int n) : p(n) { std::iota(p.begin(), p.end(), 0); }
  int find(int x) {
    while (p[x] != x) x = p[x] = p[p[x]];
    return x;
  }
  void join(int a, int b) { p[find(a)] = find(b); }
};

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

}  // namespace

MeshStats mesh_stats(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  MeshStats s;
  s.vertices = static_cast<int>(V.rows());
  s.faces = static_cast<int>(F.rows());
  if (s.vertices == 0) return s;

  // Edge -> (count, sum of directions): +1 when traversed a->b with a<b, -1 otherwise.
  struct EdgeUse {
    int count = 0, direction = 0;
  };
  std::unordered_map<std::uint64_t, EdgeUse> edges;
  edges.reserve(F.rows() * 2);
  std::vector<char> used(V.rows(), 0);
  UnionFind components(s.vertices);
  double edge_sum = 0;
  s.min_edge = std::numeric_limits<double>::infinity();
  for (int f = 0; f < F.rows(); ++f) {
    Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    Eigen::Vector3d n = (b - a).cross(c - a);
    double scale = std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (n.norm() <= 1e-12 * scale || scale == 0) ++s.degenerate_faces;
    s.area += 0.5 * n.norm();
    s.volume += a.dot(b.cross(c)) / 6.0;
    for (int k = 0; k < 3; ++k) {
      int u = F(f, k), w = F(f, (k + 1) % 3);
      used[u] = 1;
      components.join(u, w);
      EdgeUse& e = edges[edge_key(u, w)];
      ++e.count;
      e.direction += u < w ? 1 : -1;
      double len = (V.row(u) - V.row(w)).norm();
      edge_sum += len;
      s.min_edge = std::min(s.min_edge, len);
      s.max_edge = std::max(s.max_edge, len);
    }
  }
  s.edges = static_cast<int>(edges.size());
  s.mean_edge = F.rows() ? edge_sum / (3.0 * F.rows()) : 0;
  if (!F.rows()) s.min_edge = 0;
  for (const auto& [key, e] : edges) {
    if (e.count == 1) ++s.boundary_edges;
    if (e.count > 2) ++s.nonmanifold_edges;
    if (e.count == 2 && e.direction != 0) ++s.misoriented_edges;
  }

  // Non-manifold vertices: the faces around a vertex, joined through the edges they share
  // at that vertex, must form one fan.
  std::vector<std::vector<int>> vertex_faces(V.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) vertex_faces[F(f, k)].push_back(f);
  for (int v = 0; v < V.rows(); ++v) {
    const auto& fs = vertex_faces[v];
    if (fs.size() < 2) continue;
    UnionFind fan(static_cast<int>(fs.size()));
    std::unordered_map<int, int> other_to_face;  // the other end of an edge at v -> face slot
    for (int i = 0; i < static_cast<int>(fs.size()); ++i)
      for (int k = 0; k < 3; ++k) {
        int o = F(fs[i], k);
        if (o == v) continue;
        auto [it, inserted] = other_to_face.emplace(o, i);
        if (!inserted) fan.join(i, it->second);
      }
    int roots = 0;
    for (int i = 0; i < static_cast<int>(fs.size()); ++i) roots += fan.find(i) == i;
    if (roots > 1) ++s.nonmanifold_vertices;
  }

  bool first = true;
  std::vector<char> root_seen(V.rows(), 0);
  int referenced = 0;
  for (int v = 0; v < V.rows(); ++v) {
    if (!used[v]) {
      ++s.unreferenced_vertices;
      continue;
    }
    ++referenced;
    Eigen::Vector3d p = V.row(v);
    s.lo = first ? p : Eigen::Vector3d(s.lo.cwiseMin(p));
    s.hi = first ? p : Eigen::Vector3d(s.hi.cwiseMax(p));
    first = false;
    int r = components.find(v);
    if (!root_seen[r]) {
      root_seen[r] = 1;
      ++s.components;
    }
  }
  s.euler = referenced - s.edges + s.faces;
  s.closed = s.faces > 0 && s.boundary_edges == 0;
  s.manifold = s.nonmanifold_edges == 0 && s.nonmanifold_vertices == 0;
  s.oriented = s.manifold && s.misoriented_edges == 0;
  return s;
}

}  // namespace hand::mesh
