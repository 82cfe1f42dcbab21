#pragma once
// Contact for the quasi-static solve (issue 14): tissue pressed into a bone it is not attached
// to, and skin pressed into skin (finger pads meeting, fingers against the palm). Both become
// one-sided plane penalties on vertices, found again at the start of every Newton iteration.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/rig/rig.h"

namespace hand::sim {

/// Keeps a vertex on the positive side of a plane (the plane is fixed for one Newton iteration):
/// \f[ E = \frac{k}{2} \max(0, (p - x) \cdot n)^2, \quad \nabla E = -k \max(0, \cdot)\, n,
///     \quad \nabla^2 E = k\, n n^T \text{ while active.} \f]
struct PlanePenalty {
  int vertex = 0;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< on the plane (mm)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(); ///< unit, toward the allowed side
  double stiffness = 10.0;                           ///< N/mm
};

/// Depth (mm) of x behind the plane, 0 in front of it.
double penetration(const PlanePenalty& c, const Eigen::Vector3d& x);

/// What one contact search found.
struct ContactReport {
  int contacts = 0;           ///< vertices behind a surface
  double max_depth_mm = 0;    ///< the deepest of them
  int deepest_vertex = -1;    ///< its vertex (-1: none)
  int deepest_surface = -1;   ///< BoneCollider: the bone it is inside (skeleton index)
  int passed = 0;             ///< skin vertices deeper behind skin than contact goes (no penalty)
  double max_passed_mm = 0;   ///< the deepest of those
};

/// Tissue against the bones: the free (unconstrained) tet vertices that are inside a posed bone
/// (exact CGAL inside test against each bone's surface from tet/inner.ply, which htet labels by
/// bone index), each pushed out to its closest point on that bone.
class BoneCollider {
 public:
  /// @param[in] inner      htet's bone surfaces, face_labels = bone index (skeleton order)
  /// @param[in] num_bones  skeleton size
  /// @param[in] free       #V flags: vertices to test (the others follow their bones)
  /// @param[in] rest       #V by 3 rest positions, or none: a free vertex inside a bone at rest
  ///                       (by more than 0.001 mm: those on its surface, as a joint's sliding
  ///                       vertices, count) is never in contact with that bone (it has not entered it: the
  ///                       bone's part of the bones' union is open where bones touch, and
  ///                       coarse meshes overlap)
  /// Throws hand::Error for a label outside [0, num_bones) or rest positions of another size.
  BoneCollider(const TriMesh& inner, int num_bones, std::vector<char> free, const Eigen::MatrixXd& rest = {});
  /// Free vertices inside some bone at rest (ignored for that bone).
  int inside_at_rest() const;
  ~BoneCollider();
  BoneCollider(BoneCollider&&) noexcept;
  /// Appends a penalty per vertex of X inside a bone placed by `bones` (world transforms).
  ContactReport detect(const Eigen::MatrixXd& X, const std::vector<rig::Rigid>& bones, double stiffness,
                       std::vector<PlanePenalty>& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Skin against skin: a skin vertex behind a skin triangle that was at least `exclusion_mm`
/// away from it at rest (so a vertex's own neighbourhood never counts), found within
/// `search_mm` of the deformed vertex (FLANN radius search over the deformed skin vertices);
/// it is pushed out along the triangle's normal. Only surfaces that face each other touch:
/// the vertex's normal must be more than 120 degrees from the triangle's (finger pads meeting,
/// the two sides of a closed fold); a vertex behind a triangle whose normal agrees with its own
/// lies in one sheet buckled onto itself (the skin of a flexion crease), which is not contact.
/// A vertex found more than `max_depth_mm` behind a facing triangle has not been pressed there
/// (the line search stops a step that carries a vertex more than 0.05 mm unseen into a
/// surface, and 1 mm of a 10 N/mm penalty is a force of 10 N on one vertex): it lies in a sheet
/// that folded through another while the two did not face each other, and as the fold turns
/// they come to face. Pushing it out at once threw Newton off a half fist it had all but solved
/// (|g| from 1e-3 N to 18 N, a tet from J 0.15 to 0.01). It gets no penalty and is reported
/// (ContactReport::passed).
class SkinCollider {
 public:
  /// @param[in] V_rest  #V by 3 rest positions of the tet mesh
  /// @param[in] skin    #F by 3 skin triangles (indices into V), oriented outward
  SkinCollider(const Eigen::MatrixXd& V_rest, const Eigen::MatrixXi& skin, double exclusion_mm = 8.0,
               double search_mm = 3.0, double max_depth_mm = 1.0);
  ~SkinCollider();
  SkinCollider(SkinCollider&&) noexcept;
  ContactReport detect(const Eigen::MatrixXd& X, double stiffness, std::vector<PlanePenalty>& out) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The outer skin of a tet mesh: its boundary faces minus those whose three corners are all
/// constrained to bones and not nails (the inner, bone surfaces).
/// @param[in] bone_vertex  #V flags: vertex held on a bone's surface
Eigen::MatrixXi skin_faces(const Eigen::MatrixXi& T, const std::vector<char>& bone_vertex);

/// Closest point of a triangle to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c);

}  // namespace hand::sim
