// Isosurface meshing of implicit functions with CGAL Mesh_3 (CGAL lives in lib/mesh only).
//
// Mesh_3 rather than the older Surface_mesher (make_surface_mesh + Manifold_tag): Surface_mesher
// is deprecated since CGAL 5.x and no longer maintained, while Mesh_3 implements the same
// surface Delaunay refinement [Boissonnat & Oudot 2005] with facet-only criteria, offers the
// manifold option, and lets us supply the initial points (see SeededDomain).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/exceptions.h>
#include <CGAL/make_mesh_3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <utility>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/mesh_stats.h"

namespace hand::mesh {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using BaseDomain = CGAL::Labeled_mesh_domain_3<Kernel>;

// CGAL reports recoverable conditions (e.g. a refinement that cannot start, which the retry
// below handles) on stderr; route them to the verbose log instead.
void cgal_warning(const char* type, const char* expr, const char* file, int line, const char* msg) {
  hand::log::verbose(std::string("CGAL ") + type + ": " + (msg ? msg : "") + " (" + expr + ", " +
                     file + ":" + std::to_string(line) + ")");
}
const CGAL::Failure_function kPreviousWarningHandler = CGAL::set_warning_handler(cgal_warning);

constexpr int kMinGrid = 24;           // seeding-grid nodes across the ball, at least
constexpr int kMaxGrid = 96;           // and at most (96³/2 evaluations of f)
constexpr int kSeedsPerComponent = 16;  // at least, per component and attempt
constexpr int kEdgesPerSeed = 40;       // one more seed per this many boundary grid edges
constexpr int kSphereSamples = 4096;   // checks of f > 0 on the bounding sphere

// Mesh_3 finds its initial points by shooting random rays from the centre, which misses
// components (and loops forever when there is no inside at all). This domain hands Mesh_3 the
// seeds we computed instead; Mesh_3 is templated on the domain type, so hiding the base's
// construct_initial_points_object() is enough.
class SeededDomain : public BaseDomain {
 public:
  using Seed = std::pair<Point, Index>;

  SeededDomain(const BaseDomain& base, std::vector<Seed> seeds)
      : BaseDomain(base), seeds_(std::move(seeds)) {}

  struct Construct_initial_points {
    const std::vector<Seed>* seeds;
    template <class OutputIterator>
    OutputIterator operator()(OutputIterator pts, int /*n*/ = 0) const {
      for (const Seed& s : *seeds) *pts++ = s;
      return pts;
    }
  };
  Construct_initial_points construct_initial_points_object() const { return {&seeds_}; }

 private:
  std::vector<Seed> seeds_;
};

// Sequential: the parallel mesher's output depends on thread scheduling.
using Tr = CGAL::Mesh_triangulation_3<SeededDomain, CGAL::Default, CGAL::Sequential_tag>::type;
using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr>;
using Criteria = CGAL::Mesh_criteria_3<Tr>;

std::string fmt_point(const Eigen::Vector3d& p) {
  std::ostringstream s;
  s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return s.str();
}

void check_options(const Eigen::Vector3d& center, double radius, const ImplicitMeshOptions& o) {
  auto bad = [](const std::string& what) { throw Error("mesh_implicit: " + what); };
  if (!center.allFinite()) bad("centre " + fmt_point(center) + " is not finite");
  if (!(radius > 0) || !std::isfinite(radius))
    bad("bounding radius " + std::to_string(radius) + " must be > 0");
  if (!(o.facet_size_mm > 0) || !std::isfinite(o.facet_size_mm))
    bad("facet_size_mm " + std::to_string(o.facet_size_mm) + " must be > 0");
  if (!(o.approximation_mm > 0) || !std::isfinite(o.approximation_mm))
    bad("approximation_mm " + std::to_string(o.approximation_mm) + " must be > 0");
  if (!(o.facet_angle_deg > 0 && o.facet_angle_deg <= 30))
    bad("facet_angle_deg " + std::to_string(o.facet_angle_deg) +
        " must be in (0, 30] (Delaunay refinement may not terminate above 30)");
  if (!(o.relative_error > 0 && o.relative_error <= 1e-2))
    bad("relative_error " + std::to_string(o.relative_error) + " must be in (0, 0.01]");
  if (o.facet_size_mm > 2 * radius)
    bad("facet_size_mm " + std::to_string(o.facet_size_mm) + " exceeds the bounding diameter " +
        std::to_string(2 * radius));
}

// f must be > 0 on the sphere, else the surface is clipped by it (Fibonacci points).
void check_sphere(const std::function<double(const Eigen::Vector3d&)>& f,
                  const Eigen::Vector3d& c, double r) {
  const double golden = 3.14159265358979323846 * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < kSphereSamples; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / kSphereSamples;
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d p = c + r * Eigen::Vector3d(rho * std::cos(golden * i),
                                                      rho * std::sin(golden * i), z);
    const double v = f(p);
    if (!(v > 0))
      throw Error("mesh_implicit: f = " + std::to_string(v) + " <= 0 at " + fmt_point(p) +
                  " on the bounding sphere (centre " + fmt_point(c) + ", radius " +
                  std::to_string(r) +
                  " mm): the inside region reaches the sphere; enlarge the radius or move the "
                  "centre");
  }
}

