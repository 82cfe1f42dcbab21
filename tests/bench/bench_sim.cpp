// The FEM core (lib/sim; issue 14's first step) on a real hand tet mesh: htet's mesh of the
// phantom (bench case htet-phantom's subject; the tets are made once and kept), its bone
// constraints as 10 N/mm springs to the bones placed by the truth rig, one quasi-static
// Newton solve from the rest shape. No hsim tool yet: this times what it will do per frame.
//   hand_bench_sim CASE         (cases: --list)
//   hand_bench_sim export DIR [DEG]   sim-hand-pip30's mesh and springs with PIP II-V flexed
//                               DEG (default 20) as text files, and our plain-StVK solution
//                               of it, for scripts/bench_pbat.py
// Cases sim-size-* solve the same pose on coarser and finer meshes of the same subject (htet
// with other remeshing targets), for the cost per Newton step against mesh size.
#include <cstring>
#include <filesystem>
#include <fstream>

#include "bench_util.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/json.h"
#include "hand/io/tet_io.h"
#include "hand/sim/assemble.h"
#include "hand/sim/simulate.h"
#include "hand/sim/static_solve.h"
#include "hand/rig/ik.h"
#include "hand/io/mesh_io.h"
#include "hand/tet/hand_tets.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// PIP flexion of the export for the plain-StVK peer: at 30 degrees plain StVK (no volume term)
// collapses tets in the flexion creases to J ~ 1e-12 and its line search fails after 27 steps;
// at 20 it converges in 5 (min J 0.32).
constexpr double kExportDegrees = 20;

rig::Angles pip_flexed(double degrees) {
  return {{"pip2_flex", degrees}, {"pip3_flex", degrees}, {"pip4_flex", degrees}, {"pip5_flex", degrees}};
}

// htet's outputs for the phantom, made once in the temp folder as NAME.
fs::path tets(const fs::path& subject, const std::string& name, const tet::HandTetOptions& o) {
  const fs::path dir = fs::temp_directory_path() / name;
  if (fs::exists(dir / "constraints.json")) return dir;
  std::fprintf(stderr, "making the tet mesh %s (once)\n", dir.c_str());
  const tet::HandTetInputs in =
      tet::read_hand_tet_inputs((subject / "skin/neutral.ply").string(), (subject / "truth/bones/p00/full").string(),
                                (subject / "truth/rig.json").string(), (subject / "skeleton.json").string());
  tet::write_hand_tets(dir.string(), tet::build_hand_tets(in, o), in.skeleton, {});
  return dir;
}

// A size case: htet's remeshing targets (mm) for the skin away from and at the creases and
// for the bones (htet's defaults: 2.5, 0.5, 2.5 give sim-hand-pip30's 151,591 tets).
struct SizeCase {
  const char* name;
  double skin_coarse_mm, skin_fine_mm, bone_mm;
};

tet::HandTetOptions size_options(const SizeCase& c) {
  tet::HandTetOptions o;
  o.skin.coarse_mm = c.skin_coarse_mm;
  o.skin.fine_mm = c.skin_fine_mm;
  o.bone_mm = c.bone_mm;
  return o;
}

// The cache folder of a size case's mesh, named by its targets.
std::string size_mesh_name(const SizeCase& c) {
  char name[96];
  std::snprintf(name, sizeof name, "hand-bench-sim-tet-%g-%g-%g", c.skin_coarse_mm, c.skin_fine_mm, c.bone_mm);
  return name;
}

// The mesh and its bone constraints as springs to the bones posed by the truth rig.
struct Problem {
  TetMesh mesh;
  std::vector<sim::Spring> springs;
};

