// hseg benchmarks on a 0.5 mm phantom (the paper's voxel): the whole hand, an incremental
// update of one bone, the fist pose; and `export DIR`, the exact per-bone problems for the
// side-by-side run against scikit-image (scripts/bench_skimage.py).
//   hand_bench_seg CASE                    (cases: --list)
//   hand_bench_seg export DIR [BONE ...]   (default: every bone)
#include <time.h>

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench_util.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/voxelize.h"
#include "hand/phantom/phantom.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/random_walker.h"
#include "hand/seg/segment.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// The subject every case reads: made once, kept under /tmp, keyed by the options that shape it;
// or $HAND_BENCH_SEG_SUBJECT, a subject made with the same options (ctest's fixture.phantom05).
std::string subject() {
  phantom::PhantomOptions o;
  o.voxel_mm = 0.5;
  o.poses = 2;
  o.skin_facet_mm = 1.5;
  o.truth_skin_facet_mm = 3.0;
  return bench::cached_phantom("HAND_BENCH_SEG_SUBJECT", o, "hand-bench-subject05-v0.5-p2-skin1.5-tskin3");
}

struct Pose {
  rig::Skeleton skeleton;
  Volume mri, seeds, truth;
};

Pose load(const std::string& dir, const std::string& pose) {
  Pose p;
  p.skeleton = rig::load_skeleton(dir + "/skeleton.json");
  p.mri = io::read_volume(dir + "/mri/" + pose + ".nii.gz");
  p.seeds = io::read_volume(dir + "/seeds/" + pose + ".nii.gz");
  p.truth = io::read_volume(dir + "/truth/seg/" + pose + "-cancellous.nii.gz");
  return p;
}

std::size_t count(const Volume& v, float label) {
  return static_cast<std::size_t>(std::count(v.data.begin(), v.data.end(), label));
}

// Min and median Dice over the bones larger than 2000 truth voxels (the target set).
std::string dice_quality(const Pose& p, const Volume& labels) {
  std::vector<double> d;
  std::string worst;
  double wd = 2;
  for (const auto& b : p.skeleton.bones) {
    const float l = static_cast<float>(b.label);
    if (count(p.truth, l) <= 2000) continue;
    d.push_back(mesh::dice(labels, l, p.truth, l));
    if (d.back() < wd) wd = d.back(), worst = b.name;
  }
  std::sort(d.begin(), d.end());
  char q[160];
  std::snprintf(q, sizeof q, "Dice min %.4f (%s) median %.4f over %zu bones", d.front(), worst.c_str(),
                d[d.size() / 2], d.size());
  return q;
}

std::string dims_text(const Volume& v) {
  return std::to_string(v.dims.x()) + "x" + std::to_string(v.dims.y()) + "x" + std::to_string(v.dims.z());
}

int run_whole(const std::string& pose, const std::string& name) {
  Pose p = load(subject(), pose);
  seg::SegmentSummary S;
  Timer t;
  Volume labels = seg::segment_bones(p.mri, p.seeds, p.skeleton, seg::SegmentOptions{}, &S);
  const double s = t.seconds();
  std::string q = dice_quality(p, labels);
  int unconverged = 0;
  for (const auto& b : S.bones) unconverged += !b.skipped && !b.converged;
  q += "; " + std::to_string(S.solved) + " bones, " + std::to_string(S.conflict_voxels) + " conflict voxels";
  if (unconverged) q += ", " + std::to_string(unconverged) + " NOT CONVERGED";
  bench::report(name, pose + " " + dims_text(p.mri), s, q);
  return 0;
}

// A person's first try strokes mc3 only in the middle (as tests/phantom/test_hseg.cpp), then
// draws the full strokes: only the second, incremental run is timed.
int run_incremental() {
  Pose p = load(subject(), "p00");
  const float mc3 = static_cast<float>(p.skeleton.bones[p.skeleton.bone_index("mc3")].label);
  Volume few = p.seeds;
  std::vector<std::size_t> mine;
  for (std::size_t v = 0; v < few.size(); ++v)
    if (few.data[v] == mc3) mine.push_back(v);
  for (std::size_t n = 0; n < mine.size(); ++n)
    if (n < mine.size() * 2 / 5 || n > mine.size() * 3 / 5) few.data[mine[n]] = 0.f;
  seg::SegmentOptions o;
  seg::SegmentSummary S1, S2;
  Volume first = seg::segment_bones(p.mri, few, p.skeleton, o, &S1);
  const double before = mesh::dice(first, mc3, p.truth, mc3);
  seg::PreviousRun prev{&first, seg::segmentation_record(o, S1)};
  Timer t;
  Volume second = seg::segment_bones(p.mri, p.seeds, p.skeleton, o, &S2, &prev);
  const double s = t.seconds();
  const double after = mesh::dice(second, mc3, p.truth, mc3);
  std::string resolved;
  for (const auto& b : S2.bones)
    if (!b.reused && !b.skipped) resolved += (resolved.empty() ? "" : " ") + b.name;
  char q[400];
  std::snprintf(q, sizeof q, "%d bones re-solved (%s), %d reused; mc3 Dice %.4f -> %.4f", S2.solved,
                resolved.c_str(), S2.reused, before, after);
  bench::report("hseg-incremental", "p00 " + dims_text(p.mri) + ", mc3 strokes", s, q);
  return 0;
}

