#pragma once
#include "anatomy.h"
#include "hand/io/mesh_io.h"
#include "scene.h"

namespace hand::phantom {

/// The skin surface of a posed hand, meshed by CGAL at `facet_mm`.
TriMesh mesh_skin(const Scene& scene, double facet_mm);

/// Per-face crease labels of the neutral skin: 1 on the palmar flexion creases of the finger
/// and thumb joints, 2 on the palm lines (distal and proximal palmar creases, thenar crease),
/// 0 elsewhere.
Eigen::VectorXi crease_labels(const Anatomy& anatomy, const TriMesh& skin);

}  // namespace hand::phantom
