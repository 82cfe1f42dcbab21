#pragma once
#include <Eigen/Core>
#include <functional>
#include <string>

#include "hand/io/mesh_io.h"

namespace hand::mesh {

/// Delaunay-refinement criteria of the surface mesher [Boissonnat & Oudot 2005].
struct ImplicitMeshOptions {
  double facet_size_mm = 0.5;     ///< upper bound on the radius of each facet's surface Delaunay ball
  double approximation_mm = 0.05; ///< upper bound on the distance facet circumcentre - surface
  double facet_angle_deg = 30;    ///< lower bound on facet angles; (0, 30] (CGAL terminates up to 30)
  /// Accuracy of the surface points (bisection on f), relative to the bounding box diagonal.
  double relative_error = 1e-6;
  bool manifold = true;  ///< refine until the output is a 2-manifold (CGAL::parameters::manifold())
};

struct ImplicitMeshSummary {
  int vertices = 0, faces = 0;
  int components = 0;  ///< connected components of the output
  int seeded_components = 0; ///< inside regions found on the seeding grid (see mesh_implicit)
  double seconds = 0;
  bool closed = false, manifold = false;
  std::string message;
};

/// Triangle mesh of the zero level set of an implicit function, by CGAL Mesh_3 Delaunay
/// refinement restricted to the surface (facet criteria only, no interior tets kept).
///
/// \f[ \Omega = \{ p : f(p) < 0 \}, \quad S = \partial\Omega \cap B(c, r) \f]
///
/// f(p) < 0 inside, > 0 outside (e.g. a signed distance in mm); f > 0 on the bounding sphere.
/// Everything outside the ball B(center, radius) is treated as outside.
///
/// Components: Delaunay refinement only grows from its initial surface points, so every
/// component needs one (CGAL's own random ray shooting from the centre misses components and
/// never returns when there is no inside). The seeds come from a regular sample grid over
/// the ball, spacing about facet_size clamped to [2r/95, 2r/23]: each 6-connected group of
/// inside nodes gets up to 16 spread surface points (bisection on grid edges leaving it).
/// An inside region that no grid node falls in (thinner than the spacing) is not meshed;
/// summary->seeded_components says how many regions were found.
///
/// Output: V #V by 3 (mm), F #F by 3 counter-clockwise seen from outside (normals point out
/// of Ω; the signed volume is positive), no unreferenced vertices; a closed 2-manifold when S
/// is smooth at the scale of the criteria. Deterministic: the same f, sphere and options
/// give the identical V and F with the same binary (fixed random seed, sequential meshing,
/// no perturbation or exudation; checked across processes and heap states).
///
/// Cost: about 0.7 · area / facet_size² vertices (twice as many faces), each costing some 250
/// evaluations of f (bisection to relative_error on many Delaunay edges), plus up to 96³/2
/// for the seeding grid; with a cheap f about 30-60 µs per vertex. Measured (Release, one
/// core): a 5 mm sphere at 0.5 mm facets, 840 vertices in 0.02 s; a 1,800 mm² bone-sized
/// surface at 0.5 mm, 4,700 vertices in 0.15-0.3 s; at 0.25 mm, 19,000 vertices in 1 s;
/// 11,000 mm² at 0.5 mm, 30,000 vertices in 1.7 s. Halving facet_size quadruples the cost.
/// The criteria do not bound the vertex count: a tiny facet_size on a big surface runs long.
/// Single-threaded; f is called from the calling thread only.
///
/// Throws hand::Error for: invalid options, a non-finite centre or radius <= 0; f <= 0 (or
/// NaN) at a sample point of the bounding sphere (the surface would be clipped); no point
/// with f < 0 found on the seeding grid (no inside near the centre — check the sign
/// convention, the centre and the radius); a CGAL failure.
TriMesh mesh_implicit(const std::function<double(const Eigen::Vector3d&)>& f,
                      const Eigen::Vector3d& center, double radius,
                      const ImplicitMeshOptions& options = {},
                      ImplicitMeshSummary* summary = nullptr);

}  // namespace hand::mesh
