#pragma once
// The synthetic hand's anatomy (private to the phantom module): bone shapes as implicit
// functions in each bone's local frame, their neutral placement, the soft-tissue parts that
// move with the bones, and the ground-truth joint rig.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/io/volume.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::phantom {

/// An ellipsoid added to a bone (smooth union) or carved from it (smooth difference), in the
/// bone's local frame: tubercles, hooks, articular facets, intercondylar grooves.
struct Blob {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();
  double blend = 1.5;  ///< smooth-union / difference width, mm
  bool carve = false;
};

/// A bone in its local frame: the long axis is +y from the base (y = 0) to the distal end
/// (y = length), +z dorsal, +x = y × z. Long bones: a base ellipsoid, a shaft bowed dorsally
/// (palmar-concave) with a rounded-triangular section (flat palmar face), and a head whose
/// centre is the joint centre of the next joint (a sphere, an ellipsoid for the distal tufts);
/// carpals: an ellipsoid centred at the origin. Both with blobs added or carved, so that no
/// bone maps onto itself under a rotation (rigid registration must be able to find it).
/// Mesh bones (hphantom --bones) are a sampled signed distance instead, in the same kind of
/// local frame, with length, widths and head measured from the mesh.
struct BoneShape {
  std::string name;
  bool carpal = false;
  double length = 0;                                   ///< long bones, mm
  Eigen::Vector3d base_radii = Eigen::Vector3d::Ones(); ///< base ellipsoid (x, y, z), mm
  double shaft_rx = 1, shaft_rz = 1;                   ///< shaft half-widths, mm
  double head_radius = 1;                              ///< head sphere, mm
  /// Tuft ellipsoid instead of the head sphere (distal phalanges: no joint beyond), mm; 0: none.
  Eigen::Vector3d tuft_radii = Eigen::Vector3d::Zero();
  double bow = 0;  ///< dorsal displacement of the shaft's middle, mm
  double tri = 0;  ///< section radius +tri dorsally and at the palmar corners, -tri mid-palmar, mm
  std::vector<Blob> blobs;
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();     ///< carpal ellipsoid, mm
  double cortex_shaft = 1.2, cortex_end = 0.6;         ///< cortical thickness, mm
  Eigen::Isometry3d to_world = Eigen::Isometry3d::Identity();  ///< local -> neutral world
  /// Mesh bones: signed distance (mm) to the mesh on an axis-aligned grid in the local frame
  /// (identity direction), interpolated trilinearly; null for procedural bones.
  std::shared_ptr<const Volume> sdf;
  Eigen::AlignedBox3d mesh_box;            ///< mesh bones: local box of the mesh's vertices
  Eigen::Vector3d mesh_head = Eigen::Vector3d::Zero();  ///< mesh bones: fitted head centre
  /// Mesh bones: (x, z) of the section centroid at y = 0, 1, 2, ... mm (the bone's midline).
  std::vector<Eigen::Vector2d> midline;

  /// Centre of the head sphere in the local frame.
  Eigen::Vector3d head_center() const {
    return sdf ? mesh_head : Eigen::Vector3d(0, length - head_radius, 0);
  }
  /// A point on the bone's midline at height y (inside the bone): the bowed shaft axis, or
  /// the mesh's section centroid.
  Eigen::Vector3d midline_point(double y) const;
  /// Signed function of the whole bone (< 0 inside), about a distance in mm near the surface.
  double outer(const Eigen::Vector3d& local) const;
  /// The same for the cancellous core: the bone shrunk by the cortical thickness there.
  double cancellous(const Eigen::Vector3d& local) const;
  /// Cortical thickness at a local point (thicker on the shaft than at the ends).
  double cortex(const Eigen::Vector3d& local) const;
  /// Local bounding box (min, max) of the whole bone.
  Eigen::AlignedBox3d local_box() const;
  /// Where the ray from the inside point `from` along the unit `dir` leaves the bone (local).
  Eigen::Vector3d exit_point(const Eigen::Vector3d& from, const Eigen::Vector3d& dir) const;

 private:
  double shaft(const Eigen::Vector3d& local) const;
};

