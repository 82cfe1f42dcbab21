#include "scene.h"

#include <algorithm>
#include <cmath>

namespace hand::phantom {

const char* tissue_name(int t) {
  static const char* names[] = {"background", "skin",       "fat",       "muscle",
                                "tendon",     "cortical",   "cancellous", "cartilage"};
  return t >= 0 && t < kTissueCount ? names[t] : "unknown";
}

Eigen::AlignedBox3d transform_box(const Eigen::Isometry3d& T, const Eigen::AlignedBox3d& box) {
  Eigen::AlignedBox3d out;
  for (int c = 0; c < 8; ++c) out.extend(T * box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c)));
  return out;
}

Scene::Scene(const Anatomy& anatomy, const std::vector<Eigen::Isometry3d>& pose) : A_(anatomy) {
  const std::size_t nb = A_.bones.size();
  to_local_.resize(nb);
  std::vector<Eigen::Isometry3d> to_world(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    to_world[b] = pose[b] * A_.bones[b].to_world;
    to_local_[b] = to_world[b].inverse();
  }
  // Cartilage spheres around every head that a child articulates with (long-bone parents).
  for (const auto& j : A_.skeleton.joints) {
    const BoneShape& parent = A_.bones[j.parent];
    if (parent.carpal) continue;
    joints_.push_back({j.parent, parent.head_center(), parent.head_radius + A_.joint_gap + 0.8});
  }

  bounds_.setEmpty();
  for (const auto& s : A_.soft) bounds_.extend(transform_box(to_world[s.bone], s.local_box()));
  for (std::size_t b = 0; b < nb; ++b) bounds_.extend(transform_box(to_world[b], A_.bones[b].local_box()));
  const double pad = A_.blend + 2.0;
  grid_origin_ = bounds_.min() - Eigen::Vector3d::Constant(pad);
  Eigen::Vector3d extent = bounds_.sizes() + Eigen::Vector3d::Constant(2 * pad);
  for (int a = 0; a < 3; ++a) grid_dims_[a] = std::max(1, static_cast<int>(std::ceil(extent[a] / cell_)));
  grid_.assign(static_cast<std::size_t>(grid_dims_.prod()), {});

  // Items in a fixed global order (bones, soft parts, tendons, joints), so that the smooth
  // union folds parts in the same order in every cell.
  for (std::size_t b = 0; b < nb; ++b) {
    Eigen::AlignedBox3d box = transform_box(to_world[b], A_.bones[b].local_box());
    box.min().array() -= 1.0;
    box.max().array() += 1.0;
    insert({kBone, static_cast<std::uint16_t>(b)}, box);
  }
  for (std::size_t s = 0; s < A_.soft.size(); ++s) {
    Eigen::AlignedBox3d box = transform_box(to_world[A_.soft[s].bone], A_.soft[s].local_box());
    box.min().array() -= pad;
    box.max().array() += pad;
    insert({kSoft, static_cast<std::uint16_t>(s)}, box);
  }
  for (std::size_t t = 0; t < A_.tendons.size(); ++t) {
    Eigen::AlignedBox3d box = transform_box(to_world[A_.tendons[t].bone], A_.tendons[t].local_box());
    box.min().array() -= 1.0;
    box.max().array() += 1.0;
    insert({kTendonPart, static_cast<std::uint16_t>(t)}, box);
  }
  for (std::size_t j = 0; j < joints_.size(); ++j) {
    Eigen::Vector3d c = to_world[joints_[j].bone] * joints_[j].local_center;
    Eigen::AlignedBox3d box(c, c);
    box.min().array() -= joints_[j].radius + 1.0;
    box.max().array() += joints_[j].radius + 1.0;
    insert({kJoint, static_cast<std::uint16_t>(j)}, box);
  }
}

void Scene::insert(const Item& item, const Eigen::AlignedBox3d& box) {
  Eigen::Vector3i lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::clamp(static_cast<int>(std::floor((box.min()[a] - grid_origin_[a]) / cell_)), 0, grid_dims_[a] - 1);
    hi[a] = std::clamp(static_cast<int>(std::floor((box.max()[a] - grid_origin_[a]) / cell_)), 0, grid_dims_[a] - 1);
  }
  for (int k = lo.z(); k <= hi.z(); ++k)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int i = lo.x(); i <= hi.x(); ++i)
        grid_[static_cast<std::size_t>(i) + grid_dims_.x() * (static_cast<std::size_t>(j) + grid_dims_.y() * k)]
            .push_back(item);
}

