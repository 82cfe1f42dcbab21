// hrig: the joint rig (PAPER.md section 3, issue 6).
//   hrig fit   --subject DIR [--naive]          reg/transforms.json -> rig/
//   hrig pose  --subject DIR --pose pNN --out D  posed bone meshes at given joint angles
//   hrig sweep --subject DIR --joint NAME        a joint swept over its range -> anim CSV
//   hrig ik    --subject DIR --opposition        IK animations (fingertip targets) -> anim CSV
//   hrig retarget --subject DIR --leap FILE      Leap Motion recording -> anim CSV
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/csv.h"
#include "hand/io/mesh_io.h"
#include "hand/io/output.h"
#include "hand/rig/anim.h"
#include "hand/rig/compare_rigs.h"
#include "hand/rig/fit.h"
#include "hand/rig/ik.h"
#include "hand/rig/ik_targets.h"
#include "hand/rig/retarget.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/rig/write_fit.h"
#include "hand/subject/subject.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace hand;
using hand::cli::fixed;

namespace {

// Where a subcommand's inputs come from: --subject DIR, or explicit files.
struct Inputs {
  std::string subject, skeleton, transforms, meshes, rig;
  fs::path dir() const { return fs::path(subject); }
  std::string skeleton_path() const {
    if (!skeleton.empty()) return skeleton;
    if (!subject.empty()) return subject::skeleton(dir()).string();
    return "";
  }
  // --rig, else the subject's rig/rig.json, which must exist.
  std::string rig_path() const {
    if (!rig.empty()) return rig;
    if (subject.empty()) return "";
    subject::require(dir(), subject::rig(dir()));
    return subject::rig(dir()).string();
  }
  // Neutral meshes: --meshes, else the subject's reg/p00 (hreg), else bones/p00/full (hsurf).
  std::string mesh_dir() const {
    if (!meshes.empty()) return meshes;
    if (subject.empty()) return "";
    for (const fs::path& p : {subject::registered_meshes(dir(), subject::kNeutral),
                              subject::bone_meshes(dir(), subject::kNeutral, subject::Mode::Full)})
      if (fs::is_directory(p)) return p.string();
    return "";
  }
};

void add_inputs(CLI::App* app, Inputs& in, bool transforms, bool rig) {
  app->add_option("--subject", in.subject, "Subject folder (DESIGN.md layout)");
  app->add_option("--skeleton", in.skeleton, "skeleton.json (default: the subject's, else share/)");
  if (transforms) app->add_option("--transforms", in.transforms, "transforms.json (default: the subject's reg/)");
  if (rig) app->add_option("--rig", in.rig, "rig.json (default: the subject's rig/rig.json)");
  app->add_option("--meshes", in.meshes,
                  "Folder of neutral bone meshes <bone>.obj (default: the subject's reg/p00, else bones/p00/full)");
}

rig::Skeleton load_skeleton(const Inputs& in) {
  if (!in.subject.empty() && !fs::is_directory(in.subject)) throw Error(in.subject, "no such subject folder");
  const std::string p = in.skeleton_path();
  return p.empty() ? rig::default_skeleton() : rig::load_skeleton(p);
}

// Neutral meshes of every bone found in `dir` (missing ones stay empty).
std::vector<TriMesh> read_meshes(const rig::Skeleton& sk, const std::string& dir, bool required) {
  std::vector<TriMesh> m(sk.bones.size());
  if (dir.empty()) {
    if (required) throw Error("--meshes", "no neutral bone meshes: give --meshes DIR or a subject with reg/p00");
    return m;
  }
  if (!fs::is_directory(dir)) throw Error(dir, "no such mesh folder");
  int found = 0;
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const fs::path f = subject::bone_mesh(dir, sk.bones[b].name);
    if (!fs::exists(f)) continue;
    m[b] = io::read_mesh(f.string());
    ++found;
  }
  if (found == 0) throw Error(dir, "holds no <bone>.obj of skeleton '" + sk.name + "'");
  return m;
}

