#pragma once
// The synthetic hand in one pose: every part placed by its bone's pose transform, with a
// uniform grid of candidate parts so that evaluating a point costs a few parts, not all.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "anatomy.h"

namespace hand::phantom {

/// Tissue classes of the phantom (truth/tissue maps use these ids).
enum Tissue : std::uint8_t {
  kBackground = 0,  ///< outside the hand: the mold, almost no signal
  kSkin = 1,
  kFat = 2,
  kMuscle = 3,
  kTendon = 4,
  kCortical = 5,
  kCancellous = 6,
  kCartilage = 7,  ///< joint gaps: cartilage and synovial fluid
  kTissueCount = 8
};
const char* tissue_name(int tissue);

/// What is at one point.
struct Sample {
  Tissue tissue = kBackground;
  int bone = -1;           ///< the bone whose (full) inside holds the point, or -1
  bool cancellous = false; ///< inside that bone's cancellous core
  double margin = 1e9;     ///< distance (about mm) to the nearest tissue boundary
};

class Scene {
 public:
  /// @param[in] anatomy  the neutral hand
  /// @param[in] pose     per bone (like anatomy.bones) world transform neutral -> pose
  Scene(const Anatomy& anatomy, const std::vector<Eigen::Isometry3d>& pose);

  Sample sample(const Eigen::Vector3d& p) const;
  /// The skin surface's implicit function (< 0 inside the hand), about mm near it.
  double skin(const Eigen::Vector3d& p) const;
  /// One bone's full and cancellous functions at a world point.
  double bone_outer(int bone, const Eigen::Vector3d& p) const;
  double bone_cancellous(int bone, const Eigen::Vector3d& p) const;
  /// A box that holds the whole hand (conservative).
  const Eigen::AlignedBox3d& bounds() const { return bounds_; }
  /// World box of one bone.
  Eigen::AlignedBox3d bone_box(int bone) const;
  const Anatomy& anatomy() const { return A_; }
  /// World -> bone-local (neutral bone frame) transform of bone b.
  const Eigen::Isometry3d& to_local(int b) const { return to_local_[b]; }
  /// World position of the centre of the parent's head for each joint between long bones
  /// (the cartilage spheres), with their radii.
  struct JointSphere {
    int bone;
    Eigen::Vector3d local_center;
    double radius;
  };
  const std::vector<JointSphere>& joint_spheres() const { return joints_; }

 private:
  enum Kind : std::uint8_t { kBone, kSoft, kTendonPart, kJoint };
  struct Item {
    Kind kind;
    std::uint16_t index;
  };
  const std::vector<Item>& cell(const Eigen::Vector3d& p) const;
  void insert(const Item& item, const Eigen::AlignedBox3d& world_box);

  const Anatomy& A_;
  std::vector<Eigen::Isometry3d> to_local_;  ///< world -> neutral bone-local, per bone
  std::vector<JointSphere> joints_;
  Eigen::AlignedBox3d bounds_;
  double cell_ = 4.0;
  Eigen::Vector3d grid_origin_;
  Eigen::Vector3i grid_dims_;
  std::vector<std::vector<Item>> grid_;
  std::vector<Item> empty_;
};

/// World box of a local box under a rigid transform.
Eigen::AlignedBox3d transform_box(const Eigen::Isometry3d& T, const Eigen::AlignedBox3d& box);

}  // namespace hand::phantom