const std::vector<Scene::Item>& Scene::cell(const Eigen::Vector3d& p) const {
  Eigen::Vector3d q = (p - grid_origin_) / cell_;
  int i = static_cast<int>(std::floor(q.x())), j = static_cast<int>(std::floor(q.y())),
      k = static_cast<int>(std::floor(q.z()));
  if (i < 0 || j < 0 || k < 0 || i >= grid_dims_.x() || j >= grid_dims_.y() || k >= grid_dims_.z())
    return empty_;
  return grid_[static_cast<std::size_t>(i) + grid_dims_.x() * (static_cast<std::size_t>(j) + grid_dims_.y() * k)];
}

double Scene::bone_outer(int b, const Eigen::Vector3d& p) const {
  return A_.bones[b].outer(to_local_[b] * p);
}
double Scene::bone_cancellous(int b, const Eigen::Vector3d& p) const {
  return A_.bones[b].cancellous(to_local_[b] * p);
}
Eigen::AlignedBox3d Scene::bone_box(int b) const {
  return transform_box(to_local_[b].inverse(), A_.bones[b].local_box());
}

double Scene::skin(const Eigen::Vector3d& p) const {
  double f = 1e9;
  bool any = false;
  for (const Item& it : cell(p)) {
    if (it.kind != kSoft) continue;
    const SoftPart& s = A_.soft[it.index];
    double v = s.value(to_local_[s.bone] * p);
    f = any ? smooth_min(f, v, A_.blend) : v;
    any = true;
  }
  if (!any) {
    // Far from every part: a positive value that still grows away from the hand.
    return std::max(1.0, bounds_.exteriorDistance(p));
  }
  return f;
}

Sample Scene::sample(const Eigen::Vector3d& p) const {
  Sample s;
  double skin_f = 1e9, muscle_f = 1e9, tendon_f = 1e9, joint_f = 1e9, bone_f = 1e9, canc_f = 1e9;
  bool any_soft = false;
  double margin = 1e9;
  for (const Item& it : cell(p)) {
    switch (it.kind) {
      case kBone: {
        const BoneShape& b = A_.bones[it.index];
        Eigen::Vector3d l = to_local_[it.index] * p;
        double f = b.outer(l);
        margin = std::min(margin, std::abs(f));
        if (f < 0.5) {
          double c = b.cancellous(l);
          margin = std::min(margin, std::abs(c));
          if (f < 0 && f < bone_f) {
            bone_f = f;
            canc_f = c;
            s.bone = it.index;
          }
        }
        break;
      }
      case kSoft: {
        const SoftPart& part = A_.soft[it.index];
        double v = part.value(to_local_[part.bone] * p);
        skin_f = any_soft ? smooth_min(skin_f, v, A_.blend) : v;
        any_soft = true;
        if (part.muscle) muscle_f = std::min(muscle_f, v);
        break;
      }
      case kTendonPart: {
        const Tendon& t = A_.tendons[it.index];
        tendon_f = std::min(tendon_f, t.value(to_local_[t.bone] * p));
        break;
      }
      case kJoint: {
        const JointSphere& j = joints_[it.index];
        joint_f = std::min(joint_f, (to_local_[j.bone] * p - j.local_center).norm() - j.radius);
        break;
      }
    }
  }
  const double skin_t = A_.skin_thickness, fat_t = A_.fat_thickness;
  for (double v : {skin_f, skin_f + skin_t, tendon_f, joint_f}) margin = std::min(margin, std::abs(v));
  if (muscle_f < 1e8) margin = std::min({margin, std::abs(muscle_f), std::abs(skin_f + fat_t)});
  s.margin = margin;
  if (s.bone >= 0) {
    s.cancellous = canc_f < 0;
    s.tissue = s.cancellous ? kCancellous : kCortical;
  } else if (skin_f >= 0) {
    s.tissue = kBackground;
  } else if (tendon_f < 0) {
    s.tissue = kTendon;
  } else if (skin_f > -skin_t) {
    s.tissue = kSkin;
  } else if (joint_f < 0) {
    s.tissue = kCartilage;
  } else if (muscle_f < 0 && skin_f < -fat_t) {
    s.tissue = kMuscle;
  } else {
    s.tissue = kFat;
  }
  return s;
}

}  // namespace hand::phantom
