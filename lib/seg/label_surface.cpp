// Label map -> one surface per label: implicit function on a cropped grid, CGAL surface
// meshing (through hand::mesh, so no CGAL header here), smoothing and checks.
#include "hand/seg/label_surface.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "hand/core/distance_transform.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/mesh_stats.h"
#include "hand/mesh/smooth.h"

namespace hand::seg {
namespace {

struct Box {
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max());
  Eigen::Vector3i hi = Eigen::Vector3i::Constant(std::numeric_limits<int>::min());
  std::size_t voxels = 0;
  void add(int i, int j, int k) {
    lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
    hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
    ++voxels;
  }
};

// A scalar field on the cropped grid: x fastest; voxel (0,0,0) of the crop is voxel `lo` of
// the label map.
struct Grid {
  Eigen::Vector3i n = Eigen::Vector3i::Zero();
  Eigen::Vector3i lo = Eigen::Vector3i::Zero();
  std::vector<float> v;
  std::size_t at(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(n.x()) * (static_cast<std::size_t>(j) +
                                              static_cast<std::size_t>(n.y()) * k);
  }
  std::size_t size() const { return static_cast<std::size_t>(n.x()) * n.y() * n.z(); }
};

void check_options(const LabelSurfaceOptions& o) {
  auto bad = [](const std::string& what) { throw Error("label_surface: " + what); };
  if (!std::isfinite(o.sigma_mm)) bad("sigma_mm must be finite (< 0: one voxel)");
  if (!(o.padding_mm >= 0) || !std::isfinite(o.padding_mm)) bad("padding_mm must be >= 0");
  if (!(o.facet_size_mm > 0) || !std::isfinite(o.facet_size_mm)) bad("facet_size_mm must be > 0");
  if (!(o.approximation_mm > 0) || !std::isfinite(o.approximation_mm))
    bad("approximation_mm must be > 0");
  if (!(o.facet_angle_deg > 0 && o.facet_angle_deg <= 30)) bad("facet_angle_deg must be in (0, 30]");
  if (o.smooth_iterations < 0) bad("smooth_iterations must be >= 0");
  if (!(o.smooth_lambda > 0 && o.smooth_lambda <= 1)) bad("smooth_lambda must be in (0, 1]");
}

// The options with the automatic blur (one voxel) made explicit.
LabelSurfaceOptions resolve(const Volume& labels, LabelSurfaceOptions o) {
  if (o.sigma_mm < 0) o.sigma_mm = labels.spacing.minCoeff();
  return o;
}

double voxel_volume(const Volume& v) {
  return std::abs((v.direction * v.spacing.asDiagonal()).determinant());
}

// Normalised sampled Gaussian, half-width ceil(4 sigma) voxels.
std::vector<double> gaussian(double sigma_vox) {
  if (sigma_vox <= 0) return {1.0};
  const int r = static_cast<int>(std::ceil(4 * sigma_vox));
  std::vector<double> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * i * i / (sigma_vox * sigma_vox));
  for (double& x : k) x /= sum;
  return k;
}

// Separable convolution along `axis`; beyond the grid the edge value continues.
void convolve_axis(Grid& g, int axis, const std::vector<double>& k) {
  if (k.size() == 1) return;
  const int r = static_cast<int>(k.size() / 2);
  const int len = g.n[axis];
  const std::size_t stride = axis == 0 ? 1 : axis == 1 ? g.n.x() : static_cast<std::size_t>(g.n.x()) * g.n.y();
  const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
  std::vector<double> line(len), out(len);
  for (int v = 0; v < g.n[a2]; ++v)
    for (int u = 0; u < g.n[a1]; ++u) {
      Eigen::Vector3i p = Eigen::Vector3i::Zero();
      p[a1] = u;
      p[a2] = v;
      const std::size_t base = g.at(p.x(), p.y(), p.z());
      for (int t = 0; t < len; ++t) line[t] = g.v[base + t * stride];
      for (int t = 0; t < len; ++t) {
        double s = 0;
        for (int q = -r; q <= r; ++q) s += k[q + r] * line[std::clamp(t + q, 0, len - 1)];
        out[t] = s;
      }
      for (int t = 0; t < len; ++t) g.v[base + t * stride] = static_cast<float>(out[t]);
    }
}

