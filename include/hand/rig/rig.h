#pragma once
// The joint rig of the paper (Wang et al. 2019, eq. 2): how a child bone moves relative to
// its parent as a function of the joint angles. Written by `hrig fit` to rig/rig.json and by
// hphantom to truth/rig.json (the ground truth); the file format is documented at rig_to_json.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/rig/skeleton.h"

namespace hand::rig {

/// A rigid motion X -> R X + t (world, mm).
using Rigid = Eigen::Isometry3d;

/// One residual component as a polynomial in the joint angles q (degrees):
/// 1 DOF: c0 + c1 q + c2 q²;  2 DOF: c0 + c1 q0 + c2 q1 + c3 q0² + c4 q0 q1 + c5 q1².
/// Outside the sampled box it is extended linearly with the tangent at the nearest box point
/// (the paper's end-tangent extrapolation):
///   f~(q) = f(qc) + grad f(qc) . (q - qc),  qc = q clamped to the box.
struct Quadratic {
  Eigen::VectorXd c;  ///< 3 (1 DOF) or 6 (2 DOF) coefficients; empty means zero
  /// @param[in] q    1 or 2 angles (degrees)
  /// @param[in] box  #q by 2 [min, max] of the sampled angles, or 0 rows: no extrapolation,
  ///                 f evaluated directly. A row with min > max leaves that angle unclamped.
  /// Throws hand::Error when the sizes of c, q and box disagree.
  double value(const Eigen::VectorXd& q, const Eigen::MatrixX2d& box) const;
};

/// One joint of the rig. Axes and centre are in the parent's neutral frame, which is the
/// neutral world frame: the pose transforms are world neutral -> pose, so the child's motion
/// relative to its parent is the identity at the neutral pose (all angles 0).
///
///   M_child_rel(q) X = Rres(q) R(q) (X - C) + C + xres(q)                      (eq. 2)
///   R(q) = Rot(a, q0)             (1 DOF)
///   R(q) = Rot(a, q0) Rot(b, q1)  (2 DOF: about a by q0, then about b' = Rot(a, q0) b by q1)
///   Rres(q) = Rz(g(q)) Ry(b(q)) Rx(a(q)) with residual Euler angles (degrees) about the
///   neutral world axes; xres(q) the residual translation (mm).
/// 0 DOF: M_child_rel = offset, a fixed rigid motion.
struct RigJoint {
  std::string name, parent, child;
  int dofs = 0;
  std::vector<std::string> dof_names;
  Eigen::Vector3d axis_a = Eigen::Vector3d::UnitX();
  Eigen::Vector3d axis_b = Eigen::Vector3d::UnitZ();  ///< 2 DOF only; orthogonal to axis_a
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::MatrixX2d range_deg;    ///< dofs by 2: allowed [min, max]
  Eigen::MatrixX2d sampled_deg;  ///< dofs by 2: where the residual polynomials were fitted
                                 ///< (0 rows: evaluate them without extrapolation)
  Quadratic residual_translation[3];  ///< mm, x y z
  Quadratic residual_rotation[3];     ///< degrees, Euler angles about x, y, z
  Rigid offset = Rigid::Identity();   ///< 0 DOF only