// Seeds on every inside region that the sample grid sees: 6-connected groups of grid nodes
// with f < 0, and on each at least kSeedsPerComponent surface points, more for large ones
// (`density` times one per kEdgesPerSeed boundary edges; bisection on grid edges
// that leave the group, picked farthest-first so they spread over the component).
std::vector<SeededDomain::Seed> find_seeds(int density, const BaseDomain& domain,
                                           const std::function<double(const Eigen::Vector3d&)>& g,
                                           const Eigen::Vector3d& c, double r, double facet_size,
                                           int* components) {
  const int n = std::clamp(static_cast<int>(std::ceil(2 * r / facet_size)) + 1, kMinGrid, kMaxGrid);
  const double h = 2 * r / (n - 1);
  auto node = [&](int i, int j, int k) {
    return Eigen::Vector3d(c.x() - r + i * h, c.y() - r + j * h, c.z() - r + k * h);
  };
  auto id = [n](int i, int j, int k) { return (static_cast<std::size_t>(k) * n + j) * n + i; };
  const std::size_t total = static_cast<std::size_t>(n) * n * n;
  std::vector<char> inside(total, 0);
  std::size_t count_inside = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d p = node(i, j, k);
        if ((p - c).squaredNorm() < r * r && g(p) < 0) {
          inside[id(i, j, k)] = 1;
          ++count_inside;
        }
      }
  if (count_inside == 0)
    throw Error("mesh_implicit: no inside region found: f >= 0 at every node of a " +
                std::to_string(n) + "³ grid (spacing " + std::to_string(h) +
                " mm) in the bounding sphere (centre " + fmt_point(c) + ", radius " +
                std::to_string(r) +
                " mm); check the sign convention (f < 0 inside) and that the centre lies "
                "near the object");

  const int di[6] = {1, -1, 0, 0, 0, 0}, dj[6] = {0, 0, 1, -1, 0, 0}, dk[6] = {0, 0, 0, 0, 1, -1};
  std::vector<int> comp(total, -1);
  std::vector<SeededDomain::Seed> seeds;
  std::vector<std::size_t> stack;
  *components = 0;
  for (std::size_t start = 0; start < total; ++start) {
    if (!inside[start] || comp[start] >= 0) continue;
    // Flood fill, collecting the edges (inside node, outside neighbour).
    std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> edges;
    stack.assign(1, start);
    comp[start] = *components;
    while (!stack.empty()) {
      const std::size_t a = stack.back();
      stack.pop_back();
      const int i = static_cast<int>(a % n), j = static_cast<int>(a / n % n),
                k = static_cast<int>(a / n / n);
      for (int d = 0; d < 6; ++d) {
        const int ii = i + di[d], jj = j + dj[d], kk = k + dk[d];
        const bool in_grid = ii >= 0 && jj >= 0 && kk >= 0 && ii < n && jj < n && kk < n;
        if (in_grid && inside[id(ii, jj, kk)]) {
          if (comp[id(ii, jj, kk)] < 0) {
            comp[id(ii, jj, kk)] = *components;
            stack.push_back(id(ii, jj, kk));
          }
        } else {
          edges.emplace_back(node(i, j, k), node(ii, jj, kk));
        }
      }
    }
    ++*components;
    // Farthest-point selection of edge midpoints, starting from the first edge found.
    std::vector<double> dist(edges.size(), std::numeric_limits<double>::infinity());
    std::size_t pick = 0;
    const auto construct = domain.construct_intersection_object();
    // Large surfaces need more: a few points spread over a whole hand may span no facet of
    // the restricted Delaunay triangulation, and then refinement cannot start.
    const int wanted = density * std::max<int>(kSeedsPerComponent, static_cast<int>(edges.size()) / kEdgesPerSeed);
    for (int s = 0; s < wanted && s < static_cast<int>(edges.size()); ++s) {
      const auto& [a, b] = edges[pick];
      const auto hit = construct(Kernel::Segment_3(Point(a.x(), a.y(), a.z()),
                                                   Point(b.x(), b.y(), b.z())));
      if (std::get<2>(hit) == 2) seeds.emplace_back(std::get<0>(hit), std::get<1>(hit));
      const Eigen::Vector3d m = 0.5 * (a + b);
      std::size_t next = 0;
      double best = -1;
      for (std::size_t e = 0; e < edges.size(); ++e) {
        dist[e] = std::min(dist[e], (0.5 * (edges[e].first + edges[e].second) - m).squaredNorm());
        if (dist[e] > best) {
          best = dist[e];
          next = e;
        }
      }
      if (best <= 0) break;
      pick = next;
    }
  }
  return seeds;
}

}  // namespace

