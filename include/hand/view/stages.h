#pragma once
// hview's subject mode: the pictures of each stage's outputs in a subject folder (DESIGN.md),
// written into an output folder (default SUBJECT/pictures/).
//
//   seg    seg-pNN.png        three slices of the scan with the label map (p00: full bones)
//   bones  bones-p00-full.png the neutral full bones (palm and back); bones-poses.png: the
//                             cancellous bones of every pose
//   reg    reg-poses.png      the registered full bones in every pose (the paper's Fig. 8)
//   rig    rig.png            the joint axes at the joint centres (Fig. 10)
//   tet    tet.png            the tets cut open: materials, bones, joint gaps (Fig. 12)
//          tet-surface.png    the materials on the skin, palm and back
//   sim    sim-NAME/fNNNN.png, skinning-NAME/fNNNN.png  every frame, bones posed by the rig
//          sim-NAME-strip.png frames across the animation (Fig. 1; sim-NAME-skinning-strip.png
//                             when only hskin's frames exist)
//          sim-NAME-vs-skinning.png  FEM beside skinning and their distance (Fig. 17)
//   sheet  contact-sheet.png  the pictures above in one, twice the --size (of seg-*, two)
// With --pose a per-pose stage draws that pose alone (seg-pNN, bones-pNN, reg-pNN).
#include <optional>
#include <string>
#include <vector>

#include "hand/view/figure.h"

namespace hand::view {

enum class Stage { Seg, Bones, Reg, Rig, Tet, Sim, Sheet, All };
/// "seg" "bones" "reg" "rig" "tet" "sim" "sheet" "all"; false for anything else.
bool parse_stage(const std::string& name, Stage& stage);

struct StageOptions {
  std::string pose;          ///< seg, bones, reg: this pose only
  std::string anim;          ///< sim: this animation only (else every one in sim/ and skinning/)
  RenderOptions render;      ///< size, legend, a camera file
  std::optional<View> view;  ///< a view for every panel instead of each figure's own
  int strip_frames = 6;      ///< frames in sim-NAME-strip.png
};

struct StageReport {
  std::vector<std::string> pictures;  ///< written, in order
  std::vector<std::string> notes;     ///< stages skipped by "all" and why
};

/// Writes the stage's pictures into `out_dir`. A stage named alone throws hand::Error naming
/// the missing input and the tool that makes it ("reg/transforms.json: missing (run hreg
/// --subject DIR)"); Stage::All draws every stage whose inputs exist, notes the others, and
/// ends with the contact sheet.
StageReport render_stage(const std::string& subject, Stage stage, const std::string& out_dir,
                         const StageOptions& options);

}  // namespace hand::view