// A bone's problem as segment_bones builds it (lib/seg/segment.cpp, private there, so
// recomputed here): the domain is the voxels of the box within margin_mm of the bone's own
// seeds; its free rim voxels (next to the outside or on the box's faces) become class 2.
// `si` holds 0 free, 1 this bone's seeds, 2 other seeds; on return the rim is 2 and `near`
// the domain. export checks the result against segment_bones' own, voxel for voxel.
void build_problem(std::vector<int>& si, std::vector<std::uint8_t>& near, const Eigen::Vector3i& d,
                   const Eigen::Vector3d& h, double margin_mm) {
  near.assign(si.size(), 0);
  const std::size_t sy = d.x(), sz = static_cast<std::size_t>(d.x()) * d.y();
  Eigen::Vector3i r;
  for (int a = 0; a < 3; ++a) r[a] = static_cast<int>(std::ceil(margin_mm / h[a]));
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        if (si[i + sy * j + sz * k] != 1) continue;
        for (int c = -r.z(); c <= r.z(); ++c)
          for (int b = -r.y(); b <= r.y(); ++b)
            for (int a = -r.x(); a <= r.x(); ++a) {
              int x = i + a, y = j + b, z = k + c;
              if (x < 0 || y < 0 || z < 0 || x >= d.x() || y >= d.y() || z >= d.z()) continue;
              if (Eigen::Vector3d(a * h.x(), b * h.y(), c * h.z()).norm() <= margin_mm)
                near[x + sy * y + sz * z] = 1;
            }
      }
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j)
      for (int i = 0; i < d.x(); ++i) {
        const std::size_t v = i + sy * j + sz * k;
        if (!near[v] || si[v] != 0) continue;
        if (i == 0 || j == 0 || k == 0 || i + 1 == d.x() || j + 1 == d.y() || k + 1 == d.z() || !near[v - 1] ||
            !near[v + 1] || !near[v - sy] || !near[v + sy] || !near[v - sz] || !near[v + sz])
          si[v] = 2;
      }
}

double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

template <typename T>
void write_raw(const fs::path& path, const std::vector<T>& v) {
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(T)));
  if (!f) throw Error(path.string(), "cannot write");
}

