// hrig benchmarks on the phantom's truth rig (its 12 built-in poses composed by forward
// kinematics, as hphantom writes truth/transforms.json):
//   hrig-fit        the whole fit, 17 joints x 12 poses, with leave-one-pose-out (the paper: 1 min)
//   hrig-fit-noloo  the fit alone
//   hrig-opposition the thumb opposition sequence by IK, 10 s at 25 FPS
//   hrig-retarget   the Leap pinch recording (../shared/data/leap; skipped when absent)
//   hand_bench_rig CASE    (cases: --list)
#include <cstring>
#include <filesystem>

#include "anatomy.h"
#include "bench_util.h"
#include "hand/core/progress.h"
#include "hand/rig/fit.h"
#include "hand/rig/ik.h"
#include "hand/rig/retarget.h"
#include "poses.h"

using namespace hand;

namespace {

struct Data {
  rig::Skeleton sk = rig::default_skeleton();
  phantom::Anatomy A = phantom::build_anatomy(sk);
  rig::Rig rig = phantom::build_truth_rig(A, 1);
  rig::PoseTransforms T;
  std::vector<Eigen::MatrixXd> V;  // points near each bone's surface, neutral world
};

// Points within 0.25 mm of each bone's surface on a 0.5 mm grid: enough for centroids,
// principal directions and fingertip pads.
Eigen::MatrixXd surface_points(const phantom::BoneShape& b) {
  const Eigen::AlignedBox3d box = b.local_box();
  std::vector<Eigen::Vector3d> pts;
  for (double x = box.min().x(); x <= box.max().x(); x += 0.5)
    for (double y = box.min().y(); y <= box.max().y(); y += 0.5)
      for (double z = box.min().z(); z <= box.max().z(); z += 0.5) {
        const Eigen::Vector3d p(x, y, z);
        if (std::abs(b.outer(p)) < 0.25) pts.push_back(b.to_world * p);
      }
  Eigen::MatrixXd V(pts.size(), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) V.row(i) = pts[i].transpose();
  return V;
}

Data make_data() {
  Data d;
  d.T = phantom::pose_transforms(d.sk, d.rig, phantom::builtin_poses(), 1);
  for (const auto& b : d.A.bones) d.V.push_back(surface_points(b));
  return d;
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double e = 0, double g = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, e, g);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"hrig-fit", "hrig-fit-noloo", "hrig-opposition", "hrig-retarget"};
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  const std::string c = argv[1];
  const Data d = make_data();
  if (c == "hrig-fit" || c == "hrig-fit-noloo") {
    rig::FitOptions o;
    o.leave_one_out = c == "hrig-fit";
    const rig::BoneGeometry g = rig::bone_geometry(d.V);
    rig::FitSummary s;
    Timer t;
    rig::fit_rig(d.sk, d.T, g, o, &s);
    const double sec = t.seconds();
    std::string q = fmt("FM %.3f deg / %.3f mm, PM %.3f deg / %.3f mm", s.average.fm_rot_deg,
                        s.average.fm_trans_mm, s.average.pm_rot_deg, s.average.pm_trans_mm);
    if (o.leave_one_out)
      q += fmt("; LOO FM %.3f deg / %.3f mm", s.loo_average.fm_rot_deg, s.loo_average.fm_trans_mm);
    bench::report(c, "17 joints x 12 poses", sec, q);
    return 0;
  }
  std::map<std::string, Eigen::MatrixXd> verts;
  for (std::size_t b = 0; b < d.sk.bones.size(); ++b) verts[d.sk.bones[b].name] = d.V[b];
  if (c == "hrig-opposition") {
    const auto pads = rig::fingertip_pads(d.sk, d.rig, verts);
    rig::OppositionOptions o;
    std::vector<rig::Angles> frames;
    Timer t;
    const rig::OppositionSummary s = rig::opposition_sequence(d.sk, d.rig, pads, o, frames);
    const double sec = t.seconds();
    double gap = 0, normal = 0;
    for (const auto& k : s.keyframes) gap = std::max(gap, k.gap_mm), normal = std::max(normal, k.normal_angle_deg);
    bench::report(c, std::to_string(frames.size()) + " frames, 4 contacts", sec,
                  fmt("%.1f ms per contact keyframe; gap <= %.3f mm, pads <= %.1f deg from facing",
                      1000 * sec / std::max<std::size_t>(1, s.keyframes.size()), gap, normal));
    return 0;
  }
  if (c == "hrig-retarget") {
    const std::string path = std::string(HAND_BENCH_DATA_DIR) + "/leap/pinch.json";
    if (!std::filesystem::exists(path)) {
      bench::report(c, "skipped", 0, "no " + path);
      return 0;
    }
    const rig::LeapRecording rec = rig::load_leap(path);
    std::vector<rig::Angles> frames;
    std::vector<double> times;
    Timer t;
    const rig::RetargetSummary s = rig::retarget_leap(d.sk, d.rig, rec, {}, frames, times);
    const double sec = t.seconds();
    bench::report(c, "pinch.json, " + std::to_string(s.frames) + " frames", sec,
                  fmt("%.2f ms per frame; segment directions %.2f deg RMS", 1000 * sec / std::max(1, s.frames),
                      s.mean_rms_error_deg));
    return 0;
  }
  return 1;
}
