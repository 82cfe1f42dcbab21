// Automatic skin creases and dorsal directions from the rig (issue 13: nobody paints them).
#include <Eigen/Dense>
#include <cmath>
#include <memory>

#include "hand/mesh/mesh_query.h"
#include "face_geometry.h"
#include "hand/tet/hand_tets.h"
#include "steps.h"

namespace hand::tet {
namespace {

using detail::face_centroid;
using detail::face_normal;

Eigen::Vector3d centroid(const TriMesh& m) {
  return m.V.colwise().mean().transpose();
}



// A flexing joint's frame: centre, unit direction to the child (across the flexion axis),
// and the palmar direction, where positive flexion moves the child.
struct JointFrame {
  bool valid = false;
  Eigen::Vector3d c, along, palmar;
};

JointFrame joint_frame(const rig::RigJoint& rj, const TriMesh& child) {
  JointFrame f;
  if (rj.dofs == 0 || child.V.rows() == 0) return f;
  const Eigen::Vector3d a = rj.axis_a.normalized();
  Eigen::Vector3d d = centroid(child) - rj.center;
  d -= d.dot(a) * a;
  if (!(d.norm() > 1e-6)) return f;
  f.valid = true;
  f.c = rj.center;
  f.along = d.normalized();
  f.palmar = a.cross(f.along).normalized();
  return f;
}

// Index of the bone whose mesh is nearest to p: one tree over all bones' faces.
struct NearestBone {
  std::vector<int> bone_of_face;
  std::unique_ptr<mesh::MeshQuery> q;
  explicit NearestBone(const std::vector<TriMesh>& bones) {
    Eigen::Index nv = 0, nf = 0;
    for (const TriMesh& b : bones) nv += b.V.rows(), nf += b.F.rows();
    Eigen::MatrixXd V(nv, 3);
    Eigen::MatrixXi F(nf, 3);
    nv = nf = 0;
    for (std::size_t b = 0; b < bones.size(); ++b) {
      V.middleRows(nv, bones[b].V.rows()) = bones[b].V;
      F.middleRows(nf, bones[b].F.rows()) = bones[b].F.array() + static_cast<int>(nv);
      bone_of_face.insert(bone_of_face.end(), bones[b].F.rows(), static_cast<int>(b));
      nv += bones[b].V.rows();
      nf += bones[b].F.rows();
    }
    q = std::make_unique<mesh::MeshQuery>(V, F, "bones");
  }
  int operator()(const Eigen::Vector3d& p) const { return bone_of_face[q->closest(p).face]; }
};

bool is_finger_joint(const rig::Skeleton& S, const rig::Joint& j) {
  // MP, PIP, DIP and thumb joints: the parent is not a carpal (it has a joint of its own).
  return !j.dofs.empty() && S.joint_of_child(j.parent) >= 0;
}

}  // namespace

std::vector<Eigen::Vector3d> dorsal_directions(const std::vector<TriMesh>& bones, const rig::Skeleton& S,
                                               const rig::Rig& rig) {
  const int n = static_cast<int>(S.bones.size());
  std::vector<Eigen::Vector3d> own(n, Eigen::Vector3d::Zero());
  for (const auto& j : S.joints) {
    const int r = rig.joint_index(j.name);
    if (r < 0) continue;
    const JointFrame f = joint_frame(rig.joints[r], bones[j.child]);
    if (f.valid) own[j.child] = -f.palmar;
  }
  Eigen::Vector3d hand = Eigen::Vector3d::Zero();
  for (const char* mp : {"mp2", "mp3", "mp4", "mp5"}) {
    const int j = S.joint_index(mp);
    if (j >= 0) hand += own[S.joints[j].child];
  }
  if (!(hand.norm() > 0))
    for (const auto& d : own) hand += d;
  if (hand.norm() > 0) hand.normalize();
  std::vector<Eigen::Vector3d> out(n);
  for (int b = 0; b < n; ++b) {
    Eigen::Vector3d d = own[b];
    if (!(d.norm() > 0))
      for (int c : S.children(b)) d += own[c];
    out[b] = d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : hand;
  }
  return out;
}

Eigen::VectorXi auto_creases(const TriMesh& skin, const std::vector<TriMesh>& bones, const rig::Skeleton& S,
                             const rig::Rig& rig, double band_mm) {
  Eigen::VectorXi labels = Eigen::VectorXi::Zero(skin.F.rows());
  const NearestBone nearest(bones);
  struct Band {
    JointFrame f;
    int parent, child;
    double offset, half;  // band centre along -f.along (proximal), half width
    int label;
  };
  std::vector<Band> bandsv;
  for (const auto& j : S.joints) {
    const int r = rig.joint_index(j.name);
    if (r < 0 || !is_finger_joint(S, j)) continue;
    const JointFrame f = joint_frame(rig.joints[r], bones[j.child]);
    if (!f.valid) continue;
    bandsv.push_back({f, j.parent, j.child, 0.0, band_mm / 2, kInputCrease});
    // Palm lines over metacarpals II-V: distal at 0.25, proximal at 0.42 of their length.
    const std::string& mc = S.bones[j.parent].name;
    if ((mc == "mc2" || mc == "mc3" || mc == "mc4" || mc == "mc5") && bones[j.parent].V.rows() > 0) {
      const Eigen::VectorXd t = (bones[j.parent].V.rowwise() - f.c.transpose()) * f.along;
      const double length = -t.minCoeff();
      for (double frac : {0.25, 0.42})
        bandsv.push_back({f, j.parent, j.parent, frac * length, 1.0, kInputPalm});
    }
  }
  for (Eigen::Index fi = 0; fi < skin.F.rows(); ++fi) {
    const Eigen::Vector3d y = face_centroid(skin, fi), n = face_normal(skin, fi);
    int near = -2;
    for (const Band& b : bandsv) {
      const Eigen::Vector3d r = y - b.f.c;
      const double along = r.dot(b.f.along) + b.offset;
      if (std::abs(along) > b.half || r.dot(b.f.palmar) < 2.0 || n.dot(b.f.palmar) < 0.3) continue;
      if (near == -2) near = nearest(y);
      if (near != b.parent && near != b.child) continue;
      labels[fi] = b.label;
      break;
    }
  }
  return labels;
}

std::vector<char> detail::flexion_released(const TriMesh& inner, const HandTetInputs& in, const HandTetOptions& o) {
  std::vector<char> out(inner.V.rows(), 0);
  if (!(o.flexion_release_mm > 0)) return out;
  const rig::Skeleton& S = in.skeleton;
  for (const auto& j : S.joints) {
    const int r = in.rig.joint_index(j.name);
    if (r < 0 || j.dofs.empty()) continue;
    const rig::RigJoint& rj = in.rig.joints[r];
    JointFrame f = joint_frame(rj, in.bones[j.child]);
    if (!f.valid || rj.range_deg.rows() == 0) continue;
    // f.palmar is where positive flexion moves the child; a joint that flexes mostly the
    // other way closes on the other side.
    if (-rj.range_deg(0, 0) > rj.range_deg(0, 1)) f.palmar = -f.palmar;
    for (Eigen::Index k = 0; k < inner.V.rows(); ++k) {
      const Eigen::Vector3d x = inner.V.row(k).transpose() - f.c;
      if (x.norm() < o.flexion_release_mm && x.dot(f.palmar) > 0) out[k] = 1;
    }
  }
  return out;
}

}  // namespace hand::tet