json errors_json(const rig::JointErrors& e) {
  return {{"FMR_deg", e.fm_rot_deg},         {"PMR_deg", e.pm_rot_deg},
          {"FMx_mm", e.fm_trans_mm},         {"PMx_mm", e.pm_trans_mm},
          {"FMR_max_deg", e.fm_rot_max_deg}, {"FMx_max_mm", e.fm_trans_max_mm},
          {"poses", e.poses}};
}

// A rig comparison as --summary lists it.
json difference_json(const std::string& file, const rig::RigDifference& d) {
  json joints = json::object();
  for (const auto& j : d.joints) joints[j.joint] = {{"axis_deg", j.axis_deg}, {"centre_mm", j.centre_mm}};
  return {{"file", file}, {"joints", joints}, {"max_axis_deg", d.max_axis_deg}, {"max_centre_mm", d.max_centre_mm}};
}

// ---------------------------------------------------------------------------------------

// Against hphantom's truth rig (--truth, else the subject's truth/rig.json) and against the
// same fit of the exact transforms (--truth-transforms, else truth/transforms.json), when
// there are such: the figures into the summary; returns the part of the result line.
std::string compare_with_truth(cli::Tool& tool, const Inputs& in, std::string truth, std::string truth_t,
                               const std::string& tpath, const rig::Skeleton& sk, const rig::BoneGeometry& g,
                               const rig::FitOptions& o, bool naive, const rig::Rig& rig) {
  if (truth.empty() && !in.subject.empty() && fs::exists(subject::truth_rig(in.dir())))
    truth = subject::truth_rig(in.dir()).string();
  std::string truth_line;
  if (!truth.empty()) {
    const rig::RigDifference d = rig::compare_rigs(rig, rig::load_rig(truth));
    const std::string wa = fixed(d.max_axis_deg, 3), wc = fixed(d.max_centre_mm, 3);
    tool.summary().set("truth", difference_json(truth, d));
    truth_line = "; against " + truth + ": axes within " + wa + "°, centres within " + wc + " mm";
    log::info("hrig: against " + truth + ": worst axis " + wa + "°, worst centre " + wc + " mm");
  }
  // The truth rig's residuals are partly indistinguishable from its axes and centres (their
  // linear part), so the rig the same fit finds on the exact transforms is the reference a
  // measured rig can be held to.
  if (truth_t.empty() && !in.subject.empty() && fs::exists(subject::truth_transforms(in.dir())))
    truth_t = subject::truth_transforms(in.dir()).string();
  if (!truth_t.empty() && truth_t != tpath) {
    rig::FitOptions ro = o;
    ro.leave_one_out = false;
    const rig::PoseTransforms TT = rig::load_transforms(truth_t);
    const rig::Rig ref = naive ? rig::naive_rig(sk, TT, g, ro) : rig::fit_rig(sk, TT, g, ro);
    const rig::RigDifference d = rig::compare_rigs(rig, ref);
    const std::string wa = fixed(d.max_axis_deg, 3), wc = fixed(d.max_centre_mm, 3);
    tool.summary().set("truth_fit", difference_json(truth_t, d));
    truth_line += "; against the same fit of " + truth_t + ": axes within " + wa + "°, centres within " + wc + " mm";
    log::info("hrig: against the rig fitted to " + truth_t + ": worst axis " + wa + "°, worst centre " + wc + " mm");
  }
  return truth_line;
}

