#pragma once
// Inverse kinematics on the joint rig (Wang et al. 2019, section 7: "we can constrain both
// positions and orientations of the end effectors ... subject to biological limits"), the
// fingertip pads of the distal bones, and the thumb opposition sequence of the paper's Fig. 1.
#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::rig {

enum class IkTargetKind {
  kPoint,      ///< a point on `bone` reaches a world position
  kDirection,  ///< a direction on `bone` turns to a world direction
  kPair,       ///< a point on `bone` meets a point on `other_bone`, their directions opposed
};

/// One end-effector target. Points and directions on a bone are given in neutral world
/// coordinates (the bone at all angles 0); a bone at pose q carries them by its FK transform
/// M_b(q) (forward_kinematics), directions by its rotation R_b(q). Residuals (mm):
///   kPoint:     w   (M_b p - g)
///   kDirection: w_d L (R_b d - h)                 L = IkOptions::direction_scale_mm
///   kPair:      w   (M_A p_A - M_B p_B)  and  w_d L (R_A d_A + R_B d_B)
/// |R d - h| = 2 sin(theta/2) for an angle theta between them, so 1 degree costs about
/// L * 0.0175 mm. A term with weight 0 is left out (and out of the figures).
struct IkTarget {
  IkTargetKind kind = IkTargetKind::kPoint;
  std::string bone;                                           ///< bone A, by name
  Eigen::Vector3d point = Eigen::Vector3d::Zero();            ///< p on A (kPoint, kPair)
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();       ///< d on A (kDirection, kPair)
  Eigen::Vector3d goal_point = Eigen::Vector3d::Zero();       ///< g, world (kPoint)
  Eigen::Vector3d goal_direction = Eigen::Vector3d::UnitZ();  ///< h, world (kDirection)
  std::string other_bone;                                     ///< bone B (kPair)
  Eigen::Vector3d other_point = Eigen::Vector3d::Zero();      ///< p_B on B (kPair)
  Eigen::Vector3d other_direction = Eigen::Vector3d::UnitZ(); ///< d_B on B (kPair)
  double weight = 1;            ///< w: position residuals
  double direction_weight = 1;  ///< w_d: direction residuals
};

IkTarget point_target(const std::string& bone, const Eigen::Vector3d& point,
                      const Eigen::Vector3d& goal, double weight = 1);
IkTarget direction_target(const std::string& bone, const Eigen::Vector3d& direction,
                          const Eigen::Vector3d& goal, double weight = 1);
/// Pad-to-pad contact: p_A meets p_B, d_A anti-parallel to d_B (two outward pad normals).
IkTarget pair_target(const std::string& bone_a, const Eigen::Vector3d& point_a,
                     const Eigen::Vector3d& direction_a, const std::string& bone_b,
                     const Eigen::Vector3d& point_b, const Eigen::Vector3d& direction_b,
                     double weight = 1, double direction_weight = 1);

struct IkOptions {
  bool with_residuals = true;        ///< FK with the residuals x^, R^ of eq. 2 (else partial)
  Rigid root = Rigid::Identity();    ///< world transform of the root bone
  double direction_scale_mm = 20;    ///< L above
  /// lambda: a residual lambda (q_i - q0_i) (degrees) per DOF towards the start angles q0, so
  /// that redundant DOFs stay put (well posed) and a sequence warm-started from the previous
  /// frame stays temporally coherent. 0.01: 10 degrees weigh like 0.1 mm.
  double regularization = 0.01;
  std::vector<std::string> fixed;    ///< DOF names held at their start value
  /// Regularise towards these angles instead of the start (same rules as the start).
  std::optional<Angles> prior;
  int max_iterations = 100;
  double reach_tolerance_mm = 0.5;   ///< a position term is reached within this
  double reach_tolerance_deg = 1.0;  ///< a direction term is reached within this
};

/// Figures of one target at the solution (NaN for a term the target does not have).
struct IkTargetResult {
  double position_error_mm = 0;   ///< |M_b p - g| or the pair's gap |M_A p_A - M_B p_B|
  double direction_error_deg = 0; ///< angle(R_b d, h), or angle(R_A d_A, -R_B d_B)
  bool reached = false;           ///< every weighted term within the reach tolerances
};

struct IkSummary {
  bool converged = false;  ///< Ceres reported convergence (not the iteration limit)
  std::string message;     ///< Ceres' termination message
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;  ///< 1/2 sum of squared residuals (mm²)
  double max_position_error_mm = 0;         ///< over the weighted position terms
  double max_direction_error_deg = 0;       ///< over the weighted direction terms
  std::vector<IkTargetResult> targets;      ///< like the input targets
  bool all_reached = false;
  double seconds = 0;
};

/// The joint angles q (degrees, one per DOF of the rig's joints with DOFs, names as in
/// Skeleton::dof_names()) minimising
///   sum_targets |r_t(q)|^2 + lambda^2 sum_i (q_i - q0_i)^2,   lo_i <= q_i <= hi_i
/// with the bounds [lo, hi] = RigJoint::range_deg as Ceres parameter bounds, so no iterate
/// leaves them. The solve starts at `start` (missing names: 0; values outside the limits
/// clamped; names the rig does not use ignored); q0 = options.prior if set, else the start.
/// The Jacobian is by central differences of the joint motions
/// (RigJoint::motion) composed into the FK transforms of the bones below each joint.
/// @param[out] angles  every DOF of the rig, within its limits
/// Throws hand::Error for an unknown bone, a zero or non-finite direction, a non-finite point,
/// a negative weight, an unknown fixed DOF, or a rig that disagrees with the skeleton.
IkSummary inverse_kinematics(const Skeleton& skeleton, const Rig& rig,
                             const std::vector<IkTarget>& targets, const Angles& start,
                             const IkOptions& options, Angles& angles);

