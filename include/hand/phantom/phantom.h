#pragma once
// hphantom: a synthetic hand subject with ground truth — the sample data of the demo and the
// oracle of every stage's accuracy tests. See README.md ("hphantom") for what it writes.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hand/rig/skeleton.h"

namespace hand::phantom {

struct PhantomOptions {
  double voxel_mm = 0.5;          ///< isotropic voxel size (the paper: 0.5 mm)
  double noise = 0.03;            ///< Rician noise sigma as a fraction of the fat intensity
  double bias = 0.2;              ///< amplitude of the multiplicative bias field (±)
  unsigned seed = 1;              ///< noise, bias, seeds and the truth rig's random parts
  double oblique_deg = 0;         ///< tilt of the voxel grid against the world axes
  int poses = 12;                 ///< first N of the built-in poses (2..12)
  int supersample = 3;            ///< partial-volume samples per axis at tissue boundaries
  double bone_facet_mm = 0.5;     ///< truth bone meshes: facet size (CGAL)
  double skin_facet_mm = 0.45;    ///< skin/neutral.obj: facet size (>200k triangles at 0.45)
  double truth_skin_facet_mm = 1.2;  ///< truth/skin/pNN.obj facet size
  bool pictures = true;           ///< mri/pNN.png
  /// Neutral finger spread at the MP joints, degrees (index radial, ring and little ulnar):
  /// 0 keeps the fingers as built, whose skins are one up to about the PIP joints.
  double spread_deg = 0;
  /// Real bone meshes instead of the procedural bones: a folder with placement.json
  /// (README.md, "hphantom --bones"); empty: procedural.
  std::string bones_dir;
};

/// Writes a complete subject folder at `dir` (DESIGN.md layout: skeleton.json, mri/,
/// seeds/, skin/, truth/) for `skeleton` (the default 27-bone hand), with procedural bones or
/// the meshes of options.bones_dir. Everything is written
/// into a staging folder next to `dir` and moved into place at the end; `dir` must not exist
/// unless `replace` (then it is replaced only after success). Returns figures of the run
/// (sizes, counts, seconds per step). Throws hand::Error.
nlohmann::json make_phantom(const std::string& dir, const rig::Skeleton& skeleton,
                            const PhantomOptions& options, bool replace = false);

/// The default skeleton's name for a MyoHand bone ("3mc" -> "mc3", "2proxph" -> "prox2",
/// "thumbdist" -> "dist1", carpals unchanged); other names are returned as they are.
std::string myohand_bone_name(const std::string& name);

/// Names of the built-in poses, p00 first.
std::vector<std::string> builtin_pose_names();

}  // namespace hand::phantom