int run_fit(cli::Tool& tool, const Inputs& in, const std::string& out_arg, bool naive,
            const std::string& truth_arg, const std::string& truth_transforms, rig::FitOptions o) {
  const rig::Skeleton sk = load_skeleton(in);
  std::string tpath = in.transforms;
  if (tpath.empty()) {
    if (in.subject.empty()) throw CLI::ValidationError("fit", "give --subject DIR, or --transforms FILE and --out DIR");
    tpath = subject::transforms(in.dir()).string();
    subject::require(in.dir(), tpath);
  }
  fs::path out = out_arg.empty() ? (in.subject.empty() ? fs::path() : subject::rig_dir(in.dir())) : fs::path(out_arg);
  if (out.empty()) throw CLI::ValidationError("fit", "give --out DIR (or --subject DIR)");

  Timer tread;
  const rig::PoseTransforms T = rig::load_transforms(tpath);
  const std::vector<TriMesh> meshes = read_meshes(sk, in.mesh_dir(), naive);
  std::vector<Eigen::MatrixXd> V;
  for (const auto& m : meshes) V.push_back(m.V);
  const rig::BoneGeometry g = rig::bone_geometry(V);
  if (in.mesh_dir().empty())
    log::warn("hrig: no neutral bone meshes (--meshes); the centres of 1-DOF joints along their "
              "axes and the signs of abduction axes follow weaker conventions");
  tool.summary().time("read", tread.seconds());

  Timer tfit;
  rig::FitSummary s;
  const rig::Rig rig = naive ? rig::naive_rig(sk, T, g, o, &s) : rig::fit_rig(sk, T, g, o, &s);
  tool.summary().time("fit", tfit.seconds());
  for (const auto& w : s.warnings) log::warn("hrig: left out " + w);

  std::printf("%s", rig::report_table(s).c_str());
  if (!naive && o.leave_one_out) std::printf("%s", rig::report_table(s, true).c_str());

  json per_joint = json::object();
  for (const auto& j : s.joints) {
    json e = {{"fit", errors_json(j.errors)}, {"axis_cost", j.axes.cost}, {"iterations", j.axes.iterations}};
    if (j.loo.poses) e["leave_one_out"] = errors_json(j.loo);
    per_joint[j.joint] = e;
  }
  tool.summary().set("model", rig.model);
  tool.summary().set("joints", per_joint);
  tool.summary().set("average", errors_json(s.average));
  if (!naive && o.leave_one_out) tool.summary().set("leave_one_out_average", errors_json(s.loo_average));
  tool.summary().set("poses", static_cast<int>(T.poses.size()));

  const std::string truth_line = compare_with_truth(tool, in, truth_arg, truth_transforms, tpath, sk, g, o, naive, rig);

  Timer tw;
  rig::write_fit(out.string(), sk, rig, s, naive, !naive && o.leave_one_out);
  tool.summary().time("write", tw.seconds());
  tool.summary().set("output", out.string());
  tool.set_result_line("hrig fit: " + std::string(naive ? "naive" : "full") + " rig of " +
                       std::to_string(s.joints.size()) + " joints from " + std::to_string(T.poses.size()) +
                       " poses in " + fixed(s.seconds, 2) + " s; average FM " + fixed(s.average.fm_rot_deg, 2) +
                       "° / " + fixed(s.average.fm_trans_mm, 2) + " mm, PM " + fixed(s.average.pm_rot_deg, 2) +
                       "° / " + fixed(s.average.pm_trans_mm, 2) + " mm" + truth_line + "; wrote " + out.string());
  return 0;
}

// --set NAME=DEG
void apply_sets(const std::vector<std::string>& sets, const rig::Skeleton& sk, rig::Angles& q) {
  const auto names = sk.dof_names();
  for (const auto& s : sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) throw CLI::ValidationError("--set", "'" + s + "' is not NAME=DEGREES");
    const std::string name = s.substr(0, eq), value = s.substr(eq + 1);
    if (std::find(names.begin(), names.end(), name) == names.end())
      throw CLI::ValidationError("--set", "'" + name + "' is not a DOF of the skeleton");
    try {
      q[name] = io::parse_number(value, "--set " + name);
    } catch (const Error& e) {
      throw CLI::ValidationError("--set", e.what());
    }
  }
}