Problem load_problem(const fs::path& subject, const fs::path& dir, const rig::Angles& angles) {
  Problem p{io::read_tet_mesh((dir / "hand.vtu").string()), {}};
  const rig::Skeleton sk = rig::load_skeleton((subject / "skeleton.json").string());
  const rig::Rig rig = rig::load_rig((subject / "truth/rig.json").string());
  const std::vector<rig::Rigid> bone = rig::forward_kinematics(sk, rig, angles);
  const nlohmann::json constraints = io::read_json((dir / "constraints.json").string());
  for (const auto& c : constraints["constraints"]) {
    const Eigen::Vector3d q(c["point"][0].get<double>(), c["point"][1].get<double>(), c["point"][2].get<double>());
    p.springs.push_back({c["vertex"].get<int>(), bone[sk.bone_index(c["bone"].get<std::string>())] * q, 10.0});
  }
  double pull = 0;
  for (const auto& sp : p.springs) pull = std::max(pull, (sp.target - p.mesh.V.row(sp.vertex).transpose()).norm());
  std::fprintf(stderr, "%ld tets, %zu springs, largest pull %.2f mm\n", long(p.mesh.T.rows()), p.springs.size(), pull);
  return p;
}

std::string mesh_size(const TetMesh& mesh) {
  return std::to_string(mesh.T.rows()) + " tets, " + std::to_string(3 * mesh.V.rows()) + " DOFs";
}

// One quasi-static solve from the rest shape; the model's setup is timed apart.
struct Solve {
  sim::StaticSolveSummary s;
  Eigen::MatrixXd X;
  double setup = 0;
};

Solve solve(const Problem& p, double volume_weight) {
  Timer t;
  const sim::ElasticModel model(p.mesh, volume_weight);
  Solve r{{}, p.mesh.V, t.seconds()};
  if (model.num_vertices()) r.s = sim::static_solve(model, p.springs, {}, r.X);
  return r;
}

void run_pip30(const fs::path& subject) {
  const Problem p = load_problem(subject, tets(subject, "hand-bench-sim-tet", {}), pip_flexed(30));
  const Solve r = solve(p, 1);
  const sim::StaticSolveSummary& s = r.s;
  char q[320];
  std::snprintf(q, sizeof q,
                "%s, %d Newton steps, |g| %.2e -> %.2e, energy %.6f N mm, min J %.3f, factorize %.2f s, "
                "assemble %.2f s (%.3f s each), setup %.2f s",
                sim::to_string(s.status), s.iterations, s.initial_gradient_norm, s.gradient_norm, s.energy, s.min_J,
                s.factorize_seconds, s.assemble_seconds, s.assemble_seconds / (s.iterations + 1), r.setup);
  bench::report("sim static", mesh_size(p.mesh) + ", PIP II-V flexed 30 deg", s.seconds, q);
}

// The pip30 pose on a size case's mesh; reports seconds per Newton step (its "seconds"), one
// factorization and one assembly.
void run_size(const fs::path& subject, const SizeCase& c) {
  const Problem p = load_problem(subject, tets(subject, size_mesh_name(c), size_options(c)), pip_flexed(30));
  const Solve r = solve(p, 1);
  const sim::StaticSolveSummary& s = r.s;
  const int steps = std::max(s.iterations, 1);
  char q[320];
  std::snprintf(q, sizeof q,
                "%s in %d Newton steps (%.2f s), min J %.3f; per step: factorize %.3f s, assemble %.3f s; "
                "analyze %.2f s; targets %g/%g/%g mm",
                sim::to_string(s.status), s.iterations, s.seconds, s.min_J, s.factorize_seconds / steps,
                s.assemble_seconds / (s.iterations + 1), s.analyze_seconds, c.skin_coarse_mm, c.skin_fine_mm,
                c.bone_mm);
  bench::report("sim Newton step", mesh_size(p.mesh) + ", PIP II-V 30 deg", s.seconds / steps, q);
}

template <class Row>
void write_rows(const fs::path& path, Eigen::Index rows, Row&& row) {
  std::ofstream f(path);
  f.precision(17);
  for (Eigen::Index i = 0; i < rows; ++i) row(f, i);
  if (!f) throw Error("cannot write " + path.string());
}

