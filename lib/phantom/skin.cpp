#include "skin.h"

#include <cmath>

#include "hand/mesh/implicit_mesh.h"

namespace hand::phantom {

TriMesh mesh_skin(const Scene& scene, double facet_mm) {
  mesh::ImplicitMeshOptions mo;
  mo.facet_size_mm = facet_mm;
  mo.approximation_mm = std::min(0.1, 0.15 * facet_mm);
  const Eigen::AlignedBox3d& b = scene.bounds();
  return mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return scene.skin(p); }, b.center(),
                             0.5 * b.diagonal().norm() + 8.0, mo);
}

Eigen::VectorXi crease_labels(const Anatomy& A, const TriMesh& skin) {
  const rig::Skeleton& S = A.skeleton;
  Eigen::VectorXi labels = Eigen::VectorXi::Zero(skin.F.rows());
  const int mc3 = S.bone_index("mc3"), mc1 = S.bone_index("mc1");
  const Eigen::Isometry3d palm = A.bones[mc3].to_world.inverse();
  const Eigen::Isometry3d thumb = A.bones[mc1].to_world.inverse();
  const double L3 = A.bones[mc3].length;
  for (int f = 0; f < skin.F.rows(); ++f) {
    Eigen::Vector3d a = skin.V.row(skin.F(f, 0)), b = skin.V.row(skin.F(f, 1)), c = skin.V.row(skin.F(f, 2));
    Eigen::Vector3d centroid = (a + b + c) / 3.0;
    // Finger and thumb joints: a 3 mm band across the palmar side at the joint centre.
    for (const auto& j : S.joints) {
      const BoneShape& parent = A.bones[j.parent];
      if (parent.carpal) continue;
      Eigen::Vector3d l = parent.to_world.inverse() * centroid;
      double along = l.y() - parent.head_center().y();
      double across = std::hypot(l.x(), l.z());
      if (std::abs(along) < 1.5 && l.z() < -2.0 && across < 14.0) labels[f] = 1;
    }
    if (labels[f]) continue;
    // Palm lines in the frame of the middle metacarpal (x ulnar, y distal, z dorsal).
    Eigen::Vector3d p = palm * centroid;
    if (p.z() > -4.0) continue;  // palmar side only
    double distal = L3 - 16.0 + 0.12 * p.x();   // distal palmar crease, ulnar three rays
    double proximal = L3 - 27.0 - 0.18 * p.x(); // proximal palmar crease, radial side
    if ((std::abs(p.y() - distal) < 1.0 && p.x() > -8 && p.x() < 26) ||
        (std::abs(p.y() - proximal) < 1.0 && p.x() > -24 && p.x() < 8))
      labels[f] = 2;
    // Thenar crease: around the thenar eminence, on the palm.
    Eigen::Vector3d q = thumb * centroid;
    double e = ellipsoid_value(q - Eigen::Vector3d(3, 16, -4), Eigen::Vector3d(11, 21, 10));
    if (std::abs(e - 1.0) < 0.8 && p.x() > -26 && p.x() < 0) labels[f] = 2;
  }
  return labels;
}

}  // namespace hand::phantom
