#pragma once
// Private to lib/tet: the steps of build_hand_tets after TetGen.
#include <vector>

#include "hand/tet/hand_tets.h"

namespace hand::tet::detail {

/// Bone constraints of the inner-surface vertices outside the swept region U (in_u, per
/// inner vertex) and of the nail vertices of the skin. outer_kind: the skin's input-style
/// face labels (kInputNail marks nails; without any, nails are found over the distal
/// phalanges). Tet vertex of surface vertex i: old_to_new[i] (outer first, then inner).
void attach_constraints(HandTets& r, const HandTetInputs& in, const HandTetOptions& o, const std::vector<char>& in_u,
                        const std::vector<int>& old_to_new, const Eigen::VectorXi& outer_kind);

/// Cell fields material, E_Pa, nu, density and the material table, by region.
void assign_materials(HandTets& r, const HandTetInputs& in, const HandTetOptions& o);

/// Quality and count figures of the result into r.figures.
void summarise(HandTets& r, const rig::Skeleton& skeleton);

}  // namespace hand::tet::detail
