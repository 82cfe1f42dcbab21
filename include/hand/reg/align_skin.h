#pragma once
#include <Eigen/Geometry>
#include <string>

#include "hand/io/mesh_io.h"
#include "hand/io/volume.h"

namespace hand::reg {

struct SkinAlignOptions {
  double facet_mm = 1.0;         ///< facet size of the scan's skin surface
  double max_distance_mm = 5.0;  ///< ICP pairs farther apart are not used
  double trim_fraction = 0.9;    ///< ICP keeps this share of the closest pairs
};

struct SkinAlignSummary {
  double threshold = 0;          ///< intensity between background and tissue (Otsu)
  int scan_skin_faces = 0;
  /// Mean distance of the skin's vertices to the scan's skin surface, before and after.
  double mean_before_mm = 0, mean_after_mm = 0;
  double icp_rms_mm = 0;  ///< ICP's trimmed point-to-plane RMS at the result
  double rotation_deg = 0, translation_mm = 0; ///< of the motion found
  int iterations = 0;
  std::string status;
};

/// The rigid motion that takes an optical skin scan onto the skin surface of the MRI (the
/// paper's Wrap3 step, nearly rigid: here rigid). The scan's skin: voxels above Otsu's
/// threshold of the volume, less the background that a 6-connected flood fill from the
/// volume's border reaches through voxels below it (so the hand is solid), meshed by
/// seg::label_surface at facet_mm; then point-to-plane ICP (reg::icp, trimmed) of the skin's
/// vertices from the identity.
/// Throws hand::Error (naming `what`) when the volume has no foreground or ICP finds no
/// overlap (the skin is not in the scan's frame).
Eigen::Isometry3d align_skin(const TriMesh& skin, const Volume& mri, const SkinAlignOptions& options,
                             const std::string& what, SkinAlignSummary* summary = nullptr);

}  // namespace hand::reg