int run_pose(cli::Tool& tool, const Inputs& in, std::string angles_path, const std::string& row,
             int frame, const std::vector<std::string>& sets, bool strict, bool partial,
             const std::string& root_from, const std::string& out_arg) {
  if (out_arg.empty()) throw CLI::ValidationError("pose", "give --out DIR");
  const rig::Skeleton sk = load_skeleton(in);
  const std::string rp = in.rig_path();
  if (rp.empty()) throw CLI::ValidationError("pose", "give --rig FILE (or --subject DIR)");
  const rig::Rig rig = rig::load_rig(rp, sk);
  if (angles_path.empty() && !row.empty() && !in.subject.empty())
    angles_path = subject::rig_angles(in.dir()).string();
  rig::Angles q;
  std::string what = "neutral";
  if (!angles_path.empty()) {
    const rig::Animation a = rig::read_animation(angles_path, sk);
    if (a.frames.empty()) throw Error(angles_path, "has no rows");
    int pick = frame;
    if (!row.empty()) {
      const auto it = std::find(a.labels.begin(), a.labels.end(), row);
      if (it == a.labels.end()) throw Error(angles_path, "has no row labelled '" + row + "'");
      pick = static_cast<int>(it - a.labels.begin());
    } else if (pick < 0) {
      if (a.frames.size() != 1)
        throw CLI::ValidationError("pose", angles_path + " has " + std::to_string(a.frames.size()) +
                                               " rows: choose one with --pose LABEL or --frame N");
      pick = 0;
    }
    if (pick >= static_cast<int>(a.frames.size()))
      throw Error(angles_path, "has no frame " + std::to_string(pick) + " (it has " + std::to_string(a.frames.size()) + ")");
    q = a.frames[pick];
    what = row.empty() ? angles_path + " frame " + std::to_string(pick) : row;
  } else if (!row.empty()) {
    throw CLI::ValidationError("pose", "--pose needs --angles CSV or --subject DIR (rig/angles.csv)");
  }
  apply_sets(sets, sk, q);
  const std::vector<std::string> clamped = rig::clamp_to_range(rig, q);
  std::vector<std::string> outside;
  for (const auto& c : clamped)
    if (c.rfind("unknown DOF", 0) != 0) outside.push_back(c);
  if (!outside.empty()) {
    std::string m = "angles outside the rig's range of motion: ";
    for (std::size_t i = 0; i < outside.size(); ++i) m += (i ? "; " : "") + outside[i];
    if (strict) throw Error(angles_path.empty() ? "--set" : angles_path, m);
    log::warn("hrig: " + m + " (clamped)");
  }
  const std::vector<TriMesh> meshes = read_meshes(sk, in.mesh_dir(), true);
  // The root bone's transform of a pose in a transforms.json: the posed bones then overlay that
  // pose's scan (the whole hand moves between scans); else the neutral world frame.
  rig::Rigid root = rig::Rigid::Identity();
  if (!root_from.empty()) {
    const std::string tpath = in.transforms.empty() ? subject::transforms(in.dir()).string() : in.transforms;
    if (in.transforms.empty() && in.subject.empty())
      throw CLI::ValidationError("--root-from", "needs --transforms FILE or --subject DIR");
    const rig::PoseTransforms T = rig::load_transforms(tpath);
    const std::string& rb = sk.bones[sk.root()].name;
    const auto ip = T.poses.find(root_from);
    if (ip == T.poses.end() || !ip->second.count(rb))
      throw Error(tpath, "has no transform of the root bone " + rb + " in pose " + root_from);
    root = ip->second.at(rb);
  }
  const auto T = rig::forward_kinematics(sk, rig, q, root, !partial);
  std::vector<std::unique_ptr<io::StagedFile>> files;
  int written = 0;
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    if (meshes[b].F.rows() == 0) continue;
    const Eigen::MatrixXd V =
        (meshes[b].V * T[b].linear().transpose()).rowwise() + T[b].translation().transpose();
    files.push_back(std::make_unique<io::StagedFile>(subject::bone_mesh(out_arg, sk.bones[b].name).string()));
    io::write_mesh(files.back()->temp(), V, meshes[b].F);
    ++written;
  }
  for (auto& f : files) f->commit();
  json jq = json::object();
  for (const auto& [k, v] : q) jq[k] = v;
  tool.summary().set("angles", jq);
  tool.summary().set("clamped", outside);
  tool.summary().set("meshes", written);
  tool.set_result_line("hrig pose: " + std::to_string(written) + " bone meshes at " + what +
                       (outside.empty() ? "" : " (" + std::to_string(outside.size()) + " angles clamped)") +
                       " -> " + out_arg);
  return 0;
}