// The sim-hand-pip30 problem for a peer (scripts/bench_pbat.py): rest.txt (#V x y z mm),
// tets.txt (#T a b c d), materials.txt (#T E_Pa nu), springs.txt (vertex, target x y z mm,
// N/mm), and our solve with plain StVK (volume_weight 0): ours.txt (#V solved x y z) and
// ours.json (timings and energy).
void export_problem(const fs::path& subject, const fs::path& out, double degrees) {
  const Problem p = load_problem(subject, tets(subject, "hand-bench-sim-tet", {}), pip_flexed(degrees));
  fs::create_directories(out);
  const TetMesh& m = p.mesh;
  const sim::ElasticModel materials(m);
  write_rows(out / "rest.txt", m.V.rows(), [&](std::ostream& f, Eigen::Index i) {
    f << m.V(i, 0) << ' ' << m.V(i, 1) << ' ' << m.V(i, 2) << '\n';
  });
  write_rows(out / "tets.txt", m.T.rows(), [&](std::ostream& f, Eigen::Index i) {
    f << m.T(i, 0) << ' ' << m.T(i, 1) << ' ' << m.T(i, 2) << ' ' << m.T(i, 3) << '\n';
  });
  // E and nu back from the Lamé parameters the model uses (the mesh may carry a material table).
  write_rows(out / "materials.txt", m.T.rows(), [&](std::ostream& f, Eigen::Index i) {
    const sim::Lame& l = materials.rest()[static_cast<std::size_t>(i)].lame;
    const double nu = l.lambda / (2 * (l.lambda + l.mu)), E = 2 * l.mu * (1 + nu) * 1e6;
    f << E << ' ' << nu << '\n';
  });
  write_rows(out / "springs.txt", static_cast<Eigen::Index>(p.springs.size()), [&](std::ostream& f, Eigen::Index i) {
    const sim::Spring& s = p.springs[static_cast<std::size_t>(i)];
    f << s.vertex << ' ' << s.target(0) << ' ' << s.target(1) << ' ' << s.target(2) << ' ' << s.stiffness << '\n';
  });
  const Solve r = solve(p, 0);
  write_rows(out / "ours.txt", r.X.rows(), [&](std::ostream& f, Eigen::Index i) {
    f << r.X(i, 0) << ' ' << r.X(i, 1) << ' ' << r.X(i, 2) << '\n';
  });
  const sim::StaticSolveSummary& s = r.s;
  const nlohmann::json j = {{"status", sim::to_string(s.status)}, {"iterations", s.iterations},
                            {"seconds", s.seconds}, {"assemble_seconds", s.assemble_seconds},
                            {"factorize_seconds", s.factorize_seconds}, {"analyze_seconds", s.analyze_seconds},
                            {"energy", s.energy}, {"elastic_energy", s.elastic_energy},
                            {"initial_gradient_norm", s.initial_gradient_norm}, {"gradient_norm", s.gradient_norm},
                            {"min_J", s.min_J}, {"tets", m.T.rows()}, {"vertices", m.V.rows()},
                            {"pip_flexion_deg", degrees}, {"peak_mb", bench::peak_mb()},
                            {"gradient_tolerance", sim::StaticSolveOptions().gradient_tolerance}};
  std::ofstream(out / "ours.json") << j.dump(1) << '\n';
}

}  // namespace

