// Signed distance grids of triangle meshes on a CGAL AABB tree (CGAL lives in lib/mesh only).
#include "hand/mesh/signed_distance.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <unordered_map>
#include <vector>

#include "hand/core/error.h"
#include "hand/mesh/mesh_stats.h"
#include "triangle_tree.h"

namespace hand::mesh {
namespace {

using detail::Point;
using detail::Tree;

std::uint64_t edge_key(int a, int b) {
  return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint32_t>(std::max(a, b));
}

// Angle-weighted pseudo-normals of faces, edges and vertices (unnormalised where only the
// sign of a dot product is needed).
struct PseudoNormals {
  std::vector<Eigen::Vector3d> face, vertex;
  std::unordered_map<std::uint64_t, Eigen::Vector3d> edge;
  /// Faces with a vertex on a boundary or non-manifold edge: their pseudo-normals can lie.
  std::vector<char> unreliable;

  PseudoNormals(const TriMesh& m, const std::vector<int>& faces) : vertex(m.V.rows(), Eigen::Vector3d::Zero()) {
    face.reserve(faces.size());
    for (int f : faces) {
      const int v[3] = {m.F(f, 0), m.F(f, 1), m.F(f, 2)};
      const Eigen::Vector3d p[3] = {m.V.row(v[0]), m.V.row(v[1]), m.V.row(v[2])};
      const Eigen::Vector3d n = (p[1] - p[0]).cross(p[2] - p[0]).normalized();
      face.push_back(n);
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d e1 = (p[(k + 1) % 3] - p[k]).normalized(), e2 = (p[(k + 2) % 3] - p[k]).normalized();
        vertex[v[k]] += std::acos(std::clamp(e1.dot(e2), -1.0, 1.0)) * n;
        // (Eigen vectors are not zeroed by default construction.)
        edge.try_emplace(edge_key(v[k], v[(k + 1) % 3]), Eigen::Vector3d::Zero()).first->second += n;
      }
    }
    std::unordered_map<std::uint64_t, int> uses;
    for (Eigen::Index f = 0; f < m.F.rows(); ++f)
      for (int k = 0; k < 3; ++k) ++uses[edge_key(m.F(f, k), m.F(f, (k + 1) % 3))];
    std::vector<char> bad_vertex(m.V.rows(), 0);
    for (const auto& [key, n] : uses)
      if (n != 2) bad_vertex[key >> 32] = bad_vertex[key & 0xffffffffu] = 1;
    unreliable.reserve(faces.size());
    for (int f : faces)
      unreliable.push_back(bad_vertex[m.F(f, 0)] || bad_vertex[m.F(f, 1)] || bad_vertex[m.F(f, 2)]);
  }
};

// The side of p against the closest point c on the non-degenerate face `t` (index into the
// tree's triangles): the pseudo-normal of the feature that c lies on.
double side(const TriMesh& m, int f, int t, const PseudoNormals& pn, const Eigen::Vector3d& p,
            const Eigen::Vector3d& c) {
  const int v[3] = {m.F(f, 0), m.F(f, 1), m.F(f, 2)};
  const Eigen::Vector3d a = m.V.row(v[0]), b = m.V.row(v[1]), d = m.V.row(v[2]);
  // Barycentric coordinates of c.
  const Eigen::Vector3d e0 = b - a, e1 = d - a, q = c - a;
  const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1), d20 = q.dot(e0), d21 = q.dot(e1);
  const double den = d00 * d11 - d01 * d01;
  const double l1 = (d11 * d20 - d01 * d21) / den, l2 = (d00 * d21 - d01 * d20) / den;
  const double l[3] = {1 - l1 - l2, l1, l2};
  const double eps = 1e-7;
  int zero = 0, nonzero[3], nz = 0;
  for (int k = 0; k < 3; ++k) {
    if (l[k] < eps)
      ++zero;
    else
      nonzero[nz++] = k;
  }
  Eigen::Vector3d n = pn.face[t];
  if (zero == 2) {
    n = pn.vertex[v[nonzero[0]]];
  } else if (zero == 1) {
    auto it = pn.edge.find(edge_key(v[nonzero[0]], v[nonzero[1]]));
    if (it != pn.edge.end()) n = it->second;
  }
  return (p - c).dot(n) < 0 ? -1.0 : 1.0;
}

}  // namespace

