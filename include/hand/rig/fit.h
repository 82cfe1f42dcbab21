#pragma once
// Fitting the joint rig to measured bone motion (Wang et al. 2019, section 3.3; PAPER.md
// stage 3): per joint, the child's motion relative to its parent in every pose gives a
// rotation axis (or two) and angles (eqs. 1, 4, 5), a centre (eq. 3) and residual functions
// (eq. 2), fitted with Ceres instead of the paper's IPOPT. Also the paper's baseline, the
// "naive" rig, and the errors of its Table 1.
#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::rig {

/// The relative motions of one joint: per pose, the child's transform in its parent's frame,
///   M_i = P_i^-1 C_i   (P_i, C_i: world neutral -> pose of parent and child),
/// which maps a neutral point X to R_i X + x_i. All in the neutral world frame (mm).
struct JointSamples {
  std::vector<std::string> poses;
  std::vector<Rigid> motions;
  int neutral = -1;  ///< index of the neutral pose (its angles are held at 0), or -1
};

/// The joint-axis fit of eqs. (1), (4), (5). With p_i the unit quaternion of R_i (w >= 0):
///   1 DOF:  max_{a, phi_i} sum_i p_i . (cos(phi_i/2), sin(phi_i/2) a),   |a| = 1      (1)
///   2 DOF:  max_{a, b, phi_i, theta_i} sum_i p_i . (r(a, phi_i) r(b, theta_i)),
///           |a| = |b| = 1, a . b = 0                                                 (4, 5)
/// (rotating about a by phi, then about b' = r(a, phi) b by theta). Since |p - r|^2 =
/// 2 - 2 p . r for unit quaternions, Ceres minimises sum_i |r_i - p_i|^2, which is the same
/// objective; a lives on the unit sphere, and in 2 DOF (a, b) are the first two columns of a
/// rotation on the unit-quaternion manifold, so they stay exactly orthonormal.
struct AxisFitOptions {
  int random_starts = 4;    ///< seeded random starts besides the data-driven ones
  int max_iterations = 200;
  unsigned seed = 1;
};

struct AxisFit {
  Eigen::Vector3d axis_a = Eigen::Vector3d::UnitX();
  Eigen::Vector3d axis_b = Eigen::Vector3d::UnitZ();  ///< 2 DOF only
  Eigen::MatrixXd angles_deg;  ///< #poses by dofs
  double cost = 0;             ///< sum_i |r_i - p_i|^2 at the optimum (0 = exact)
  int iterations = 0;          ///< Ceres iterations of the best start
  int starts = 0;              ///< starts tried
};

/// Fits the axes and per-pose angles of a 1- or 2-DOF joint. The neutral pose's angles are
/// held at 0. Axis signs are not normalised here (see fit_rig).
/// Throws hand::Error for dofs other than 1 or 2 or fewer than 2 poses.
AxisFit fit_axes(const JointSamples& samples, int dofs, const AxisFitOptions& options = {});
/// The same from one given start (axes a, b; b is ignored for 1 DOF) only.
AxisFit fit_axes(const JointSamples& samples, int dofs, const AxisFitOptions& options,
                 const Eigen::Vector3d& start_a, const Eigen::Vector3d& start_b);

/// The angles (degrees) that best explain one relative rotation with the joint's axes held
/// fixed: eq. (1) or (4) for a single pose. Used for held-out poses and the naive rig.
Eigen::VectorXd joint_angles(const RigJoint& joint, const Eigen::Matrix3d& R);

/// The centre of rotation by least squares, eq. (3):
///   C = argmin_C sum_i |x_i + (R_i - I) C|^2.
/// Directions the motions do not determine are taken from `reference`: for 1 DOF the
/// component along the axis (C is then the point of the fitted axis line nearest
/// `reference`); for 2 DOF every eigen-direction of sum (R_i - I)^T (R_i - I) whose eigenvalue
/// is below 1e-6 of the largest.
Eigen::Vector3d fit_center(const JointSamples& samples, int dofs, const Eigen::Vector3d& axis_a,
                           const Eigen::Vector3d& reference);

/// Residual functions of eq. (2) from the samples at the fitted angles q_i:
///   x^_i = x_i + (R_i - I) C,   R^_i = R_i R(q_i)^T as Euler angles (euler_xyz, degrees);
/// each of the 6 components fitted by least squares with a quadratic in q (1 DOF: 3
/// coefficients; 2 DOF: the full quadratic, 6), lowering the degree when there are too few
/// distinct samples. Sets joint.residual_* and joint.sampled_deg (the box of the q_i).
void fit_residuals(const JointSamples& samples, const Eigen::MatrixXd& angles_deg,
                   RigJoint& joint);