/// Soft-tissue part attached to a bone: a capsule (segment + radius, elliptic section) or
/// an ellipsoid, in the bone's local frame. The skin is the smooth union of all parts.
struct SoftPart {
  int bone = -1;                  ///< index into Anatomy::bones
  bool ellipsoid = false;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();  ///< capsule ends
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();  ///< capsule: (rx, -, rz); ellipsoid: radii
  Eigen::Vector3d center = Eigen::Vector3d::Zero(); ///< ellipsoid centre
  bool muscle = false;            ///< the inside (deeper than the fat layer) is muscle
  double value(const Eigen::Vector3d& local) const;
  Eigen::AlignedBox3d local_box() const;
};

/// A tendon segment along one bone: a capsule in the bone's local frame.
struct Tendon {
  int bone = -1;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
  double rx = 1, rz = 1;
  double value(const Eigen::Vector3d& local) const;
  Eigen::AlignedBox3d local_box() const;
};

/// The whole neutral hand.
struct Anatomy {
  rig::Skeleton skeleton;
  std::vector<BoneShape> bones;   ///< indexed like skeleton.bones
  std::vector<SoftPart> soft;
  std::vector<Tendon> tendons;
  double skin_thickness = 1.5;    ///< mm
  double fat_thickness = 3.5;     ///< mm under the skin before muscle starts
  double blend = 5.0;             ///< mm: smooth-union width of the skin parts
  double joint_gap = 1.8;         ///< mm between articulating bones at rest
};

/// The default hand built procedurally on `skeleton` (which must be the default 27-bone
/// hand: bones are found by name). Lengths and widths are adult averages (see anatomy.cpp).
Anatomy build_anatomy(const rig::Skeleton& skeleton);

/// The hand with the bones of real meshes: `dir`/placement.json (README.md, "hphantom --bones")
/// gives each mesh's file, bone name (a skeleton name or a MyoHand name), scale and
/// placement. Each bone's local frame, length, widths and head come from its mesh; the soft
/// tissue and tendons are built around them as for the procedural hand. `figures` receives
/// the measured joint gaps and per-bone sizes. Throws hand::Error naming the file.
Anatomy build_mesh_anatomy(const rig::Skeleton& skeleton, const std::string& dir,
                           nlohmann::json* figures = nullptr);

/// Soft tissue (skin parts, muscle, fat) and tendons around the bones of `anatomy`, which
/// must be the default 27-bone hand with its bone shapes and frames set.
void add_soft_tissue(Anatomy& anatomy);

/// Spreads the fingers of the neutral pose: each finger's phalanges turned at its MP joint
/// (the metacarpal's head centre) about the metacarpal's dorsal axis, the index by `deg`
/// radially, the ring finger by `deg` and the little finger by 1.6 `deg` ulnarly, the middle
/// finger not at all. Their soft tissue moves with them. Before build_truth_rig.
void spread_fingers(Anatomy& anatomy, double deg);

/// Index of bone `name` in `skeleton`; throws hand::Error when it has none.
int required_bone(const rig::Skeleton& skeleton, const std::string& name);

/// Cortical thickness of a long bone by its kind (metacarpal, distal or other phalanx).
void set_long_bone_cortex(BoneShape& bone);

/// The ground-truth rig: per joint, axes tilted a few degrees off the bone frame, the centre
/// inside the parent's head, and quadratic residuals with 0.2-0.5 mm of translation and 1-2°
/// of rotation at the ends of the range; random parts drawn from `seed`.
rig::Rig build_truth_rig(const Anatomy& anatomy, unsigned seed);

/// Smooth minimum (polynomial, width k): equals min(a, b) when |a - b| >= k.
inline double smooth_min(double a, double b, double k) {
  double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

/// A bone frame: long axis (local +y) `dir`, dorsal (+z) `up` made orthogonal to it, base at
/// `origin`.
Eigen::Isometry3d bone_frame(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                             const Eigen::Vector3d& up);

/// Approximate signed distance to an axis-aligned ellipsoid (exact sign, distance near it).
double ellipsoid_value(const Eigen::Vector3d& p, const Eigen::Vector3d& radii);

}  // namespace hand::phantom
