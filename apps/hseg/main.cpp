// hseg: bone label map from an MRI volume and seed strokes (random walker, per bone, in
// parallel; conflicts solved again).
#include <filesystem>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/json.h"
#include "hand/io/output.h"
#include "hand/io/volume_io.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/cortical.h"
#include "hand/seg/label_files.h"
#include "hand/seg/segment.h"
#include "hand/seg/slicer_seeds.h"
#include "hand/subject/subject.h"

namespace fs = std::filesystem;
using namespace hand;

namespace {

// A 3D Slicer segmentation as seeds on the scan's grid, with a word on what was dropped.
Volume slicer_seeds(const std::string& path, const rig::Skeleton& skeleton, const Volume& mri) {
  seg::SlicerSeedReport r;
  Volume seeds = seg::seeds_from_slicer(io::read_slicer_segmentation(path), skeleton, mri, path, &r);
  if (r.overlapping > 0)
    log::warn(path + ": " + std::to_string(r.overlapping) + " voxels lie in two segments of different bones: left unlabeled");
  if (r.outside > 0) log::warn(path + ": " + std::to_string(r.outside) + " segment voxels outside the scan: dropped");
  log::info(path + ": " + std::to_string(r.voxels) + " seed voxels from 3D Slicer's segments");
  return seeds;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hseg", "Segment the bones of a hand MRI from seed strokes (random walker)");
  std::string mri_path, seeds_path, out_path, subject, pose = "p00", mode = "cancellous";
  std::string skeleton_path, init_path, overlays_dir, prob_dir, solver = "cg", cancellous_path;
  bool incremental = false, no_overlays = false, truth = false;
  std::string compare_path;
  seg::SegmentOptions o;
  auto& app = tool.app();
  app.add_option("--mri", mri_path, "MRI volume (.nii.gz, ...)");
  app.add_option("--seeds", seeds_path, "Seed label map: 0 unlabeled, 1 background, bone labels");
  app.add_option("-o,--out", out_path, "Output label map");
  app.add_option("--subject", subject, "Subject folder: reads mri/POSE, seeds/POSE, writes seg/");
  app.add_option("--pose", pose, "Pose in subject mode")->capture_default_str();
  app.add_option("--mode", mode, "cancellous (every pose) or full (neutral pose)")->capture_default_str();
  app.add_option("--skeleton", skeleton_path, "Skeleton (default: SUBJECT/skeleton.json or share/)");
  app.add_option("--beta", o.beta, "Edge weight contrast")->capture_default_str();
  app.add_option("--margin", o.margin_mm, "Box around each bone's seeds, mm")->capture_default_str();
  app.add_option("--solver", solver, "cg or cholmod")->capture_default_str();
  app.add_option("--tolerance", o.tolerance, "CG relative residual")->capture_default_str();
  app.add_option("--init", init_path,
                 "Previous label map of the same volume (and its .json record): bones whose "
                 "seeds did not change keep their voxels");
  app.add_flag("--incremental", incremental, "Subject mode: --init from the existing output");
  app.add_option("--overlays", overlays_dir, "Folder for one PNG per bone (default beside the output)");
  app.add_flag("--no-overlays", no_overlays, "No PNG overlays");
  app.add_option("--probabilities", prob_dir, "Folder for per-bone probability volumes (cropped)");
  app.add_option("--compare", compare_path, "Reference label map: per-bone Dice in the summary");
  app.add_flag("--truth", truth, "Subject mode: compare with SUBJECT/truth/seg/POSE-MODE (hphantom)");
  app.add_flag("--strict", o.strict, "A bone of the skeleton without seeds is an error");
  seg::CorticalOptions co;
  app.add_option("--cancellous", cancellous_path,
                 "--mode full: the cancellous label map to grow (default: SUBJECT/seg/POSE-cancellous, "
                 "else segmented first)");
  app.add_option("--cortex-grow", co.grow_passes, "--mode full: passes of growing into dark voxels")
      ->capture_default_str();
  app.add_option("--max-cortex", co.max_cortex_mm, "--mode full: cortex kept within this of the cancellous, mm")
      ->capture_default_str();
  app.add_option("--dark-cortex", co.dark_cortex_mm,
                 "--mode full: and dark cortical voxels (below --dark-fraction x the bone's threshold) "
                 "within this, mm")
      ->capture_default_str();
  app.add_option("--dark-fraction", co.dark_fraction, "--mode full: see --dark-cortex")->capture_default_str();
  return tool.run(argc, argv, [&] {
    if (mode != "cancellous" && mode != "full") throw CLI::ValidationError("--mode", "cancellous or full");
    o.solver = seg::parse_solver(solver);
    o.keep_probabilities = !prob_dir.empty();
    if (!subject.empty()) {
      const fs::path s(subject);
      if (!fs::is_directory(s)) throw Error(subject, "no such subject folder");
      if (!subject::is_pose(pose)) throw CLI::ValidationError("--pose", "must be pNN (e.g. p00)");
      const subject::Mode m = mode == "full" ? subject::Mode::Full : subject::Mode::Cancellous;
      if (mri_path.empty()) {
        mri_path = subject::mri(s, pose).string();
        subject::require(s, mri_path);
      }
      if (seeds_path.empty()) {
        // ITK-SNAP's seeds/pNN.nii.gz, else 3D Slicer's seeds/pNN.seg.nrrd.
        seeds_path = subject::seeds(s, pose).string();
        const fs::path slicer = s / "seeds" / (pose + ".seg.nrrd");
        if (!fs::exists(seeds_path) && fs::exists(slicer)) seeds_path = slicer.string();
        subject::require(s, seeds_path);
      }
      if (out_path.empty()) out_path = subject::labels(s, pose, m).string();
      if (skeleton_path.empty() && fs::exists(subject::skeleton(s))) skeleton_path = subject::skeleton(s).string();
      if (incremental && init_path.empty() && fs::exists(out_path)) init_path = out_path;
      if (truth && compare_path.empty()) compare_path = subject::truth_labels(s, pose, m).string();
      const fs::path canc = subject::labels(s, pose, subject::Mode::Cancellous);
      if (m == subject::Mode::Full && cancellous_path.empty() && fs::exists(canc)) cancellous_path = canc.string();
    }
    if (truth && subject.empty()) throw CLI::ValidationError("--truth", "is for subject mode; use --compare FILE");
    if (mri_path.empty() || seeds_path.empty() || out_path.empty())
      throw CLI::ValidationError("inputs", "give --subject, or --mri, --seeds and --out");
    rig::Skeleton skeleton = skeleton_path.empty() ? rig::default_skeleton() : rig::load_skeleton(skeleton_path);
    Volume mri = io::read_volume(mri_path);
    Volume seeds = io::is_slicer_segmentation(seeds_path) ? slicer_seeds(seeds_path, skeleton, mri)
                                                               : io::read_volume(seeds_path);
    seg::check_segmentation_input(mri, seeds, mri_path, seeds_path);
    seg::check_seed_labels(seeds, skeleton, seeds_path);

    std::string stem = out_path;
    for (const char* ext : {".nii.gz", ".nii", ".mha", ".mhd", ".vti", ".nrrd"})
      if (io::extension(stem) == ext) stem = stem.substr(0, stem.size() - std::string(ext).size());
    seg::PreviousRun previous;
    Volume init;
    if (!init_path.empty()) {
      init = io::read_volume(init_path);
      std::string init_stem = init_path.substr(0, init_path.size() - io::extension(init_path).size());
      if (fs::exists(init_stem + ".json")) previous.record = io::read_json(init_stem + ".json");
      else log::warn(init_stem + ".json: no record of the previous run, every bone is solved again");
      previous.labels = &init;
    }

    seg::SegmentSummary S;
    std::vector<seg::BoneProbability> probs;
    Volume labels;
    bool all_converged = true;
    if (mode == "cancellous" || cancellous_path.empty()) {
      labels = seg::segment_bones(mri, seeds, skeleton, o, &S, init_path.empty() ? nullptr : &previous,
                                  o.keep_probabilities ? &probs : nullptr);
      for (const auto& b : S.bones) all_converged &= b.converged;
    } else {
      labels = io::read_volume(cancellous_path);
      if (!labels.same_grid(mri)) throw Error(cancellous_path, "not on the grid of " + mri_path);
    }
    if (mode == "full") {
      seg::CorticalSummary cs;
      labels = seg::segment_full(mri, labels, co, &cs);
      tool.summary().set("watershed_basins", cs.basins);
      tool.summary().set("cortical_basins", cs.cortical_basins);
      tool.summary().set("cortical_voxels", cs.cortical_voxels);
      tool.summary().time("cortical", cs.seconds);
      seg::count_bone_voxels(labels, skeleton, S);
    }

    std::string accuracy;
    if (!compare_path.empty()) {
      Volume ref = io::read_volume(compare_path);
      if (!ref.same_grid(labels)) throw Error(compare_path, "not on the grid of " + mri_path);
      nlohmann::json dice = nlohmann::json::object();
      double worst = 1, sum = 0;
      int n = 0;
      for (const auto& [name, d] : seg::bone_dice(labels, ref, skeleton)) {
        dice[name] = d;
        log::verbose(log::str("  ", name, ": Dice ", d));
        worst = std::min(worst, d);
        sum += d;
        ++n;
      }
      tool.summary().set("dice", dice);
      if (n) accuracy = log::str("; Dice vs ", fs::path(compare_path).filename().string(), ": mean ", sum / n, ", worst ", worst);
    }
    io::write_volume(out_path, labels);
    if (mode == "cancellous" || cancellous_path.empty()) io::write_json(stem + ".json", seg::segmentation_record(o, S));
    seg::write_itksnap_labels((fs::path(out_path).parent_path() / "labels.txt").string(), skeleton);
    if (!no_overlays) {
      std::string dir = overlays_dir.empty() ? stem + "-overlays" : overlays_dir;
      for (const auto& b : S.bones) {
        if (b.voxels == 0) continue;
        io::write_image(dir + "/" + b.name + ".png", seg::label_overlay(mri, labels, b.label));
      }
    }
    for (const auto& p : probs) {
      int b = skeleton.bone_with_label(p.label);
      io::write_volume(prob_dir + "/" + skeleton.bones[b].name + ".nii.gz", p.probability);
    }

    nlohmann::json bones = nlohmann::json::array();
    for (const auto& b : S.bones)
      bones.push_back({{"name", b.name}, {"label", b.label}, {"voxels", b.voxels}, {"seed_voxels", b.seed_voxels},
                       {"unknowns", b.unknowns}, {"iterations", b.iterations}, {"residual", b.residual},
                       {"converged", b.converged}, {"reused", b.reused}, {"skipped", b.skipped},
                       {"seconds", b.seconds}});
    tool.summary().set("bones", bones);
    tool.summary().set("solver", solver);
    tool.summary().set("beta", o.beta);
    tool.summary().set("solved", S.solved);
    tool.summary().set("reused", S.reused);
    tool.summary().set("conflict_voxels", S.conflict_voxels);
    tool.summary().set("conflict_regions", S.conflict_regions);
    tool.summary().time("segment", S.seconds);
    tool.set_result_line(log::str("hseg: ", out_path, ": ", S.solved, " bones solved, ", S.reused, " reused, ",
                                  S.conflict_voxels, " conflict voxels in ", S.conflict_regions,
                                  " regions, ", S.seconds, " s", accuracy));
    if (!all_converged) {
      log::warn("some random walks did not reach the tolerance (see --summary)");
      return static_cast<int>(kExitNotConverged);
    }
    return 0;
  });
}