int run_sweep(cli::Tool& tool, const Inputs& in, const std::string& joint, double step,
              std::string out) {
  const rig::Skeleton sk = load_skeleton(in);
  const std::string rp = in.rig_path();
  if (rp.empty()) throw CLI::ValidationError("sweep", "give --rig FILE (or --subject DIR)");
  const rig::Rig rig = rig::load_rig(rp, sk);
  rig::Animation a;
  a.frames = rig::sweep_joint(rig, joint, step);
  if (out.empty()) {
    if (in.subject.empty()) throw CLI::ValidationError("sweep", "give --out FILE.csv (or --subject DIR)");
    out = subject::animation(in.dir(), "sweep-" + joint).string();
  }
  rig::write_animation(out, sk, a);
  tool.summary().set("frames", static_cast<int>(a.frames.size()));
  tool.set_result_line("hrig sweep: " + joint + " in " + std::to_string(a.frames.size()) + " frames -> " + out);
  return 0;
}

// Where an animation goes: --out, else the subject's anim/NAME.csv.
std::string anim_path(const Inputs& in, const std::string& out, const std::string& name, const char* cmd) {
  if (!out.empty()) return out;
  if (in.subject.empty()) throw CLI::ValidationError(cmd, "give --out FILE.csv (or --subject DIR)");
  return subject::animation(in.dir(), name).string();
}

std::map<std::string, Eigen::MatrixXd> vertices_by_name(const rig::Skeleton& sk, const std::vector<TriMesh>& m) {
  std::map<std::string, Eigen::MatrixXd> v;
  for (std::size_t b = 0; b < sk.bones.size(); ++b)
    if (m[b].V.rows() > 0) v[sk.bones[b].name] = m[b].V;
  return v;
}

struct IkArgs {
  bool opposition = false;
  std::string targets, out;
  double fps = 25, duration = 10, pulp = 3;
};