SignedDistanceSummary signed_distance_grid(const TriMesh& m, Volume& grid, const std::string& what,
                                           double max_closing_mm) {
  if (m.F.rows() == 0) throw Error(what, "the mesh has no faces");
  if (grid.empty()) throw Error(what, "signed distance grid has no voxels");
  detail::TriangleTree tt;
  detail::build_triangle_tree(m.V, m.F, what, tt);
  const Tree& tree = tt.tree;
  const MeshStats st = mesh_stats(m.V, m.F);
  SignedDistanceSummary sum;
  sum.boundary_edges = st.boundary_edges;
  sum.nonmanifold_edges = st.nonmanifold_edges;
  sum.misoriented_edges = st.misoriented_edges;
  sum.watertight = st.closed && st.manifold && st.oriented;

  const PseudoNormals pn(m, tt.face_of);
  const double orientation = st.volume < 0 ? -1.0 : 1.0;

  const std::size_t n = grid.size();
  grid.data.assign(n, 0.f);
  // Per voxel the pseudo-normal's side (+1 out, -1 in, 0 where it can lie; as oriented).
  std::vector<std::int8_t> pn_side(n, 0);
  tbb::parallel_for(tbb::blocked_range<int>(0, grid.dims.z()), [&](const tbb::blocked_range<int>& r) {
    for (int k = r.begin(); k < r.end(); ++k)
      for (int j = 0; j < grid.dims.y(); ++j) {
        // The previous voxel's answer is a close hint: the search prunes most of the tree.
        Tree::Point_and_primitive_id hint = tree.any_reference_point_and_id();
        for (int i = 0; i < grid.dims.x(); ++i) {
          const Eigen::Vector3d p = grid.world(i, j, k);
          const auto hit = tree.closest_point_and_primitive(Point(p.x(), p.y(), p.z()), hint);
          hint = hit;
          const Eigen::Vector3d c(hit.first.x(), hit.first.y(), hit.first.z());
          double d = (p - c).norm();
          const int t = tt.index(hit.second);
          const double sd = side(m, tt.face_of[t], t, pn, p, c);
          if (sum.watertight)
            d *= orientation * sd;
          else if (!pn.unreliable[t])
            pn_side[grid.index(i, j, k)] = static_cast<std::int8_t>(sd);
          grid.data[grid.index(i, j, k)] = static_cast<float>(d);
        }
      }
  });

  auto on_border = [&](int i, int j, int k) {
    return i == 0 || j == 0 || k == 0 || i == grid.dims.x() - 1 || j == grid.dims.y() - 1 || k == grid.dims.z() - 1;
  };
  const double h = grid.spacing.maxCoeff();
  if (sum.watertight) {
    for (int k = 0; k < grid.dims.z(); ++k)
      for (int j = 0; j < grid.dims.y(); ++j)
        for (int i = 0; i < grid.dims.x(); ++i) {
          const float d = grid.at(i, j, k);
          if (d < 0) ++sum.inside;
          if (on_border(i, j, k) && d < 0.5 * h)
            throw Error(what, "the mesh reaches the border of its signed distance grid");
        }
    if (sum.inside == 0) throw Error(what, "the mesh encloses no grid point (too small or flat)");
    return sum;
  }

  // Not watertight: flood the outside from the border through voxels farther than tau from
  // the surface; a gap narrower than 2 tau does not let it in.
  const int nx = grid.dims.x(), ny = grid.dims.y(), nz = grid.dims.z();
  const int step[6] = {1, -1, nx, -nx, nx * ny, -nx * ny};
  auto neighbours = [&](std::size_t v, auto&& visit) {
    const int i = static_cast<int>(v % nx), j = static_cast<int>((v / nx) % ny), k = static_cast<int>(v / (static_cast<std::size_t>(nx) * ny));
    const bool ok[6] = {i + 1 < nx, i > 0, j + 1 < ny, j > 0, k + 1 < nz, k > 0};
    for (int s = 0; s < 6; ++s)
      if (ok[s]) visit(static_cast<std::size_t>(static_cast<std::int64_t>(v) + step[s]));
  };
  // 0 unknown, 1 outside, 2 inside.
  std::vector<std::uint8_t> cls;
  for (double tau = 0.6 * h;; tau *= 1.4) {
    if (tau > max_closing_mm)
      throw Error(what, "the mesh is not closed (" + std::to_string(st.boundary_edges) +
                            " boundary edges) and encloses nothing even with its gaps up to " +
                            std::to_string(2 * max_closing_mm) + " mm closed");
    cls.assign(n, 0);
    std::deque<std::size_t> queue;
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const std::size_t v = grid.index(i, j, k);
          if (on_border(i, j, k)) {
            if (grid.data[v] <= tau) throw Error(what, "the mesh reaches the border of its signed distance grid");
            cls[v] = 1;
            queue.push_back(v);
          }
        }
    while (!queue.empty()) {
      const std::size_t v = queue.front();
      queue.pop_front();
      neighbours(v, [&](std::size_t w) {
        if (cls[w] == 0 && grid.data[w] > tau) {
          cls[w] = 1;
          queue.push_back(w);
        }
      });
    }
    std::size_t inside = 0;
    for (std::size_t v = 0; v < n; ++v)
      if (cls[v] == 0 && grid.data[v] > tau) cls[v] = 2, ++inside;
    if (inside == 0) continue;
    sum.closing_mm = 2 * tau;
    // Voxels within tau of the surface: the pseudo-normal's side where it holds (oriented by
    // the majority of the classified voxels), else the side of the nearest classified voxel.
    std::size_t agree = 0, disagree = 0;
    for (std::size_t v = 0; v < n; ++v)
      if (cls[v] != 0 && pn_side[v] != 0) ((pn_side[v] < 0) == (cls[v] == 2) ? agree : disagree)++;
    const int flip = agree >= disagree ? 1 : -1;
    for (std::size_t v = 0; v < n; ++v)
      if (cls[v] == 0 && pn_side[v] != 0) cls[v] = flip * pn_side[v] < 0 ? 2 : 1;
    for (std::size_t v = 0; v < n; ++v)
      if (cls[v] != 0) queue.push_back(v);
    while (!queue.empty()) {
      const std::size_t v = queue.front();
      queue.pop_front();
      neighbours(v, [&](std::size_t w) {
        if (cls[w] == 0) {
          cls[w] = cls[v];
          queue.push_back(w);
        }
      });
    }
    break;
  }
  for (std::size_t v = 0; v < n; ++v)
    if (cls[v] == 2) {
      grid.data[v] = -grid.data[v];
      ++sum.inside;
    }
  return sum;
}

}  // namespace hand::mesh
