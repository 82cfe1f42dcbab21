// Neighbouring digits whose skins are one: the tissue between them tears when they part.
#include <Eigen/Dense>
#include <algorithm>

#include "hand/core/format.h"
#include "hand/tet/hand_tets.h"

namespace hand::tet {
namespace {

// One bone of a digit: from its joint's centre to the next joint's centre (or, for the last
// bone, to its farthest vertex along that direction).
struct Segment {
  int bone;
  Eigen::Vector3d from, to;
};

// The joint that moves `bone`, when the rig has it with DOFs; else -1.
int rig_joint_of_bone(const HandTetInputs& in, int bone) {
  const int j = in.skeleton.joint_of_child(bone);
  if (j < 0 || in.skeleton.joints[j].dofs.empty()) return -1;
  return in.rig.joint_index(in.skeleton.joints[j].name);
}

// A digit: the bone chain from a base bone down its only children while their joints flex.
std::vector<Segment> digit(const HandTetInputs& in, int base) {
  std::vector<Segment> out;
  for (int b = base; b >= 0;) {
    const int r = rig_joint_of_bone(in, b);
    if (r < 0 || in.bones[b].V.rows() == 0) break;
    const Eigen::Vector3d c = in.rig.joints[r].center;
    int next = -1;
    for (int k : in.skeleton.children(b))
      if (rig_joint_of_bone(in, k) >= 0) next = next < 0 ? k : -2;
    Eigen::Vector3d end;
    if (next >= 0) {
      end = in.rig.joints[rig_joint_of_bone(in, next)].center;
    } else {
      const Eigen::Vector3d dir = (in.bones[b].V.colwise().mean().transpose() - c).normalized();
      end = c + ((in.bones[b].V.rowwise() - c.transpose()) * dir).maxCoeff() * dir;
    }
    out.push_back({b, c, end});
    b = next;
  }
  return out;
}

// The digits: chains of three bones on flexing joints that end the skeleton (a finger's
// phalanges; the thumb's metacarpal and phalanges).
std::vector<std::vector<Segment>> digits(const HandTetInputs& in) {
  std::vector<std::vector<Segment>> out;
  for (int b = 0; b < static_cast<int>(in.skeleton.bones.size()); ++b) {
    std::vector<Segment> d = digit(in, b);
    if (d.size() == 3 && in.skeleton.children(d.back().bone).empty()) out.push_back(std::move(d));
  }
  return out;
}

}  // namespace

nlohmann::json joined_digits(const HandTetInputs& in, const mesh::MeshQuery& skin) {
  const double kNeighbourMm = 25, kWebFraction = 0.6;
  const std::vector<std::vector<Segment>> all = digits(in);
  nlohmann::json pairs = nlohmann::json::array();
  for (std::size_t i = 0; i < all.size(); ++i)
    for (std::size_t k = i + 1; k < all.size(); ++k) {
      const std::vector<Segment>& a = all[i];
      const std::vector<Segment>& b = all[k];
      if ((a[0].from - b[0].from).norm() > kNeighbourMm) continue;
      double joined_mm = 0, along = 0, fraction = 0;
      int segment = 0;
      bool inside = true;
      for (std::size_t s = 0; s < a.size() && inside; ++s) {
        const double length = (a[s].to - a[s].from).norm();
        for (int t = 1; t <= 10 && inside; ++t) {
          const double u = 0.1 * t;
          inside = skin.inside(0.5 * (a[s].from + u * (a[s].to - a[s].from) + b[s].from + u * (b[s].to - b[s].from)));
          if (inside) joined_mm = along + u * length, segment = static_cast<int>(s), fraction = u;
        }
        along += length;
      }
      const double first = (a[0].to - a[0].from).norm();
      pairs.push_back({{"digits", {in.skeleton.bones[a[0].bone].name, in.skeleton.bones[b[0].bone].name}},
                       {"joined_mm", joined_mm},
                       {"first_bone_mm", first},
                       {"to", in.skeleton.bones[a[segment].bone].name + " " + fixed(fraction, 1)},
                       {"beyond_web", joined_mm > kWebFraction * first}});
    }
  return pairs;
}

}  // namespace hand::tet