// g - (sigma²/2) Δg (7-point Laplacian in mm; zero on the outermost layer).
void deconvolve(Grid& g, double sigma, const Eigen::Vector3d& spacing) {
  const Grid src = g;
  const double c = 0.5 * sigma * sigma;
  const Eigen::Vector3d w = spacing.cwiseProduct(spacing).cwiseInverse();
  const std::size_t sy = g.n.x(), sz = static_cast<std::size_t>(g.n.x()) * g.n.y();
  for (int k = 1; k + 1 < g.n.z(); ++k)
    for (int j = 1; j + 1 < g.n.y(); ++j)
      for (int i = 1; i + 1 < g.n.x(); ++i) {
        const std::size_t x = src.at(i, j, k);
        const double v = src.v[x];
        const double lap = w.x() * (src.v[x + 1] + src.v[x - 1] - 2 * v) +
                           w.y() * (src.v[x + sy] + src.v[x - sy] - 2 * v) +
                           w.z() * (src.v[x + sz] + src.v[x - sz] - 2 * v);
        g.v[x] = static_cast<float>(v - c * lap);
      }
}

LabelImplicit build_implicit(const Volume& labels, int label, const Box& box,
                             const LabelSurfaceOptions& o) {
  LabelImplicit out;
  out.voxels = box.voxels;
  if (box.voxels == 0) {
    out.min_value = 1;
    return out;
  }
  auto grid = std::make_shared<Grid>();
  Grid& g = *grid;
  Eigen::Vector3d sigma_vox;
  for (int a = 0; a < 3; ++a) {
    sigma_vox[a] = o.sigma_mm / labels.spacing[a];
    const int pad = static_cast<int>(std::ceil(4 * sigma_vox[a])) +
                    static_cast<int>(std::ceil(o.padding_mm / labels.spacing[a])) + 2;
    g.lo[a] = box.lo[a] - pad;
    g.n[a] = box.hi[a] - box.lo[a] + 1 + 2 * pad;
  }
  // The mask; voxels beyond the volume are outside.
  std::vector<char> inside(g.size(), 0);
  const float want = static_cast<float>(label);
  for (int k = 0; k < g.n.z(); ++k)
    for (int j = 0; j < g.n.y(); ++j)
      for (int i = 0; i < g.n.x(); ++i) {
        const int I = g.lo.x() + i, J = g.lo.y() + j, K = g.lo.z() + k;
        if (labels.contains(I, J, K) && labels.at(I, J, K) == want) inside[g.at(i, j, k)] = 1;
      }

  const bool sdf = o.kind == LabelImplicitKind::SignedDistance;
  g.v.resize(g.size());
  double outside_value = 0.5;
  if (sdf) {
    // Distance to the other class's nearest voxel centre, minus half a step, signed.
    std::vector<char> outside(inside.size());
    for (std::size_t i = 0; i < inside.size(); ++i) outside[i] = !inside[i];
    const std::vector<double> d_in = distance_transform(g.n, inside, labels.spacing);
    const std::vector<double> d_out = distance_transform(g.n, outside, labels.spacing);
    const double half = 0.5 * labels.spacing.minCoeff();
    for (std::size_t i = 0; i < g.size(); ++i)
      g.v[i] = static_cast<float>(inside[i] ? half - d_out[i] : d_in[i] - half);
    outside_value = o.padding_mm + 4 * o.sigma_mm + labels.spacing.minCoeff();
  } else {
    for (std::size_t i = 0; i < g.size(); ++i) g.v[i] = inside[i] ? 1.f : 0.f;
  }
  for (int a = 0; a < 3; ++a) convolve_axis(g, a, gaussian(sigma_vox[a]));
  if (o.curvature_correction && o.sigma_mm > 0) deconvolve(g, o.sigma_mm, labels.spacing);
  // Work with f < 0 inside throughout.
  if (!sdf)
    for (float& x : g.v) x = 0.5f - x;
  out.min_value = *std::min_element(g.v.begin(), g.v.end());

  // World -> crop index.
  const Eigen::Matrix3d M = labels.direction * labels.spacing.asDiagonal();
  const Eigen::Matrix3d Minv = M.inverse();
  const Eigen::Vector3d shift = Minv * labels.origin + g.lo.cast<double>();
  const Eigen::Vector3d top = (g.n - Eigen::Vector3i::Ones()).cast<double>();
  out.f = [grid, Minv, shift, top, outside_value](const Eigen::Vector3d& p) -> double {
    const Eigen::Vector3d q = Minv * p - shift;
    if (!(q.x() >= 0 && q.y() >= 0 && q.z() >= 0 && q.x() <= top.x() && q.y() <= top.y() &&
          q.z() <= top.z()))
      return outside_value;
    const Grid& G = *grid;
    const int i = std::min(static_cast<int>(q.x()), G.n.x() - 2);
    const int j = std::min(static_cast<int>(q.y()), G.n.y() - 2);
    const int k = std::min(static_cast<int>(q.z()), G.n.z() - 2);
    const double tx = q.x() - i, ty = q.y() - j, tz = q.z() - k;
    const std::size_t x = G.at(i, j, k), sy = G.n.x(),
                      sz = static_cast<std::size_t>(G.n.x()) * G.n.y();
    auto lerp = [](double a, double b, double t) { return a + t * (b - a); };
    const double c00 = lerp(G.v[x], G.v[x + 1], tx);
    const double c10 = lerp(G.v[x + sy], G.v[x + sy + 1], tx);
    const double c01 = lerp(G.v[x + sz], G.v[x + sz + 1], tx);
    const double c11 = lerp(G.v[x + sy + sz], G.v[x + sy + sz + 1], tx);
    return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
  };
  // The ball around the crop's corners (f is the outside value on and beyond them).
  Eigen::Vector3d corners[8];
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (int c = 0; c < 8; ++c) {
    Eigen::Vector3d ijk((c & 1) ? top.x() : 0, (c & 2) ? top.y() : 0, (c & 4) ? top.z() : 0);
    corners[c] = labels.world(ijk + g.lo.cast<double>());
    center += corners[c] / 8;
  }
  double r = 0;
  for (const auto& c : corners) r = std::max(r, (c - center).norm());
  out.center = center;
  out.radius = r * (1 + 1e-6) + 1e-6;
  return out;
}