// ---------------------------------------------------------------------------------------
// Fingertip pads

struct FingertipPadOptions {
  double fraction = 0.75;  ///< where along the distal bone (0 base, 1 tip) the pad lies
  double band_mm = 1.5;    ///< half-width of the slab across the long axis searched there
  double pulp_mm = 0;      ///< moves the pad point out along its normal (soft tissue)
};

/// A fingertip pad in neutral world coordinates.
struct FingertipPad {
  std::string bone;               ///< dist1 .. dist5
  Eigen::Vector3d point;          ///< on the palmar surface (plus pulp_mm along the normal)
  Eigen::Vector3d normal;         ///< outward palmar unit normal
  Eigen::Vector3d long_axis;      ///< unit, from the joint towards the tip
  Eigen::Vector3d tip;            ///< the bone's farthest point along the long axis
  double length_mm = 0;           ///< extent of the bone along the long axis
};

/// For each distal bone dist1..dist5 present in the skeleton: long axis e by PCA of its
/// neutral mesh vertices, oriented away from its joint's centre C (e . (centroid - C) > 0);
/// palmar normal n = normalize(a x e) with a the joint's flexion axis (axis_a), made
/// orthogonal to e: positive flexion turns e towards a x e, i.e. palmar. The pad point is the
/// most palmar vertex (largest n . v) in the slab |e . v - s*| <= band_mm, s* at `fraction`
/// of the bone's extent along e, moved onto the bone's mid-plane (no lateral offset).
/// @param[in] bone_vertices  bone name -> #V by 3 neutral vertices (mm); only distal bones read
/// Throws hand::Error when a distal bone has no vertices (fewer than 4), no joint with DOFs,
/// or a flexion axis parallel to its long axis.
std::vector<FingertipPad> fingertip_pads(
    const Skeleton& skeleton, const Rig& rig,
    const std::map<std::string, Eigen::MatrixXd>& bone_vertices,
    const FingertipPadOptions& options = {});

// ---------------------------------------------------------------------------------------
// Thumb opposition (paper, Fig. 1)

struct OppositionOptions {
  double fps = 25;          ///< the paper's animations run at 25 FPS
  double duration_s = 10;   ///< the paper's opposition sequence is 10 s long
  std::vector<std::string> fingers = {"dist2", "dist3", "dist4", "dist5"};  ///< in turn
  bool release_between = true;  ///< back to the rest pose between two contacts
  Angles rest;                  ///< the rest pose at start and end (missing DOFs: 0)
  /// The pads' offset along their normals for the contact: the bone pads stop 2 pulp_mm
  /// apart, the pulp in between (FingertipPad::point is used as given plus this offset).
  double pulp_mm = 3;
  double direction_weight = 1;  ///< of the anti-parallel normals in the pair target
  /// Besides the rest pose, the previous contact and a flexed pose, each contact is solved
  /// from this many starts drawn uniformly within the limits of the DOFs that move either
  /// pad (the others at rest; a fixed seed, so the sequence is reproducible): the opposed
  /// pose has many local minima. With the pronated phantom thumb the pads end 17-65° from
  /// facing from the three starts alone, 8-28° from 48 more (2 mm phantom's truth rig).
  int random_starts = 48;
  IkOptions ik;
};

struct OppositionKeyframe {
  std::string finger;       ///< the finger's distal bone
  double time_s = 0;
  double gap_mm = 0;        ///< distance of the two (offset) pad points at the keyframe
  double normal_angle_deg = 0;  ///< angle between n_thumb and -n_finger
  bool reached = false;
  IkSummary ik;
};

struct OppositionSummary {
  std::vector<OppositionKeyframe> keyframes;  ///< the contact keyframes, in time order
  int frames = 0;
  bool all_reached = false;  ///< every contact keyframe reached
  double seconds = 0;
};

/// The thumb pad meets each finger pad in turn, pads anti-parallel (co-planar) at contact.
/// Keyframes, evenly spaced over [0, duration]: rest, contact(finger 1), [rest,]
/// contact(finger 2), ..., rest. A contact keyframe is the IK solution of one kPair target
/// (dist1 pad, finger pad) from the best of the starts (the rest pose, the previous contact,
/// every DOF a third of the way to its upper limit, and random_starts more), regularised
/// towards the rest pose. Contact
/// comes first: when the pads cannot both touch and face each other (a rig whose thumb cannot
/// pronate far enough), the pair is solved again with the normals weighted 0.1, so the gap
/// closes and the normals turn as far towards anti-parallel as the limits allow; the keyframe
/// reports both. Between keyframes k and k+1, every angle is
///   q(t) = q_k + s(u) (q_{k+1} - q_k),  s(u) = u^3 (10 - 15 u + 6 u^2)  (smootherstep)
/// with u the fraction of the interval: zero velocity and acceleration at every keyframe,
/// and every frame inside the (box) joint limits because both ends are.
/// @param[in]  pads    from fingertip_pads; must include dist1 and every finger in options
/// @param[out] frames  round(fps * duration) + 1 frames, frame i at time i / fps
/// Throws hand::Error for a missing pad, fps <= 0 or duration <= 0.
OppositionSummary opposition_sequence(const Skeleton& skeleton, const Rig& rig,
                                      const std::vector<FingertipPad>& pads,
                                      const OppositionOptions& options,
                                      std::vector<Angles>& frames);

}  // namespace hand::rig