// Per bone of p00: normalised intensity box (float32), seed classes 0/1/2 (int32: 1 this
// bone, 2 every other seed and the domain's rim), domain (int32 0/1), our probability > 0.5
// (int32 0/1), the truth (int32 0/1); x fastest, i.e. numpy shape (nz, ny, nx). Our seconds: solve_random_walker on
// that problem, one thread, median of 3 (wall and CPU).
int run_export(const fs::path& out, std::vector<std::string> names) {
  Pose p = load(subject(), "p00");
  if (names.empty())
    for (const auto& b : p.skeleton.bones) names.push_back(b.name);
  seg::SegmentOptions o;
  o.keep_probabilities = true;
  seg::SegmentSummary S;
  std::vector<seg::BoneProbability> probs;
  Timer tw;
  seg::segment_bones(p.mri, p.seeds, p.skeleton, o, &S, nullptr, &probs);
  const double whole = tw.seconds();
  fs::create_directories(out);
  const double lo = S.normalise_lo, hi = S.normalise_hi;
  nlohmann::json bones = nlohmann::json::array();
  int mismatched = 0;
  for (const std::string& name : names) {
    const int b = p.skeleton.bone_index(name);
    if (b < 0) throw Error(name, "not a bone of the skeleton");
    const seg::BoneOutcome& oc = S.bones[b];
    if (oc.skipped) continue;
    const float label = static_cast<float>(oc.label);
    const Eigen::Vector3i d = oc.hi - oc.lo + Eigen::Vector3i::Ones();
    const std::size_t n = static_cast<std::size_t>(d.prod());
    std::vector<float> g;
    std::vector<int> si, truth;
    g.reserve(n), si.reserve(n), truth.reserve(n);
    for (int k = oc.lo.z(); k <= oc.hi.z(); ++k)
      for (int j = oc.lo.y(); j <= oc.hi.y(); ++j)
        for (int i = oc.lo.x(); i <= oc.hi.x(); ++i) {
          const std::size_t v = p.mri.index(i, j, k);
          g.push_back(static_cast<float>((p.mri.data[v] - lo) / (hi - lo)));
          const float s = p.seeds.data[v];
          si.push_back(s == 0.f ? 0 : s == label ? 1 : 2);
          truth.push_back(p.truth.data[v] == label);
        }
    std::vector<std::uint8_t> near;
    build_problem(si, near, d, p.mri.spacing, o.margin_mm);
    std::vector<int> problem_seeds(si), dom(n);
    for (std::size_t v = 0; v < n; ++v) {
      dom[v] = near[v];
      if (!near[v]) problem_seeds[v] = -1;
    }
    seg::WalkerProblem P;
    P.dims = d;
    P.spacing = p.mri.spacing;
    P.beta = o.beta;
    P.classes = 2;
    P.intensity = g.data();
    P.seeds = problem_seeds.data();
    seg::WalkerOptions wo;
    wo.solver = o.solver;
    wo.tolerance = o.tolerance;
    wo.max_iterations = o.max_iterations;
    // Wall and CPU seconds (the machine may be shared: CPU time is the steadier figure).
    std::vector<double> secs, cpu;
    seg::WalkerResult r;
    for (int rep = 0; rep < 3; ++rep) {
      Timer t;
      const double c0 = cpu_seconds();
      r = seg::solve_random_walker(P, wo);
      cpu.push_back(cpu_seconds() - c0);
      secs.push_back(t.seconds());
    }
    std::sort(secs.begin(), secs.end());
    std::sort(cpu.begin(), cpu.end());
    std::vector<int> mine(n);
    for (std::size_t v = 0; v < n; ++v) mine[v] = problem_seeds[v] >= 0 && r.probability[2 * v] > 0.5f;
    // The same problem as segment_bones solved? Its kept probability gives the same mask.
    std::size_t differ = oc.unknowns != r.unknowns;
    for (const auto& bp : probs)
      if (bp.label == oc.label) {
        if (bp.probability.size() != n) throw Error(name, "segment_bones' box differs from the export's");
        for (std::size_t v = 0; v < n; ++v) differ += (dom[v] && bp.probability.data[v] > 0.5f) != (mine[v] != 0);
      }
    write_raw(out / (name + "_intensity.f32"), g);
    write_raw(out / (name + "_seeds.i32"), si);
    write_raw(out / (name + "_domain.i32"), dom);
    write_raw(out / (name + "_ours.i32"), mine);
    write_raw(out / (name + "_truth.i32"), truth);
    bones.push_back({{"name", name},
                     {"label", oc.label},
                     {"lo", {oc.lo.x(), oc.lo.y(), oc.lo.z()}},
                     {"dims", {d.x(), d.y(), d.z()}},
                     {"unknowns", r.unknowns},
                     {"ours_seconds", secs[1]},
                     {"ours_seconds_runs", secs},
                     {"ours_cpu_seconds", cpu[1]},
                     {"ours_iterations", r.iterations},
                     {"ours_converged", r.converged},
                     {"ours_seconds_in_segment_bones", oc.seconds},
                     {"mismatch_vs_segment_bones", differ},
                     {"truth_voxels_total", count(p.truth, label)}});
    std::fprintf(stderr, "%-10s %9d unknowns  ours %.3f s (%d iterations)%s\n", name.c_str(), r.unknowns,
                 secs[1], r.iterations, differ ? "  MISMATCH vs segment_bones" : "");
    mismatched += differ > 0;
  }
  nlohmann::json index = {
      {"pose", "p00"},
      {"layout", "x fastest: numpy shape (nz, ny, nx); spacing (sx, sy, sz) mm"},
      {"spacing", {p.mri.spacing.x(), p.mri.spacing.y(), p.mri.spacing.z()}},
      {"beta", o.beta},
      {"tolerance", o.tolerance},
      {"margin_mm", o.margin_mm},
      {"normalise", {lo, hi}},
      {"weight", "w = max(1e-6, exp(-beta (g_i - g_j)^2)) / h^2 on g = (I - p1) / (p99 - p1)"},
      {"whole_hand_seconds", whole},
      {"whole_hand_threads", "TBB, all cores"},
      {"bones", bones}};
  std::ofstream(out / "index.json") << index.dump(1) << "\n";
  if (mismatched) {
    // Not the problems segment_bones solves: lib/seg changed how it builds them.
    std::fprintf(stderr, "error: %d bones differ from segment_bones' own result: update build_problem()\n",
                 mismatched);
    return 2;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"seg-0.5mm", "seg-0.5mm-incremental", "seg-0.5mm-fist"};
  if (argc < 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  log::set_level(log::Level::Quiet);
  try {
    const std::string c = argv[1];
    if (c == "export" && argc >= 3) return run_export(argv[2], std::vector<std::string>(argv + 3, argv + argc));
    if (argc != 2) return 1;
    if (c == "seg-0.5mm") return run_whole("p00", "hseg");
    if (c == "seg-0.5mm-fist") return run_whole("p01", "hseg-fist");
    if (c == "seg-0.5mm-incremental") return run_incremental();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
  return 1;
}