// The connected component (through shared vertices) of largest enclosed volume.
TriMesh largest_component(const TriMesh& m, int* components) {
  const int nv = static_cast<int>(m.V.rows());
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 1; k < 3; ++k) {
      int a = find(m.F(f, 0)), b = find(m.F(f, k));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  std::map<int, double> volume;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    volume[find(m.F(f, 0))] += a.dot(b.cross(c)) / 6.0;
  }
  *components = static_cast<int>(volume.size());
  if (volume.size() <= 1) return m;
  int best = volume.begin()->first;
  for (const auto& [root, vol] : volume)
    if (vol > volume[best]) best = root;
  std::vector<int> map(nv, -1);
  int n = 0;
  for (int i = 0; i < nv; ++i)
    if (find(i) == best) map[i] = n++;
  TriMesh out;
  out.V.resize(n, 3);
  for (int i = 0; i < nv; ++i)
    if (map[i] >= 0) out.V.row(map[i]) = m.V.row(i);
  int nf = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) nf += find(m.F(f, 0)) == best;
  out.F.resize(nf, 3);
  nf = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    if (find(m.F(f, 0)) == best)
      out.F.row(nf++) << map[m.F(f, 0)], map[m.F(f, 1)], map[m.F(f, 2)];
  return out;
}

TriMesh surface_from_box(const Volume& labels, int label, const Box& box,
                         const LabelSurfaceOptions& o, LabelSurfaceSummary& s) {
  Timer timer;
  s = LabelSurfaceSummary();
  s.label = label;
  s.voxels = box.voxels;
  s.label_volume_mm3 = box.voxels * voxel_volume(labels);
  TriMesh mesh;
  auto done = [&](SurfaceStatus status, const std::string& message) {
    s.status = status;
    s.message = message;
    s.seconds = timer.seconds();
    return mesh;
  };
  if (box.voxels == 0) return done(SurfaceStatus::Empty, "no voxel carries the label");
  LabelImplicit imp = build_implicit(labels, label, box, o);
  if (!(imp.min_value < 0))
    return done(SurfaceStatus::Empty,
                std::to_string(box.voxels) + " voxels, too thin to survive a blur of sigma " +
                    log::str(o.sigma_mm) + " mm");
  mesh::ImplicitMeshOptions mo;
  mo.facet_size_mm = o.facet_size_mm;
  mo.approximation_mm = o.approximation_mm;
  mo.facet_angle_deg = o.facet_angle_deg;
  mesh::ImplicitMeshSummary ms;
  try {
    mesh = mesh::mesh_implicit(imp.f, imp.center, imp.radius, mo, &ms);
    if (mesh.F.rows() == 0) return done(SurfaceStatus::Empty, "the mesher produced no faces");
    s.components = 1;
    if (o.largest_component) {
      mesh = largest_component(mesh, &s.components);
      s.dropped_components = s.components - 1;
    }
    mesh::laplacian_smooth(mesh.V, mesh.F, o.smooth_iterations, o.smooth_lambda, o.preserve_volume);
  } catch (const Error& e) {
    mesh = TriMesh();
    return done(SurfaceStatus::MeshingFailed, e.what());
  }
  const mesh::MeshStats st = mesh::mesh_stats(mesh.V, mesh.F);
  if (!o.largest_component) s.components = st.components;
  s.vertices = st.vertices;
  s.faces = st.faces;
  s.closed = st.closed;
  s.manifold = st.manifold;
  s.oriented = st.oriented && st.volume > 0;
  s.area_mm2 = st.area;
  s.volume_mm3 = st.volume;
  if (o.check_self_intersections) s.self_intersections = mesh::count_self_intersections(mesh.V, mesh.F);
  if (!st.closed) return done(SurfaceStatus::NotClosed, std::to_string(st.boundary_edges) + " boundary edges");
  if (!st.manifold)
    return done(SurfaceStatus::NotManifold, std::to_string(st.nonmanifold_edges) + " non-manifold edges, " +
                                                std::to_string(st.nonmanifold_vertices) +
                                                " non-manifold vertices");
  if (!s.oriented)
    return done(SurfaceStatus::NotOriented,
                st.oriented ? "negative enclosed volume (inside out)"
                            : std::to_string(st.misoriented_edges) + " misoriented edges");
  if (s.self_intersections > 0)
    return done(SurfaceStatus::SelfIntersecting,
                std::to_string(s.self_intersections) + " intersecting face pairs");
  return done(SurfaceStatus::Ok, "");
}