int run_ik(cli::Tool& tool, const Inputs& in, const IkArgs& a) {
  if (a.opposition == !a.targets.empty())
    throw CLI::ValidationError("ik", "give exactly one of --opposition and --targets FILE.json");
  const rig::Skeleton sk = load_skeleton(in);
  const std::string rp = in.rig_path();
  if (rp.empty()) throw CLI::ValidationError("ik", "give --rig FILE (or --subject DIR)");
  const rig::Rig rig = rig::load_rig(rp, sk);
  const std::vector<TriMesh> meshes = read_meshes(sk, in.mesh_dir(), true);
  const std::vector<rig::FingertipPad> pads = rig::fingertip_pads(sk, rig, vertices_by_name(sk, meshes));
  rig::Animation anim;
  std::string name;
  Timer t;
  if (a.opposition) {
    rig::OppositionOptions o;
    o.fps = a.fps;
    o.duration_s = a.duration;
    o.pulp_mm = a.pulp;
    rig::OppositionSummary s = rig::opposition_sequence(sk, rig, pads, o, anim.frames);
    for (std::size_t i = 0; i < anim.frames.size(); ++i) anim.times.push_back(i / a.fps);
    json keys = json::array();
    int reached = 0;
    for (const auto& k : s.keyframes) {
      keys.push_back({{"finger", k.finger}, {"time_s", k.time_s}, {"gap_mm", k.gap_mm},
                      {"normal_angle_deg", k.normal_angle_deg}, {"reached", k.reached}});
      reached += k.reached;
      log::info("hrig ik: thumb pad to " + k.finger + " at " + fixed(k.time_s, 2) + " s: gap " + fixed(k.gap_mm, 3) +
                " mm, pads " + fixed(k.normal_angle_deg, 1) + "° from facing each other" +
                (k.reached ? "" : " (not reached)"));
    }
    tool.summary().set("keyframes", keys);
    name = "opposition";
    tool.set_result_line("hrig ik: thumb opposition, " + std::to_string(anim.frames.size()) + " frames at " +
                         fixed(a.fps, 0) + " FPS, " + std::to_string(reached) + " of " +
                         std::to_string(s.keyframes.size()) + " contacts reached in " + fixed(t.seconds(), 2) + " s");
  } else {
    const auto frames = rig::read_ik_targets(a.targets, pads);
    rig::Angles q;
    double worst_mm = 0, worst_deg = 0;
    int reached = 0;
    for (const auto& [time, targets] : frames) {
      rig::Angles out;
      rig::IkOptions o;
      const rig::IkSummary s = rig::inverse_kinematics(sk, rig, targets, q, o, out);
      worst_mm = std::max(worst_mm, s.max_position_error_mm);
      worst_deg = std::max(worst_deg, s.max_direction_error_deg);
      reached += s.all_reached;
      q = out;
      anim.frames.push_back(out);
      anim.times.push_back(time);
    }
    name = fs::path(a.targets).stem().string();
    tool.summary().set("frames_reached", reached);
    tool.summary().set("max_position_error_mm", worst_mm);
    tool.summary().set("max_direction_error_deg", worst_deg);
    if (reached < static_cast<int>(frames.size()))
      log::warn("hrig ik: " + std::to_string(frames.size() - reached) + " of " + std::to_string(frames.size()) +
                " frames could not reach all their targets within the joint limits");
    tool.set_result_line("hrig ik: " + std::to_string(frames.size()) + " frames, " + std::to_string(reached) +
                         " reached; worst " + fixed(worst_mm, 3) + " mm, " + fixed(worst_deg, 2) + "° in " +
                         fixed(t.seconds(), 2) + " s");
  }
  tool.summary().time("ik", t.seconds());
  const std::string out = anim_path(in, a.out, name, "ik");
  rig::write_animation(out, sk, anim);
  tool.summary().set("frames", static_cast<int>(anim.frames.size()));
  tool.summary().set("output", out);
  return 0;
}

struct RetargetArgs {
  std::string leap, out, hand_type;
  double fps = 0, sigma = 0.02, resample = 0;
};

