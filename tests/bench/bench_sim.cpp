// The FEM core (lib/sim; issue 14's first step) on a real hand tet mesh: htet's mesh of the
// phantom (bench case htet-phantom's subject; the tets are made once and kept), its bone
// constraints as 10 N/mm springs to the bones placed by the truth rig, one quasi-static
// Newton solve from the rest shape. No hsim tool yet: this times what it will do per frame.
//   hand_bench_sim CASE    (cases: --list)
#include <cstring>
#include <filesystem>

#include "bench_util.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/json.h"
#include "hand/io/tet_io.h"
#include "hand/sim/assemble.h"
#include "hand/sim/static_solve.h"
#include "hand/tet/hand_tets.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// htet's outputs for the phantom, made once in the temp folder.
fs::path tets(const fs::path& subject) {
  const fs::path dir = fs::temp_directory_path() / "hand-bench-sim-tet";
  if (fs::exists(dir / "constraints.json")) return dir;
  const tet::HandTetInputs in =
      tet::read_hand_tet_inputs((subject / "skin/neutral.ply").string(), (subject / "truth/bones/p00/full").string(),
                                (subject / "truth/rig.json").string(), (subject / "skeleton.json").string());
  tet::write_hand_tets(dir.string(), tet::build_hand_tets(in, tet::HandTetOptions()), in.skeleton, {});
  return dir;
}

void run(const fs::path& subject, const rig::Angles& angles, const std::string& label) {
  const fs::path dir = tets(subject);
  const TetMesh mesh = io::read_tet_mesh((dir / "hand.vtu").string());
  const rig::Skeleton sk = rig::load_skeleton((subject / "skeleton.json").string());
  const rig::Rig rig = rig::load_rig((subject / "truth/rig.json").string());
  const std::vector<rig::Rigid> bone = rig::forward_kinematics(sk, rig, angles);
  std::vector<sim::Spring> springs;
  const nlohmann::json constraints = io::read_json((dir / "constraints.json").string());
  for (const auto& c : constraints["constraints"]) {
    const Eigen::Vector3d p(c["point"][0].get<double>(), c["point"][1].get<double>(), c["point"][2].get<double>());
    springs.push_back({c["vertex"].get<int>(), bone[sk.bone_index(c["bone"].get<std::string>())] * p, 10.0});
  }
  double pull = 0;
  for (const auto& sp : springs) pull = std::max(pull, (sp.target - mesh.V.row(sp.vertex).transpose()).norm());
  std::fprintf(stderr, "%zu springs, largest pull %.2f mm\n", springs.size(), pull);
  Timer t;
  const sim::ElasticModel model(mesh);
  const double setup = t.seconds();
  Eigen::MatrixXd X = mesh.V;
  t.reset();
  const sim::StaticSolveSummary s = model.num_vertices() ? sim::static_solve(model, springs, {}, X)
                                                         : sim::StaticSolveSummary();
  char size[128], q[256];
  std::snprintf(size, sizeof size, "%ld tets, %ld DOFs, %s", long(mesh.T.rows()), long(3 * mesh.V.rows()),
                label.c_str());
  std::snprintf(q, sizeof q, "%s, %d Newton steps, |g| %.2e -> %.2e, min J %.3f, factorize %.2f s, assemble %.2f s, setup %.2f s",
                sim::to_string(s.status), s.iterations, s.initial_gradient_norm, s.gradient_norm, s.min_J,
                s.factorize_seconds, s.assemble_seconds, setup);
  bench::report("sim static", size, t.seconds(), q);
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"sim-hand-pip30"};
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  if (std::strcmp(argv[1], "sim-hand-pip30")) return 1;
  log::set_level(log::Level::Quiet);
  phantom::PhantomOptions o;
  o.voxel_mm = 2.0;  // as bench htet-phantom: the same cached subject
  o.poses = 2;
  o.pictures = false;
  const fs::path subject = bench::cached_phantom("HAND_BENCH_TET_SUBJECT", o, "hand-bench-tet-phantom");
  run(subject, {{"pip2_flex", 30.0}, {"pip3_flex", 30.0}, {"pip4_flex", 30.0}, {"pip5_flex", 30.0}},
      "PIP II-V flexed 30 deg");
  return 0;
}