// Boxes and voxel counts of the wanted labels, in one pass.
std::vector<Box> label_boxes(const Volume& labels, const std::vector<int>& ids) {
  std::map<int, std::size_t> slot;
  for (std::size_t i = 0; i < ids.size(); ++i) slot.emplace(ids[i], i);
  std::vector<Box> boxes(ids.size());
  if (ids.empty()) return boxes;
  const float lo = static_cast<float>(slot.begin()->first), hi = static_cast<float>(slot.rbegin()->first);
  for (int k = 0; k < labels.dims.z(); ++k)
    for (int j = 0; j < labels.dims.y(); ++j)
      for (int i = 0; i < labels.dims.x(); ++i) {
        const float x = labels.at(i, j, k);
        if (x < lo || x > hi) continue;
        auto it = slot.find(static_cast<int>(x));
        if (it != slot.end()) boxes[it->second].add(i, j, k);
      }
  return boxes;
}

}  // namespace

const char* status_name(SurfaceStatus s) {
  switch (s) {
    case SurfaceStatus::Ok: return "ok";
    case SurfaceStatus::Empty: return "empty";
    case SurfaceStatus::MeshingFailed: return "meshing failed";
    case SurfaceStatus::NotClosed: return "not closed";
    case SurfaceStatus::NotManifold: return "not manifold";
    case SurfaceStatus::NotOriented: return "not oriented";
    case SurfaceStatus::SelfIntersecting: return "self-intersecting";
  }
  return "unknown";
}