  /// The child's motion relative to the parent at angles q (dofs long, degrees);
  /// with_residuals = false gives the partial model (Rres = I, xres = 0).
  /// Throws hand::Error naming the joint when q is not dofs long (or the residual sizes are
  /// inconsistent, which only a rig built in code can be).
  Rigid motion(const Eigen::VectorXd& q, bool with_residuals = true) const;
  /// R(q) only (no residuals, no centre); the identity for 0 DOF. Throws like motion().
  Eigen::Matrix3d rotation(const Eigen::VectorXd& q) const;
};

/// The largest residual of a joint over a box of angles (#dofs by 2; a grid of `samples`
/// values per DOF, ends included): the norm of the translation (mm) and the angle of the
/// rotation (degrees). Zero for 0 DOF.
struct ResidualExtent {
  double mm = 0, deg = 0;
};
ResidualExtent residual_extent(const RigJoint& joint, const Eigen::MatrixX2d& box, int samples = 21);

/// A RigJoint with a skeleton joint's name, bones, DOF names and ranges (range_deg; no
/// sampled range), and identity geometry: the starting point of every rig built in code.
RigJoint rig_joint_of(const Skeleton& skeleton, const Joint& joint);

/// A whole rig: one RigJoint per skeleton joint (by name), and the model it was fitted as.
struct Rig {
  std::string model = "full";  ///< "full" (eq. 2), "partial" (no residuals) or "naive"
  std::vector<RigJoint> joints;
  int joint_index(const std::string& name) const;  ///< -1 if absent
};

/// Joint angles of one pose: DOF name -> degrees; missing DOFs are 0.
using Angles = std::map<std::string, double>;

/// World transform (neutral -> pose) of every bone (indexed like skeleton.bones): the root
/// gets `root`; a child gets parent * joint motion; a bone without a joint gets its parent's.
/// A joint's angles are looked up in `angles` by its rig dof_names (missing: 0; names the rig
/// does not use are ignored).
/// Throws hand::Error when the rig lacks a joint of the skeleton ("rig has no joint 'NAME'"),
/// or a rig joint disagrees with the skeleton's in DOF count or parent/child bone names.
std::vector<Rigid> forward_kinematics(const Skeleton& skeleton, const Rig& rig,
                                      const Angles& angles, const Rigid& root = Rigid::Identity(),
                                      bool with_residuals = true);

/// forward_kinematics relative to the rig's own zero pose: bone b gets FK(q)_b FK(0)_b^-1, the
/// identity at all angles 0 also where a fitted rig's residuals (or 0-DOF offsets) are not zero
/// there. What moves the neutral pose's bones, tets and skin (hsim, hskin, hview): they were
/// built where the bones lie at the neutral scan, which a rig fitted over many poses misses by
/// its fit error (measured: up to 5.2 mm and 16 degrees at a distal phalanx of a 1.2 mm subject,
/// whose rest frame the springs then pulled with 2200 N). Throws like forward_kinematics.
std::vector<Rigid> neutral_kinematics(const Skeleton& skeleton, const Rig& rig, const Angles& angles);

/// The largest distance (mm) any of `points` (neutral world) of bone b is moved by the rig at
/// all angles 0, over the bones; `bone` gets the index of that bone (-1 when none moves).
double zero_pose_offset(const std::vector<Rigid>& zero, const std::vector<Eigen::MatrixXd>& points, int& bone);

/// Rotation about a unit axis by an angle in degrees.
Eigen::Matrix3d axis_rotation(const Eigen::Vector3d& axis, double degrees);
/// Rz(z) Ry(y) Rx(x), degrees.
Eigen::Matrix3d euler_xyz(const Eigen::Vector3d& degrees);
/// The inverse of euler_xyz (angles in (-180, 180], the middle one in [-90, 90]).
Eigen::Vector3d to_euler_xyz(const Eigen::Matrix3d& R);

/// rig.json, doubles at full (round-trip) precision:
///   {"format": "mrihand-rig", "version": 1, "model": "full",
///    "joints": [{"name": "mp2", "parent": "mc2", "child": "prox2", "dofs": 2,
///                "dof_names": ["mp2_flex", "mp2_abd"],
///                "axes": [[ax, ay, az], [bx, by, bz]],   (dofs entries)
///                "center": [x, y, z],                     (1 and 2 DOF)
///                "range_deg": [[min, max], ...], "sampled_range_deg": [[min, max], ...],
///                "residual": {"translation_mm": [[c...], [c...], [c...]],     (1 and 2 DOF)
///                             "rotation_euler_deg": [[c...], [c...], [c...]]},
///                "offset": {"rotation": [w, x, y, z], "translation": [x, y, z]}  (0 DOF)
///               }, ...]}
/// A 0-DOF joint has empty dof_names, axes and ranges; each coefficient array holds 3 (1 DOF)
/// or 6 (2 DOF) numbers, or none (a zero residual).
nlohmann::json rig_to_json(const Rig& rig);
/// Builds and validates a rig; `what` names the source in errors, which read
/// "WHAT: joint 'NAME': ...". Required: format, version 1, joints; per joint name, parent,
/// child, dofs (0, 1 or 2); for 1 and 2 DOF also dof_names, axes, center, range_deg (min <
/// max), sampled_range_deg ([] or min <= max); for 0 DOF offset. Optional: model ("full",
/// "partial" or "naive"; default "full"), residual (absent: zero; not allowed for 0 DOF).
/// Rejects: axes or quaternions more than 1e-3 from unit length (closer ones are normalised),
/// 2-DOF axes with |a . b| > 1e-3, wrong counts of entries or coefficients, non-finite
/// numbers, duplicate joint names, DOF names or child bones.
Rig rig_from_json(const nlohmann::json& j, const std::string& what);
Rig load_rig(const std::string& path);
/// load_rig, then checks that the rig drives `skeleton` (a joint for each of its joints, with
/// the same bones and DOFs); throws hand::Error(path, "... (rig and skeleton do not match)").
Rig load_rig(const std::string& path, const Skeleton& skeleton);
/// Validates like rig_from_json first, so that it never writes a file load_rig would refuse.
void save_rig(const std::string& path, const Rig& rig);

/// transforms.json: pose name -> bone name -> transform (+ optional per-bone figures).
struct PoseTransforms {
  std::map<std::string, std::map<std::string, Rigid>> poses;
  /// Per pose and bone, a JSON object of the entry's other keys (ICP errors and the like);
  /// only bones that have some are listed. Keys "rotation" and "translation" are ignored.
  std::map<std::string, std::map<std::string, nlohmann::json>> figures;
};
/// {"poses": {"pNN": {"<bone>": {"rotation": [w,x,y,z], "translation": [x,y,z], ...}}}};
/// a neutral point X maps to R X + t. Throws hand::Error naming the pose and bone for a
/// missing or non-finite value or a quaternion more than 1e-3 from unit length (closer ones
/// are normalised).
PoseTransforms load_transforms(const std::string& path);
/// Writes quaternions with w >= 0. Throws hand::Error for a non-finite transform or for
/// figures of a bone that has no transform.
void save_transforms(const std::string& path, const PoseTransforms& transforms);

}  // namespace hand::rig
