#pragma once
// Private to lib/tet: the steps of build_hand_tets after TetGen.
#include <vector>

#include "hand/mesh/mesh_query.h"
#include "hand/tet/hand_tets.h"

namespace hand::tet::detail {

/// What the steps after TetGen share, built once: the inner surface's closest-point tree
/// (its faces carry the bone) and each bone's dorsal direction.
struct InnerSurface {
  mesh::MeshQuery query;
  std::vector<Eigen::Vector3d> dorsal;
  InnerSurface(const TriMesh& inner, const HandTetInputs& in)
      : query(inner.V, inner.F, "inner surface"), dorsal(dorsal_directions(in.bones, in.skeleton, in.rig)) {}
};

/// Per inner-surface vertex: 1 where it lies within o.flexion_release_mm of a flexing joint's
/// centre on the side that the joint's flexion closes (the sign of its larger range end), so
/// that it is not attached; all 0 when the option is off.
std::vector<char> flexion_released(const TriMesh& inner, const HandTetInputs& in, const HandTetOptions& o);

/// Bone constraints of the inner-surface vertices outside the swept region U (in_u, per
/// inner vertex) and of the nail vertices of the skin. outer_kind: the skin's input-style
/// face labels (kInputNail marks nails; without any, nails are found over the distal
/// phalanges). Tet vertex of surface vertex i: old_to_new[i] (outer first, then inner).
void attach_constraints(HandTets& r, const HandTetInputs& in, const HandTetOptions& o, const InnerSurface& inner,
                        const std::vector<char>& in_u, const std::vector<int>& old_to_new,
                        const Eigen::VectorXi& outer_kind);

/// Cell fields material, E_Pa, nu, density and the material table, by region.
void assign_materials(HandTets& r, const HandTetInputs& in, const HandTetOptions& o, const InnerSurface& inner);

/// Quality and count figures of the result into r.figures.
void summarise(HandTets& r, const rig::Skeleton& skeleton);

}  // namespace hand::tet::detail
