#pragma once
// Intensity refinement of a bone's rigid motion (beyond the paper, issue 5): after surface
// ICP, the neutral scan's voxels around the bone are matched to the pose scan directly, so
// the segmentation's per-pose noise no longer limits the registration.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "hand/io/volume.h"

namespace hand::reg {

struct ImageRefineOptions {
  /// The region: voxels of the bone's neutral label at most inner_mm inside its boundary,
  /// and outside voxels at most outer_mm from it (the cortical shell and the soft tissue
  /// just beyond it carry the edges; the deep marrow carries only noise).
  double inner_mm = 1.5;
  double outer_mm = 2.0;
  /// Voxels nearer to another bone's label than this plus their distance to this bone are
  /// dropped: near a joint the neighbour moves differently.
  double neighbour_mm = 1.0;
  int max_iterations = 40;
  /// Converged when the update is below this (rad, and mm at the region's radius).
  double step_tolerance = 1e-4;
  /// A refinement that moves the bone farther than this from the start (rotation, and
  /// translation of the region's centroid) is rejected and the start kept: surface ICP is
  /// trusted to that level.
  double max_change_deg = 20.0;
  double max_change_mm = 3.0;
  int min_samples = 200;  ///< fewer region voxels than this: no refinement
  /// A result whose rotation is less sure than this (ImageRefineSummary::sigma_deg) is used
  /// only when the start lies more than `significance` sigmas from it: small bones at coarse
  /// voxels (carpals of 300-900 voxels at 1 mm) hold too little to pin their rotation, and
  /// the noise pulls them degrees away from a good start, but a start 10-17° off (surface ICP
  /// on the 0.8 mm fixture's distal phalanges) is still put right. Measured (rotation error
  /// median / max): 0.8 mm fixture from ICP 1.9° / 179°: no gate 0.42° / 3.9°, this default
  /// 0.42° / 5.7°, (1°, 3) 0.70° / 5.7°; 1 mm bench from 1.5° everywhere: no gate 0.59° /
  /// 6.7°, this default 0.71° / 4.3°, (1°, 3) 1.5° / 2.4° (before match_interpolation; with it
  /// this default gives 0.33° / 4.9° and 0.59° / 4.7°, on the phantom with its re-posed
  /// thumb). At 0.5 mm no bone is less sure than 0.8°.
  double max_sigma_deg = 2.0;
  double significance = 3.0;
  /// refine_pose, second pass: neighbours whose refined motion differs from a bone's by at
  /// most this (rotation, and displacement of its centroid) moved with it, and their voxels
  /// near it join its region.
  double together_deg = 2.0;
  double together_mm = 0.3;
  /// ... when their voxels add at least this share to the bone's own.
  double together_share = 0.02;
  /// Both scans are blurred by a Gaussian of this sigma first: trilinear interpolation of
  /// the pose scan then smooths far less than the signal already is, so the match is not
  /// pulled towards the voxel grid (on the phantom's fist at 0.5 mm voxels: median rotation
  /// error 0.25° unblurred, 0.09° at one voxel). < 0: one voxel (the smallest spacing).
  double sigma_mm = -1;
  /// The neutral template, sampled at voxel centres, is blurred by a further h²/6 (variance,
  /// h: the spacing along each axis): what trilinear interpolation of the pose scan adds on
  /// average. Demo (12 poses at 0.5 mm, 297 bone poses), rotation error median / max:
  /// without 0.098° / 1.29°, with 0.091° / 0.98°; on a noiseless phantom 0.079° / 1.09°
  /// against 0.062° / 0.83° (the phantom before its thumb was re-posed; after: 0.091° /
  /// 1.12°, the maximum the pisiform's share of the neutral scan's noise).
  bool match_interpolation = true;
};


/// One bone's neutral region: voxel centres (world, mm) and their neutral intensities.
struct ImageTemplate {
  int label = 0;
  Eigen::Matrix3Xd points;     ///< 3 by #samples
  Eigen::VectorXd values;      ///< #samples
  /// Per sample: 0 for the bone's own region; else the label of the other bone that the voxel
  /// lies nearer to (left out, unless refine_with_image is told that bone moved with this one).
  Eigen::VectorXi neighbour;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< of the own samples
  double radius = 0;           ///< RMS distance of the own samples from the centroid (mm)
};

/// Builds the templates of the given labels from the neutral scan (blurred by sigma_mm
/// around each bone) and its label map (same grid). A label with no voxel gives an empty template.
/// Throws hand::Error when the grids differ, or a value is not finite.
std::vector<ImageTemplate> image_templates(const Volume& neutral_mri, const Volume& labels,
                                           const std::vector<int>& label_ids,
                                           const ImageRefineOptions& options = {});

struct ImageRefineSummary {
  bool accepted = false;  ///< false: the start is returned (see message)
  /// Rejected only for max_sigma_deg: residual_final is still that of the match found (which
  /// refine_pose uses to choose between hypotheses far apart, such as flips).
  bool too_uncertain = false;
  std::string message;
  int iterations = 0;
  int samples = 0;        ///< region voxels that fell inside the pose scan
  /// Robust RMS of the intensity residual at the start and at the result, in units of the
  /// template's standard deviation (0: perfect match): sqrt(2 mean rho(r)) with Huber's rho
  /// at the start's scale, which is the RMS when no residual is an outlier.
  double residual_initial = 0, residual_final = 0;
  /// That robust scale (Huber's threshold) in units of the template's standard deviation; 0
  /// when the refinement did not get as far as the residuals.
  double scale = 0;
  /// The match found: the result, also when it was not used (too uncertain, moved too far,
  /// no drop of the residual); the start when none was computed.
  Eigen::Isometry3d found = Eigen::Isometry3d::Identity();
  /// Result against the start (refine_pose: against the start of the refinement kept, ICP's
  /// result or the alternative chosen, also after its second pass).
  double change_deg = 0, change_mm = 0;
  int neighbours = 0;     ///< other bones whose voxels were used too (with_neighbours)
  /// Standard deviation of the result along its least sure rotation axis (degrees) and
  /// translation direction (mm): kappa s² H⁻¹ from the Gauss-Newton Hessian H, the residual
  /// variance s² and the correlation of blurred noise kappa = (2 sqrt(pi) sigma)³ / voxel.
  /// Conservative where the residual is mostly model misfit rather than noise (a test case:
  /// 0.36° reported, 0.06° actual); on the phantom at 1 mm it flags the carpals (2-4°) that
  /// drift 3-6° from a 1.5° start.
  double sigma_deg = 0, sigma_mm = 0;
  double seconds = 0;
};

/// The robust residual (as ImageRefineSummary::residual_final, in units of the template's
/// standard deviation) of the region's own voxels moved by T into the pose scan, with Huber's
/// threshold at `scale` template standard deviations and the intensity map refitted: two
/// motions of one bone compare fairly at one scale. +inf when fewer than min_samples voxels
/// fall in the scan or the region has no contrast.
double image_residual(const ImageTemplate& region, const Volume& pose, const Eigen::Isometry3d& T,
                      double scale, const ImageRefineOptions& options = {});

/// Refines the motion T (neutral world -> pose world) of one bone by robust Gauss-Newton on
/// \f[ \min_{T,\,a,\,b,\,o} \sum_k \rho\big( (a + b \cdot (x_k - \bar x))\, I_p(T x_k) + o
///     - I_0(x_k) \big) \f]
/// over the template's voxels x_k, I_p trilinear in the pose scan, an intensity map that is
/// linear in space (the bias field differs between scans) solved in closed form at every
/// step, and Huber's rho at 1.345 robust sigmas. The pose update is a small rotation about
/// the moved centroid and a translation. Only the part of the pose scan the bone can reach
/// is read (blurred by sigma_mm, like the template). Rejected (start returned, accepted = false) when
/// the residual does not drop, or the result moved past the options' limits.
/// with_neighbours: labels of other bones whose samples in the region are used too (bones
/// that moved rigidly with this one: a block of carpals matched as one).
Eigen::Isometry3d refine_with_image(const ImageTemplate& region, const Volume& pose_mri,
                                    const Eigen::Isometry3d& initial,
                                    const ImageRefineOptions& options = {},
                                    ImageRefineSummary* summary = nullptr,
                                    const std::vector<int>& with_neighbours = {});

}  // namespace hand::reg
