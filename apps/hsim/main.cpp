// hsim: the quasi-static FEM soft tissue of a hand driven by joint angles (issue 14).
//   hsim --subject DIR --anim ANIM.csv [--frames A:B] [--out DIR]
//   hsim --tet TET_DIR --rig RIG.json --anim ANIM.csv --out OUT
#include <filesystem>
#include <string>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/sim/run_animation.h"

namespace fs = std::filesystem;
using namespace hand;
using hand::cli::fixed;

namespace {

// "A:B", "A:" or "A" (one frame) -> [first, end); end -1 for "to the last frame".
bool parse_frames(const std::string& s, int& first, int& end) {
  if (s.empty()) return true;
  const auto colon = s.find(':');
  try {
    std::size_t used = 0;
    first = std::stoi(s.substr(0, colon), &used);
    if (used != (colon == std::string::npos ? s.size() : colon)) return false;
    if (colon == std::string::npos) {
      end = first + 1;
    } else if (colon + 1 == s.size()) {
      end = -1;
    } else {
      end = std::stoi(s.substr(colon + 1), &used);
      if (used != s.size() - colon - 1) return false;
    }
  } catch (const std::exception&) {
    return false;
  }
  return first >= 0 && (end < 0 || end > first);
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void report_figures(cli::Tool& tool, const sim::RunReport& r) {
  std::vector<double> seconds, iterations, factorize, assemble, factorizations;
  double max_pen = 0, max_self = 0;
  int self = 0, inverted = 0;
  for (const sim::FrameResult& f : r.solved) {
    seconds.push_back(f.seconds);
    iterations.push_back(f.newton_iterations);
    if (f.factorizations) factorize.push_back(f.factorize_seconds / f.factorizations);
    assemble.push_back(f.assemble_seconds / (f.newton_iterations + f.continuation_steps));
    factorizations.push_back(f.factorizations);
    max_pen = std::max(max_pen, f.max_penetration_mm);
    max_self = std::max(max_self, f.max_self_penetration_mm);
    self = std::max(self, f.self_contacts);
    inverted += f.inverted;
  }
  tool.summary().set("frames", r.rows.size());
  tool.summary().set("frames_solved", r.solved.size());
  tool.summary().set("frames_resumed", r.resumed_frames);
  tool.summary().set("unconverged", r.unconverged);
  tool.summary().set("inverted_tets", inverted);
  tool.summary().set("median_seconds_per_frame", median(seconds));
  tool.summary().set("median_newton_iterations", median(iterations));
  tool.summary().set("median_factorize_seconds", median(factorize));
  tool.summary().set("median_factorizations", median(factorizations));
  tool.summary().set("median_assemble_seconds", median(assemble));
  tool.summary().set("max_penetration_mm", max_pen);
  tool.summary().set("max_self_penetration_mm", max_self);
  tool.summary().set("max_self_contacts", self);
  tool.summary().set("embedding", {{"points", r.embedding.tet.size()},
                                   {"outside", r.embedding.outside},
                                   {"max_outside_mm", r.embedding.max_outside_mm}});
}

}  // namespace

namespace {

// The command line.
struct Args {
  std::string subject, tet, rig, skeleton, anim, out, frames, embed;
  sim::RunOptions o;
  bool no_self = false, no_bone = false, allow_unconverged = false, no_vtu = false, factorize_every_step = false;
};

void add_options(CLI::App& app, Args& a) {
  sim::RunOptions& o = a.o;
  app.add_option("--subject", a.subject, "Subject folder: tet/, rig/rig.json, skin/neutral.ply -> sim/<anim>/");
  app.add_option("--anim", a.anim, "Joint angles: an animation CSV (time + DOF columns, degrees) or a poses CSV "
                                 "(pose column: rig/angles.csv, truth/angles.csv)")
      ->required();
  app.add_option("--tet", a.tet, "Explicit mode: htet's output folder");
  app.add_option("--rig", a.rig, "rig.json (subject mode: default rig/rig.json)");
  app.add_option("--skeleton", a.skeleton, "skeleton.json (explicit mode default: TET_DIR/../skeleton.json)");
  app.add_option("--out", a.out, "Output folder (subject mode default: sim/<anim name>/; merged into)");
  app.add_option("--frames", a.frames, "Frames A:B (0-based, B excluded; A: to the end): frame A is reached from "
                                     "rest by load continuation, so chunks run as independent batch tasks");
  app.add_option("--embed", a.embed, "Surface to carry through the frames (default: the neutral skin; explicit "
                                   "mode: TET_DIR/outer.obj)");
  app.add_option("--spring", o.sim.spring, "Stiffness of the bone constraints, N/mm")
      ->capture_default_str()
      ->check(CLI::Range(1e-6, 1e6));
  app.add_option("--contact-stiffness", o.sim.contact_stiffness, "Bone and skin contact penalty, N/mm")
      ->capture_default_str()
      ->check(CLI::Range(1e-6, 1e6));
  app.add_flag("--no-self-collision", a.no_self, "No skin-skin contact");
  app.add_flag("--no-bone-collision", a.no_bone, "No tissue-bone contact");
  app.add_option("--tolerance", o.sim.solve.gradient_tolerance, "Newton stops at |g| <= this times |g| at its start")
      ->capture_default_str()
      ->check(CLI::Range(1e-14, 1.0));
  app.add_option("--gradient-abs", o.sim.solve.absolute_gradient_tolerance, "Newton also stops at |g| <= this, N")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--step-tolerance", o.sim.solve.newton_step_tolerance,
                 "Newton also stops after a full step that moves no vertex more than this, mm (0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--max-iterations", o.sim.solve.max_iterations, "Newton iterations per solve")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  app.add_option("--continuation", o.sim.continuation_deg,
                 "Largest change of any DOF per solve, degrees (bigger steps are split)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 360.0));
  app.add_flag("--factorize-every-step", a.factorize_every_step,
               "A new Cholesky factorization for every Newton step (default: conjugate gradients on the last one "
               "while they converge in a few iterations)");
  app.add_flag("--checkpoint", o.checkpoint, "Keep finished frames and resume a killed run from its last one");
  app.add_flag("--allow-unconverged", a.allow_unconverged, "Exit 0 even when a frame did not converge");
  app.add_flag("--bones", o.bones, "Also bones/NAME/<bone>.obj per frame");
  app.add_flag("--no-vtu", a.no_vtu, "No NAME.vtu per frame nor hand.pvd");
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hsim", "Quasi-static FEM simulation of the hand's soft tissue driven by joint angles");
  Args args;
  add_options(tool.app(), args);
  std::string &subject = args.subject, &tet = args.tet, &rig = args.rig, &skeleton = args.skeleton, &anim = args.anim,
              &out = args.out, &frames = args.frames, &embed = args.embed;
  sim::RunOptions& o = args.o;
  return tool.run(argc, argv, [&]() -> int {
    sim::SimPaths paths{subject, tet, rig, skeleton, anim, out, embed};
    const std::string usage = sim::resolve_sim_paths(paths, false);
    if (!usage.empty()) {
      log::error(usage);
      return kExitUsage;
    }
    o.replace = paths.out_is_default && frames.empty();
    const std::string& surface_path = paths.surface;
    tet = paths.tet, rig = paths.rig, skeleton = paths.skeleton, anim = paths.anim, out = paths.out;
    if (!parse_frames(frames, o.first, o.end)) {
      log::error("--frames: expected A:B, A: or A with 0 <= A < B, got '" + frames + "'");
      return kExitUsage;
    }
    o.sim.self_collision = !args.no_self;
    o.sim.bone_collision = !args.no_bone;
    o.sim.solve.reuse_factorization = !args.factorize_every_step;
    o.vtu = !args.no_vtu;
    o.options_key = std::to_string(o.sim.spring) + "," + std::to_string(o.sim.contact_stiffness) + "," +
                    std::to_string(o.sim.self_collision) + std::to_string(o.sim.bone_collision) + "," +
                    std::to_string(o.sim.solve.gradient_tolerance) + "," +
                    std::to_string(o.sim.solve.absolute_gradient_tolerance) + "," +
                    std::to_string(o.sim.solve.newton_step_tolerance) + "," + std::to_string(o.sim.solve.max_iterations) +
                    "," + std::to_string(o.sim.continuation_deg) + "," + std::to_string(o.sim.solve.reuse_factorization) + "," +
                    surface_path;
    Timer total;
    const sim::SimInputs in = sim::read_sim_inputs(tet, rig, skeleton);
    const rig::Animation animation = sim::load_checked_animation(anim, in.skeleton, in.rig);
    const TriMesh surface = io::read_mesh(surface_path);
    log::info("hsim: " + std::to_string(in.mesh.T.rows()) + " tets, " + std::to_string(animation.frames.size()) +
              " frames of " + anim);
    const sim::RunReport r = sim::run_animation(in, animation, anim, surface, out, o);
    report_figures(tool, r);
    tool.summary().time("total", total.seconds());
    double per_frame = 0;
    for (const sim::FrameResult& f : r.solved) per_frame += f.seconds;
    tool.set_result_line("hsim: " + std::to_string(r.rows.size()) + " frames (" + std::to_string(r.resumed_frames) +
                         " resumed), " + std::to_string(r.unconverged) + " not converged, " +
                         fixed(r.solved.empty() ? 0.0 : per_frame / r.solved.size(), 2) + " s per frame, in " +
                         fixed(total.seconds(), 1) + " s; wrote " + out);
    if (r.unconverged && !args.allow_unconverged)
      throw QualityError(std::to_string(r.unconverged) + " frames did not converge (see " + out +
                         "/frames.csv; --allow-unconverged to accept them)");
    return 0;
  });
}