/// Errors of the rig's prediction against the samples at the given angles, as in the paper's
/// Table 1: rotation error angle(R_pred^T R_i) in degrees, and translation error
/// |M_pred(C) - M_i(C)| in mm, the displacement error at the joint centre C (the point
/// eq. 2's residual translation x^ is measured at). FM: full model, PM: partial (R^ = I,
/// x^ = 0). Means over the samples.
struct JointErrors {
  double fm_rot_deg = 0, pm_rot_deg = 0, fm_trans_mm = 0, pm_trans_mm = 0;
  double fm_rot_max_deg = 0, fm_trans_max_mm = 0;
  int poses = 0;
};
JointErrors joint_errors(const RigJoint& joint, const JointSamples& samples,
                         const Eigen::MatrixXd& angles_deg);

struct FitOptions {
  AxisFitOptions axes;
  /// Ranges of motion: false: the skeleton's (biological limits); true: the fitted angles'
  /// span widened by range_margin_deg on both sides.
  bool ranges_from_data = false;
  double range_margin_deg = 10;
  bool leave_one_out = true;  ///< also predict every non-neutral pose from a fit without it
  std::string neutral_pose = "p00";
};

/// Per joint with DOFs: how well it was fitted.
struct JointFitReport {
  std::string joint;
  int dofs = 0;
  AxisFit axes;
  JointErrors errors;        ///< fit poses, fitted angles
  JointErrors loo;           ///< each non-neutral pose predicted from the other poses (poses = 0: not run)
  std::vector<std::string> poses;
};

struct FitSummary {
  std::vector<JointFitReport> joints;  ///< joints with DOFs, skeleton order
  JointErrors average, loo_average;    ///< means of the per-joint means
  std::map<std::string, Angles> angles;  ///< per pose, the fitted angles of every DOF it has
  std::vector<std::string> warnings;     ///< skipped bone poses and the like
  double seconds = 0;
};

/// Neutral geometry of the bones, used for sign conventions, the along-axis centre component
/// and the naive rig: per bone (skeleton order) its neutral centroid; `have` false when the
/// bone's mesh is missing.
struct BoneGeometry {
  std::vector<Eigen::Vector3d> centroid;
  std::vector<bool> have;
  /// Per bone its neutral vertices (#V by 3), empty when missing; only the naive rig needs them.
  std::vector<Eigen::MatrixXd> vertices;
};
BoneGeometry bone_geometry(const std::vector<Eigen::MatrixXd>& vertices);

/// The whole rig from per-pose bone transforms (transforms.json). For each joint the samples
/// are the poses in which parent and child both have a transform not flagged "failed" in its
/// figures. 1 and 2 DOF: fit_axes, then axis signs chosen so that the angles lie in the
/// skeleton's range of motion as far as possible (a) and, for 2 DOF, b points along d x a
/// with d the child's direction from the centre (the dorsal side when flexion is positive);
/// centre (eq. 3) with the child's centroid as reference; residuals. 0 DOF: the rigid offset
/// is the mean of the samples (chordal quaternion mean, mean translation).
/// Throws hand::Error naming the joint when fewer poses than it needs (1 DOF: 3, 2 DOF: 4,
/// 0 DOF: 1) have both its bones.
Rig fit_rig(const Skeleton& skeleton, const PoseTransforms& transforms,
            const BoneGeometry& geometry, const FitOptions& options = {},
            FitSummary* summary = nullptr);

/// The paper's non-anatomical baseline (its section 6): each pivot at the parent's bone-head
/// centre (the centroid of the parent's vertices in the 15% of its extent nearest the child,
/// along the parent -> child centroid direction) and the axes from the child's principal
/// directions (flexion: the middle one, abduction: the smallest), signs as in fit_rig; angles
/// per pose by joint_angles; no residuals; model "naive". Needs every jointed bone's vertices
/// in `geometry`. The summary's errors are those of that model (FM = PM).
Rig naive_rig(const Skeleton& skeleton, const PoseTransforms& transforms,
              const BoneGeometry& geometry, const FitOptions& options = {},
              FitSummary* summary = nullptr);

/// The samples of one skeleton joint from transforms (see fit_rig); `skipped` gets a line per
/// bone pose left out for a "failed" flag.
JointSamples joint_samples(const Skeleton& skeleton, const Joint& joint,
                           const PoseTransforms& transforms, const std::string& neutral_pose,
                           std::vector<std::string>* skipped = nullptr);

/// Table 1 as text (joint, FMR, PMR, FMx, PMx, then the average) and as CSV with the header
/// `joint,FMR,PMR,FMx,PMx`; loo = true gives the leave-one-pose-out figures instead.
std::string report_table(const FitSummary& summary, bool loo = false);
std::string report_csv(const FitSummary& summary, bool loo = false);

}  // namespace hand::rig