TriMesh mesh_implicit(const std::function<double(const Eigen::Vector3d&)>& f,
                      const Eigen::Vector3d& center, double radius,
                      const ImplicitMeshOptions& options, ImplicitMeshSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  check_options(center, radius, options);
  if (!f) throw Error("mesh_implicit: no function given");
  check_sphere(f, center, radius);

  // Outside the ball counts as outside, so that corners of the domain's bounding box where
  // f < 0 cannot grow stray surface pieces.
  const double r2 = radius * radius;
  const std::function<double(const Eigen::Vector3d&)> g = [&](const Eigen::Vector3d& p) {
    return (p - center).squaredNorm() >= r2 ? 1.0 : f(p);
  };
  auto g_cgal = [&g](const Point& p) { return g(Eigen::Vector3d(p.x(), p.y(), p.z())); };

  namespace params = CGAL::parameters;
  TriMesh mesh;
  int seeded = 0;
  try {
    const Kernel::Sphere_3 sphere(Point(center.x(), center.y(), center.z()), r2);
    // The domain's own generator (used only for initial points, which we replace) gets a
    // fixed seed anyway; it must outlive the domain.
    CGAL::Random rng(0);
    const BaseDomain base = BaseDomain::create_implicit_mesh_domain(
        g_cgal, sphere, params::relative_error_bound = options.relative_error,
        params::p_rng = &rng);
    // Up to three attempts with denser initial points if refinement could not start.
    for (int density = 1; density <= 16 && mesh.F.rows() == 0; density *= 4) {
    std::vector<SeededDomain::Seed> seeds =
        find_seeds(density, base, g, center, radius, options.facet_size_mm, &seeded);
    if (seeds.size() < 4)  // Mesh_3 needs a 3D initial triangulation
      throw Error("mesh_implicit: no surface point found on the seeding grid (centre " +
                  fmt_point(center) + ", radius " + std::to_string(radius) + " mm)");
    const SeededDomain domain(base, std::move(seeds));

    const Criteria criteria(params::facet_angle = options.facet_angle_deg,
                            params::facet_size = options.facet_size_mm,
                            params::facet_distance = options.approximation_mm);
    // Surface only: no cell criteria; perturbation and exudation change only tets and would
    // consume randomness.
    const C3t3 c3t3 = CGAL::make_mesh_3<C3t3>(
        domain, criteria, params::no_perturb(), params::no_exude(),
        options.manifold ? params::manifold() : params::non_manifold());

    // Surface facets between the inside (subdomain 1) and the outside (0). Vertices are
    // numbered in order of first use, so unreferenced vertices cannot occur and the order
    // follows the (deterministic) facet iteration.
    const Tr& tr = c3t3.triangulation();
    std::unordered_map<const void*, int> index;
    std::vector<Eigen::Vector3d> points;
    std::vector<Eigen::Vector3i> faces;
    faces.reserve(c3t3.number_of_facets_in_complex());
    for (auto it = c3t3.facets_in_complex_begin(); it != c3t3.facets_in_complex_end(); ++it) {
      const Tr::Cell_handle cell = it->first;
      const int s = it->second;
      const int cell_sd = c3t3.subdomain_index(cell);
      const int opp_sd = c3t3.subdomain_index(cell->neighbor(s));
      Eigen::Vector3i face;
      for (int q = 0; q < 3; ++q) {
        const Tr::Vertex_handle v = cell->vertex((s + 1 + q) & 3);
        auto [pos, is_new] = index.emplace(&*v, static_cast<int>(points.size()));
        if (is_new) {
          const Point p = tr.geom_traits().construct_point_3_object()(tr.point(cell, (s + 1 + q) & 3));
          points.emplace_back(p.x(), p.y(), p.z());
        }
        face[q] = pos->second;
      }
      // Facet s of a cell listed as (s+1, s+2, s+3) has its normal pointing out of the cell
      // for even s (the rule of CGAL's facets_in_complex_3_to_triangle_soup): orient it from
      // the higher subdomain index (inside, 1) to the lower (outside, 0).
      if ((cell_sd > opp_sd) == (s % 2 == 1)) std::swap(face[0], face[1]);
      faces.push_back(face);
    }
    mesh.V.resize(static_cast<Eigen::Index>(points.size()), 3);
    for (std::size_t i = 0; i < points.size(); ++i) mesh.V.row(i) = points[i].transpose();
    mesh.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
    for (std::size_t i = 0; i < faces.size(); ++i) mesh.F.row(i) = faces[i].transpose();
    }
    if (mesh.F.rows() == 0)
      throw Error("mesh_implicit: Delaunay refinement produced no surface facets from " +
                  std::to_string(seeded) + " seeded region(s) (centre " + fmt_point(center) +
                  ", radius " + std::to_string(radius) + " mm)");
  } catch (const CGAL::Failure_exception& e) {
    throw Error(std::string("mesh_implicit: CGAL failed: ") + e.what());
  }

  MeshStats stats = mesh_stats(mesh.V, mesh.F);
  if (stats.volume < 0) {  // safety net: the rule above should already give outward normals
    mesh.F.col(0).swap(mesh.F.col(1));
    stats.volume = -stats.volume;
  }
  if (summary) {
    summary->vertices = static_cast<int>(mesh.V.rows());
    summary->faces = static_cast<int>(mesh.F.rows());
    summary->components = stats.components;
    summary->seeded_components = seeded;
    summary->closed = stats.closed;
    summary->manifold = stats.manifold;
    summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::ostringstream m;
    m << summary->vertices << " vertices, " << summary->faces << " faces, " << stats.components
      << " component(s) from " << seeded << " seeded region(s), "
      << (stats.closed ? "closed" : "OPEN") << ", "
      << (stats.manifold ? "manifold" : "NON-MANIFOLD") << ", volume " << stats.volume
      << " mm³";
    summary->message = m.str();
  }
  return mesh;
}

}  // namespace hand::mesh