// hsim's frame loop over the paper's thumb opposition (hrig ik --opposition: 2 s at 25 fps)
// on a size case's mesh: median seconds and Newton iterations per frame, one factorization and
// one assembly, contacts, peak memory.
void run_opposition(const fs::path& subject, const SizeCase& c) {
  const fs::path dir = tets(subject, "spread8-" + size_mesh_name(c), size_options(c));
  const sim::SimInputs in = sim::read_sim_inputs(dir.string(), (subject / "truth/rig.json").string(),
                                                 (subject / "skeleton.json").string());
  std::map<std::string, Eigen::MatrixXd> bones;
  for (const rig::Bone& b : in.skeleton.bones) {
    const fs::path m = subject / "truth/bones/p00/full" / (b.name + ".obj");
    if (fs::exists(m)) bones[b.name] = io::read_mesh(m.string()).V;
  }
  rig::OppositionOptions oo;
  oo.duration_s = 2;
  std::vector<rig::Angles> frames;
  rig::opposition_sequence(in.skeleton, in.rig, rig::fingertip_pads(in.skeleton, in.rig, bones), oo, frames);
  sim::SimOptions so;
  so.solve.max_iterations = 100;  // as cli.hsim_opposition: the contact frames need more than 50
  const sim::Simulator simulator(in, so);
  Eigen::MatrixXd X = in.mesh.V;
  rig::Angles from;
  std::vector<double> seconds, iterations, factorize, assemble;
  int converged = 0, self_contacts = 0;
  double penetration = 0, self_penetration = 0;
  Timer total;
  for (const rig::Angles& to : frames) {
    const sim::FrameResult r = simulator.solve(from, to, X);
    from = to;
    seconds.push_back(r.seconds);
    iterations.push_back(r.newton_iterations);
    if (r.factorizations) factorize.push_back(r.factorize_seconds / r.factorizations);
    assemble.push_back(r.assemble_seconds / (r.newton_iterations + r.continuation_steps));
    converged += r.converged;
    self_contacts = std::max(self_contacts, r.self_contacts);
    penetration = std::max(penetration, r.max_penetration_mm);
    self_penetration = std::max(self_penetration, r.max_self_penetration_mm);
  }
  auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  char q[400];
  std::snprintf(q, sizeof q,
                "%d of %zu frames converged; per frame (median): %.0f Newton steps, %.2f s; per step: factorize "
                "%.3f s, assemble %.3f s; bone penetration <= %.3f mm, skin %.3f mm, up to %d self contacts; "
                "whole run %.0f s",
                converged, frames.size(), median(iterations), median(seconds), median(factorize), median(assemble),
                penetration, self_penetration, self_contacts, total.seconds());
  bench::report("sim opposition", mesh_size(in.mesh) + ", thumb opposition 2 s at 25 fps", median(seconds), q);
}

int main(int argc, char** argv) {
  // Named by their tet counts on the cached phantom (38,464, 55,419, 97,318, 206,150). No
  // coarser case: the thin tissue over the bones keeps htet's mesh above about 33k tets (TetGen
  // -q2.5 on the 40k targets), and coarser targets (skin 6 mm; or skin 5, creases 1.25, bones
  // 4 mm) made the remeshed skin and bones intersect at the little fingertip.
  const SizeCase sizes[] = {{"sim-size-40k", 5.0, 2.0, 5.0},
                            {"sim-size-55k", 5.0, 1.0, 5.0},
                            {"sim-size-100k", 3.25, 0.65, 3.25},
                            {"sim-size-200k", 2.125, 0.425, 2.125}};
  const bool is_export = (argc == 3 || argc == 4) && !std::strcmp(argv[1], "export");
  if (!is_export && (argc != 2 || !std::strcmp(argv[1], "--list"))) {
    std::printf("sim-hand-pip30\nsim-opposition-40k\nsim-opposition-100k\n");
    for (const SizeCase& c : sizes) std::printf("%s\n", c.name);
    return argc == 2 ? 0 : 1;
  }
  log::set_level(log::Level::Quiet);
  phantom::PhantomOptions o;
  o.voxel_mm = 2.0;  // as bench htet-phantom: the same cached subject
  o.poses = 2;
  o.pictures = false;
  const fs::path subject = bench::cached_phantom("HAND_BENCH_TET_SUBJECT", o, "hand-bench-tet-phantom");
  try {
    if (is_export) {
      export_problem(subject, argv[2], argc == 4 ? std::atof(argv[3]) : kExportDegrees);
      return 0;
    }
    if (!std::strcmp(argv[1], "sim-opposition-40k") || !std::strcmp(argv[1], "sim-opposition-100k")) {
      // The fingers spread 8 degrees at rest: as built their skins are one up to the PIP joints,
      // and the opposition tears the tissue between index and middle finger (hphantom --spread).
      phantom::PhantomOptions spread = o;
      spread.spread_deg = 8;
      run_opposition(bench::cached_phantom("HAND_BENCH_SIM_SPREAD_SUBJECT", spread, "hand-bench-sim-spread8"),
                     sizes[argv[1][15] == '4' ? 0 : 2]);
      return 0;
    }
    if (!std::strcmp(argv[1], "sim-hand-pip30")) {
      run_pip30(subject);
      return 0;
    }
    for (const SizeCase& c : sizes)
      if (!std::strcmp(argv[1], c.name)) {
        run_size(subject, c);
        return 0;
      }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hand_bench_sim: %s\n", e.what());
    return 2;
  }
  return 1;
}
