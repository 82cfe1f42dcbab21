#pragma once
// A synthetic three-bone finger inside a capsule of skin, with a rig: the smallest input on
// which every step of htet's stage does its real work.
#include <nlohmann/json.hpp>

#include "hand/mesh/implicit_mesh.h"
#include "hand/tet/hand_tets.h"

namespace hand::test {

inline double capsule(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  const Eigen::Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm() - r;
}

inline TriMesh capsule_mesh(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, double facet) {
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = facet;
  o.approximation_mm = 0.1 * facet;
  return mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return capsule(p, a, b, r); }, 0.5 * (a + b),
                             0.5 * (b - a).norm() + r + 2, o);
}

/// carpal (sphere r 3 at y = -40), meta (y -34..3, head centre (0, -1, 0)), prox (y 4..43.5):
/// a 1 mm gap at the "mp" joint (1 DOF about x, -10..90 degrees, flexion towards +z), a 0-DOF
/// "cmc" joint; skin a capsule of radius 9 from y = -49 to 54.
inline tet::HandTetInputs finger_inputs(double skin_facet = 0.8) {
  tet::HandTetInputs in;
  in.skeleton = rig::skeleton_from_json(
      nlohmann::json::parse(R"({"name": "finger", "bones": [
        {"name": "carpal", "label": 2, "parent": null},
        {"name": "meta", "label": 3, "parent": "carpal"},
        {"name": "prox", "label": 4, "parent": "meta"}],
       "joints": [
        {"name": "cmc", "parent": "carpal", "child": "meta", "dofs": 0, "dof_names": [], "range_deg": []},
        {"name": "mp", "parent": "meta", "child": "prox", "dofs": 1, "dof_names": ["mp_flex"],
         "range_deg": [[-10, 90]]}]})"),
      "finger");
  in.rig.joints.push_back(rig::rig_joint_of(in.skeleton, in.skeleton.joints[0]));
  rig::RigJoint mp = rig::rig_joint_of(in.skeleton, in.skeleton.joints[1]);
  mp.axis_a = Eigen::Vector3d::UnitX();
  mp.center = Eigen::Vector3d(0, -1, 0);
  in.rig.joints.push_back(mp);
  in.skin = capsule_mesh({0, -40, 0}, {0, 45, 0}, 9, skin_facet);
  in.bones = {capsule_mesh({0, -40, 0}, {0, -40.01, 0}, 3, 0.5), capsule_mesh({0, -30, 0}, {0, -1, 0}, 4, 0.5),
              capsule_mesh({0, 7.5, 0}, {0, 40, 0}, 3.5, 0.5)};
  in.skin_path = "finger skin";
  in.bones_dir = "finger bones";
  in.rig_path = "finger rig";
  return in;
}

}  // namespace hand::test
