// hskin: the linear-blend-skinning baseline of hsim (issue 14; the paper's Fig. 17), with the
// same rig, tets and animations.
//   hskin --subject DIR --anim ANIM.csv [--out DIR]
//   hskin --tet TET_DIR --rig RIG.json --anim ANIM.csv --out OUT
#include <filesystem>
#include <string>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/skin/skin_animation.h"

namespace fs = std::filesystem;
using namespace hand;
using hand::cli::fixed;

int main(int argc, char** argv) {
  cli::Tool tool("hskin", "Linear blend skinning of the neutral skin by the rig: hsim's baseline");
  std::string subject, tet, rig, skeleton, anim, out, embed;
  int influences = 4;
  auto& app = tool.app();
  app.add_option("--subject", subject, "Subject folder: tet/, rig/rig.json, skin/neutral.ply -> skinning/<anim>/");
  app.add_option("--anim", anim, "Joint angles: an animation CSV or a poses CSV (as hsim)")->required();
  app.add_option("--tet", tet, "Explicit mode: htet's output folder (the weights are harmonic on its tets)");
  app.add_option("--rig", rig, "rig.json (subject mode: default rig/rig.json)");
  app.add_option("--skeleton", skeleton, "skeleton.json (explicit mode default: TET_DIR/../skeleton.json)");
  app.add_option("--out", out, "Output folder (subject mode default: skinning/<anim name>/)");
  app.add_option("--embed", embed, "Surface to skin (default: the neutral skin; explicit mode: TET_DIR/outer.obj)");
  app.add_option("--influences", influences, "Bones per vertex, the largest weights (0: all)")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));

  return tool.run(argc, argv, [&]() -> int {
    sim::SimPaths paths{subject, tet, rig, skeleton, anim, out, embed};
    const std::string usage = sim::resolve_sim_paths(paths, true);
    if (!usage.empty()) {
      log::error(usage);
      return kExitUsage;
    }
    const bool replace = paths.out_is_default;
    tet = paths.tet, rig = paths.rig, skeleton = paths.skeleton, anim = paths.anim, out = paths.out, embed = paths.surface;
    Timer total;
    const sim::SimInputs in = sim::read_sim_inputs(tet, rig, skeleton);
    const rig::Animation animation = sim::load_checked_animation(anim, in.skeleton, in.rig);
    const TriMesh surface = io::read_mesh(embed);
    const skin::SkinningReport r = skin::skin_animation(in, animation, surface, out, influences, replace);
    tool.summary().set("frames", r.rows.size());
    tool.summary().set("max_volume_change_percent", r.max_volume_change_percent);
    tool.summary().set("max_penetration_mm", r.max_penetration_mm);
    tool.summary().set("median_seconds_per_frame", r.seconds_per_frame);
    tool.summary().set("weights", {{"min_before_clamp", r.weights.min_raw},
                                   {"negative_vertices", r.weights.negative_vertices},
                                   {"unreached", r.weights.unreached},
                                   {"max_dropped", r.weights.max_dropped}});
    tool.summary().time("weights", r.weights.seconds);
    tool.summary().time("total", total.seconds());
    tool.set_result_line("hskin: " + std::to_string(r.rows.size()) + " frames, volume change up to " +
                         fixed(r.max_volume_change_percent, 2) + " %, bone penetration up to " +
                         fixed(r.max_penetration_mm, 2) + " mm, in " + fixed(total.seconds(), 1) + " s; wrote " + out);
    return 0;
  });
}