void check_label_map(const Volume& labels) {
  if (labels.kind != VoxelKind::Label)
    throw Error("not a label map: the voxels are intensities (a floating-point image); "
                "label maps hold integer labels");
  if (labels.empty()) throw Error("the label map has no voxels");
  if (labels.data.size() != labels.size())
    throw Error("the label map holds " + std::to_string(labels.data.size()) + " voxels, its dims " +
                std::to_string(labels.size()));
  for (std::size_t i = 0; i < labels.data.size(); ++i) {
    const float x = labels.data[i];
    if (!std::isfinite(x) || x != std::floor(x) || std::abs(x) > 16777216.f) {
      const std::size_t nx = labels.dims.x(), ny = labels.dims.y();
      throw Error("voxel (" + std::to_string(i % nx) + ", " + std::to_string(i / nx % ny) + ", " +
                  std::to_string(i / (nx * ny)) + ") holds " + log::str(x) +
                  ", not an integer label");
    }
  }
}

std::vector<int> present_labels(const Volume& labels, int min_label) {
  check_label_map(labels);
  std::vector<char> seen;
  std::map<int, char> big;
  for (float x : labels.data) {
    const int l = static_cast<int>(x);
    if (l < min_label) continue;
    if (l < 65536) {
      if (static_cast<std::size_t>(l) >= seen.size()) seen.resize(l + 1, 0);
      seen[l] = 1;
    } else {
      big[l] = 1;
    }
  }
  std::vector<int> out;
  for (std::size_t l = 0; l < seen.size(); ++l)
    if (seen[l]) out.push_back(static_cast<int>(l));
  for (const auto& [l, _] : big) out.push_back(l);
  return out;
}

LabelImplicit label_implicit(const Volume& labels, int label, const LabelSurfaceOptions& options) {
  check_options(options);
  check_label_map(labels);
  return build_implicit(labels, label, label_boxes(labels, {label})[0], resolve(labels, options));
}

TriMesh label_surface(const Volume& labels, int label, const LabelSurfaceOptions& options,
                      LabelSurfaceSummary* summary) {
  std::vector<LabelSurfaceSummary> s;
  std::vector<TriMesh> m = label_surfaces(labels, {label}, options, &s);
  if (summary) *summary = s[0];
  return std::move(m[0]);
}

std::vector<TriMesh> label_surfaces(const Volume& labels, const std::vector<int>& ids,
                                    const LabelSurfaceOptions& options,
                                    std::vector<LabelSurfaceSummary>* summaries,
                                    Progress* progress) {
  check_options(options);
  check_label_map(labels);
  const LabelSurfaceOptions o = resolve(labels, options);
  const std::vector<Box> boxes = label_boxes(labels, ids);
  std::vector<TriMesh> meshes(ids.size());
  std::vector<LabelSurfaceSummary> sums(ids.size());
  // Largest first, so that the last task to start is a short one.
  std::vector<std::size_t> order(ids.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return boxes[a].voxels > boxes[b].voxels; });
  tbb::parallel_for(std::size_t(0), order.size(), [&](std::size_t t) {
    const std::size_t i = order[t];
    meshes[i] = surface_from_box(labels, ids[i], boxes[i], o, sums[i]);
    if (progress) progress->advance();
  });
  if (summaries) *summaries = std::move(sums);
  return meshes;
}

}  // namespace hand::seg