int run_retarget(cli::Tool& tool, const Inputs& in, const RetargetArgs& a) {
  const rig::Skeleton sk = load_skeleton(in);
  const std::string rp = in.rig_path();
  if (rp.empty()) throw CLI::ValidationError("retarget", "give --rig FILE (or --subject DIR)");
  const rig::Rig rig = rig::load_rig(rp, sk);
  const rig::LeapRecording rec = rig::load_leap(a.leap);
  rig::RetargetOptions o;
  o.fps = a.fps;
  o.hand_type = a.hand_type;
  o.smoothing_sigma_s = a.sigma;
  rig::Animation anim;
  const rig::RetargetSummary s = rig::retarget_leap(sk, rig, rec, o, anim.frames, anim.times);
  if (s.fitted == 0) throw Error(a.leap, "no frame holds a usable hand");
  if (a.resample > 0) anim = rig::resample(anim, a.resample);
  std::string gaps;
  if (!s.frames_without_hand.empty()) {
    gaps = std::to_string(s.frames_without_hand.size()) + " frames without the hand (bridged)";
    log::warn("hrig retarget: " + a.leap + ": " + gaps);
  }
  if (s.missing_fingers) log::warn("hrig retarget: " + std::to_string(s.missing_fingers) + " finger-frames bridged");
  const std::string out = anim_path(in, a.out, fs::path(a.leap).stem().string(), "retarget");
  rig::write_animation(out, sk, anim);
  tool.summary().set("frames_in", s.frames);
  tool.summary().set("frames_fitted", s.fitted);
  tool.summary().set("frames_without_hand", s.frames_without_hand);
  tool.summary().set("finger_frames_bridged", s.missing_fingers);
  tool.summary().set("values_at_limit", s.at_limit);
  tool.summary().set("not_converged", s.not_converged);
  tool.summary().set("mean_rms_error_deg", s.mean_rms_error_deg);
  tool.summary().set("max_error_deg", s.max_error_deg);
  tool.summary().set("mean_ik_ms", s.mean_ik_ms);
  tool.summary().set("frames_out", static_cast<int>(anim.frames.size()));
  tool.summary().set("output", out);
  tool.summary().time("retarget", s.seconds);
  tool.set_result_line("hrig retarget: " + std::to_string(s.fitted) + " of " + std::to_string(s.frames) +
                       " frames fitted, segment directions within " + fixed(s.mean_rms_error_deg, 2) +
                       "° RMS (worst " + fixed(s.max_error_deg, 1) + "°), " + fixed(s.mean_ik_ms, 1) +
                       " ms per frame" + (gaps.empty() ? "" : ", " + gaps) + "; " +
                       std::to_string(anim.frames.size()) + " frames -> " + out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hrig", "Joint rig: fit it to registered bone motion, pose it, sweep it, drive it by IK or recorded motion");
  auto& app = tool.app();
  app.require_subcommand(1, 1);
  app.fallthrough();  // the shared options (--summary, -v, --quiet) also after the subcommand

  Inputs fit_in, pose_in, sweep_in;
  rig::FitOptions fo;
  std::string fit_out, truth, truth_transforms, ranges = "skeleton";
  bool naive = false, no_loo = false;
  CLI::App* fit = app.add_subcommand("fit", "Fit the rig (eqs. 1-5) to per-pose bone transforms");
  add_inputs(fit, fit_in, true, false);
  fit->add_option("--out", fit_out, "Output folder (default: the subject's rig/)");
  fit->add_flag("--naive", naive,
                "The paper's baseline rig (pivots at the parent's head, axes from the child's "
                "principal directions): writes naive.json, naive-report.csv, naive-angles.csv");
  fit->add_option("--truth", truth, "Compare axes and centres with this rig (default: the subject's truth/rig.json)");
  fit->add_option("--truth-transforms", truth_transforms,
                  "Also fit these exact transforms and compare with that rig (default: the subject's truth/transforms.json)");
  fit->add_option("--ranges", ranges, "Ranges of motion: skeleton (its limits) or data (fitted angles ± margin)")
      ->capture_default_str();
  fit->add_option("--margin", fo.range_margin_deg, "Margin of --ranges data, degrees")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  fit->add_option("--starts", fo.axes.random_starts, "Random starts of the axis fit per joint (besides the data-driven ones)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  fit->add_option("--neutral", fo.neutral_pose, "The neutral pose (angles 0)")->capture_default_str();
  fit->add_flag("--no-loo", no_loo, "Skip the leave-one-pose-out errors");

  std::string angles_path, pose_row, pose_out;
  std::vector<std::string> sets;
  int frame = -1;
  bool strict = false, partial = false;
  CLI::App* pose = app.add_subcommand("pose", "Bone meshes posed by the rig at given joint angles");
  add_inputs(pose, pose_in, false, true);
  pose->add_option("--angles", angles_path, "Angles CSV (anim/*.csv, rig/angles.csv, truth/angles.csv)");
  pose->add_option("--pose", pose_row, "Row with this label (pose column), e.g. p05; with --subject the default CSV is rig/angles.csv");
  pose->add_option("--frame", frame, "Row number (0-based)")->check(CLI::NonNegativeNumber);
  pose->add_option("--set", sets, "NAME=DEGREES, on top of the CSV row (repeatable)");
  pose->add_flag("--strict", strict, "Angles outside the range of motion are an error (exit 2) instead of clamped");
  pose->add_flag("--partial", partial, "Without the residual functions (the partial model)");
  std::string root_from;
  pose->add_option("--root-from", root_from,
                   "Place the root bone as in this pose of --transforms (default: the subject's reg/transforms.json), "
                   "so the bones overlay that scan");
  pose->add_option("--transforms", pose_in.transforms, "transforms.json for --root-from");
  pose->add_option("--out", pose_out, "Output folder for <bone>.obj")->required();

  std::string joint, sweep_out;
  double step = 5;
  CLI::App* sweep = app.add_subcommand("sweep", "A joint swept over its range of motion, as an animation CSV");
  add_inputs(sweep, sweep_in, false, true);
  sweep->add_option("--joint", joint, "Joint name, e.g. pip2")->required();
  sweep->add_option("--step", step, "Step, degrees")->capture_default_str()->check(CLI::PositiveNumber);
  sweep->add_option("--out", sweep_out, "Output CSV (default: the subject's anim/sweep-JOINT.csv)");

  Inputs ik_in, rt_in;
  IkArgs ika;
  CLI::App* ik = app.add_subcommand("ik", "Inverse kinematics on fingertip targets -> animation CSV");
  add_inputs(ik, ik_in, false, true);
  ik->add_flag("--opposition", ika.opposition,
               "The thumb opposition sequence of the paper's Fig. 1 (thumb pad to each fingertip in turn)");
  ik->add_option("--targets", ika.targets,
                 "Targets JSON: {\"frames\": [{\"time\": s, \"targets\": [{\"finger\": \"dist2\", "
                 "\"position\": [x,y,z], \"normal\": [x,y,z]}]}]}");
  ik->add_option("--fps", ika.fps, "Opposition: frames per second")->capture_default_str()->check(CLI::PositiveNumber);
  ik->add_option("--duration", ika.duration, "Opposition: seconds")->capture_default_str()->check(CLI::PositiveNumber);
  ik->add_option("--pulp", ika.pulp, "Opposition: soft pulp between bone pad and skin, mm")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  ik->add_option("--out", ika.out, "Output CSV (default: the subject's anim/opposition.csv or anim/TARGETS.csv)");

  RetargetArgs rta;
  CLI::App* rt = app.add_subcommand("retarget", "Leap Motion recording -> animation CSV of the rig's DOFs");
  add_inputs(rt, rt_in, false, true);
  rt->add_option("--leap", rta.leap, "Leap Motion JSON recording")->required();
  rt->add_option("--hand", rta.hand_type, "Follow only a \"right\" or \"left\" hand (default: the first hand)");
  rt->add_option("--fps", rta.fps, "Frame rate when the recording has no timestamps")->check(CLI::PositiveNumber);
  rt->add_option("--smooth", rta.sigma, "Gaussian smoothing over time, sigma in seconds (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  rt->add_option("--resample", rta.resample, "Write at this frame rate (e.g. 25 for hsim), linear in time")
      ->check(CLI::PositiveNumber);
  rt->add_option("--out", rta.out, "Output CSV (default: the subject's anim/RECORDING.csv)");

  return tool.run(argc, argv, [&]() -> int {
    if (ik->parsed()) return run_ik(tool, ik_in, ika);
    if (rt->parsed()) {
      if (!rta.hand_type.empty() && rta.hand_type != "right" && rta.hand_type != "left")
        throw CLI::ValidationError("--hand", "must be right or left");
      return run_retarget(tool, rt_in, rta);
    }
    if (fit->parsed()) {
      if (ranges != "skeleton" && ranges != "data") throw CLI::ValidationError("--ranges", "must be skeleton or data");
      fo.ranges_from_data = ranges == "data";
      fo.leave_one_out = !no_loo;
      return run_fit(tool, fit_in, fit_out, naive, truth, truth_transforms, fo);
    }
    if (pose->parsed()) return run_pose(tool, pose_in, angles_path, pose_row, frame, sets, strict, partial, root_from, pose_out);
    return run_sweep(tool, sweep_in, joint, step, sweep_out);
  });
}
