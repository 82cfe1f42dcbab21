// hphantom: writes a synthetic hand subject (MRI of 12 poses, seeds, skin scan) with its
// ground truth, the sample data and test oracle of the pipeline.
#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/phantom/phantom.h"
#include "hand/rig/skeleton.h"

int main(int argc, char** argv) {
  hand::cli::Tool tool("hphantom",
                       "Write a synthetic hand subject with ground truth: mri/, seeds/, skin/, "
                       "skeleton.json and truth/ (see README.md)");
  hand::phantom::PhantomOptions o;
  std::string subject, skeleton_path;
  bool force = false, no_pictures = false;
  auto& app = tool.app();
  app.add_option("--subject,subject", subject, "Subject folder to create")->required();
  app.add_option("--voxel", o.voxel_mm, "Voxel size, mm")->capture_default_str();
  app.add_option("--noise", o.noise, "Rician noise sigma / fat intensity")->capture_default_str();
  app.add_option("--bias", o.bias, "Bias field amplitude (multiplicative, ±)")->capture_default_str();
  app.add_option("--seed", o.seed, "Seed of noise, bias, strokes and the truth rig")->capture_default_str();
  app.add_option("--oblique", o.oblique_deg, "Tilt of the voxel grid against the world axes, degrees")
      ->capture_default_str();
  app.add_option("--poses", o.poses, "Number of built-in poses (2-12)")->capture_default_str();
  app.add_option("--supersample", o.supersample, "Partial-volume samples per axis")->capture_default_str();
  app.add_option("--bone-facet", o.bone_facet_mm, "Truth bone mesh facet size, mm")->capture_default_str();
  app.add_option("--skin-facet", o.skin_facet_mm, "Neutral skin mesh facet size, mm")->capture_default_str();
  app.add_option("--truth-skin-facet", o.truth_skin_facet_mm, "Per-pose truth skin facet size, mm")
      ->capture_default_str();
  app.add_option("--bones", o.bones_dir,
                 "Folder with real bone meshes and placement.json (README.md) instead of the "
                 "procedural bones");
  app.add_option("--skeleton", skeleton_path, "Skeleton definition (default: share/skeleton.json)");
  app.add_option("--spread", o.spread_deg,
                 "Neutral finger spread at the MP joints, degrees (index radial, ring and little ulnar; 0: the fingers "
                 "as built, whose skins are one up to about the PIP joints)")
      ->capture_default_str()
      ->check(CLI::Range(-10.0, 30.0));
  app.add_flag("--no-pictures", no_pictures, "Skip the mid-slice PNG of each pose");
  app.add_flag("--force", force, "Replace the subject folder if it exists");
  return tool.run(argc, argv, [&] {
    o.pictures = !no_pictures;
    hand::rig::Skeleton s =
        skeleton_path.empty() ? hand::rig::default_skeleton() : hand::rig::load_skeleton(skeleton_path);
    nlohmann::json f = hand::phantom::make_phantom(subject, s, o, force);
    for (auto it = f.begin(); it != f.end(); ++it) tool.summary().set(it.key(), it.value());
    const auto& p0 = f["poses"][0];
    tool.set_result_line(hand::log::str(
        "hphantom: ", subject, ": ", f["poses"].size(), " poses, ", p0["dims"][0].get<int>(), "x",
        p0["dims"][1].get<int>(), "x", p0["dims"][2].get<int>(), " voxels (p00), skin ",
        f["skin_triangles"].get<int>(), " triangles, ", f["seconds"].get<double>(), " s"));
    return 0;
  });
}
