// htet benchmark (issue 13): the whole tet stage on a phantom's neutral skin (default 0.45 mm
// facets, 260k triangles, the paper's scan class after simplification), truth full bones and
// truth rig; rows for the whole stage and its timed steps (sweep, TetGen, skin remeshing).
// Case htet-myohand does the same with the MyoHand bones (skipped without ../shared/data).
//   hand_bench_tet CASE    (cases: --list)
//   hand_bench_tet export DIR   htet's outputs for the phantom case in DIR (for bench_tetwild.py)
#include <cstring>
#include <filesystem>

#include "bench_util.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/tet/hand_tets.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

tet::HandTetInputs inputs(const std::string& subject) {
  const fs::path s(subject);
  return tet::read_hand_tet_inputs((s / "skin/neutral.ply").string(), (s / "truth/bones/p00/full").string(),
                                   (s / "truth/rig.json").string(), (s / "skeleton.json").string());
}

void run(const std::string& subject, const std::string& label) {
  const tet::HandTetInputs in = inputs(subject);
  Timer t;
  const tet::HandTets r = tet::build_hand_tets(in, tet::HandTetOptions());
  const double seconds = t.seconds();
  const auto& f = r.figures;
  char q[256];
  std::snprintf(q, sizeof q, "%d tets, %d vertices, min dihedral %.2f deg, %d skin + %d inner faces, %zu constrained",
                f["tets"].get<int>(), f["vertices"].get<int>(), f["quality"]["min_dihedral_deg"].get<double>(),
                f["outer"]["faces"].get<int>(), f["inner"]["faces"].get<int>(), r.constraints.size());
  bench::report("htet", label + ", whole stage", seconds, q);
  for (const char* step : {"remesh_skin", "inner", "tetgen", "sweep", "materials"})
    bench::report("htet " + std::string(step), label, r.seconds.at(step), "");
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"htet-phantom", "htet-myohand"};
  if (argc == 3 && !std::strcmp(argv[1], "export")) {
    log::set_level(log::Level::Quiet);
    phantom::PhantomOptions o;
    o.voxel_mm = 2.0;
    o.poses = 2;
    o.pictures = false;
    const tet::HandTetInputs in = inputs(bench::cached_phantom("HAND_BENCH_TET_SUBJECT", o, "hand-bench-tet-phantom"));
    const tet::HandTets r = tet::build_hand_tets(in, tet::HandTetOptions());
    tet::write_hand_tets(argv[2], r, in.skeleton, {});
    return 0;
  }
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  log::set_level(log::Level::Quiet);
  phantom::PhantomOptions o;
  o.voxel_mm = 2.0;  // the scans are not used; the skin and the truth meshes do not depend on it
  o.poses = 2;
  o.pictures = false;
  if (!std::strcmp(argv[1], "htet-phantom")) {
    run(bench::cached_phantom("HAND_BENCH_TET_SUBJECT", o, "hand-bench-tet-phantom"), "phantom skin 260k tris");
    return 0;
  }
  if (!std::strcmp(argv[1], "htet-myohand")) {
    const fs::path data = fs::path(HAND_BENCH_DATA_DIR) / "myohand";
    if (!fs::exists(data / "placement.json")) return 0;
    o.bones_dir = data.string();
    // phantom_is_current knows the procedural bones only: a MyoHand subject is made once.
    const char* given = std::getenv("HAND_BENCH_TET_MYO_SUBJECT");
    const fs::path dir = given ? fs::path(given) : fs::temp_directory_path() / "hand-bench-tet-myohand";
    if (!fs::exists(dir / "skeleton.json")) phantom::make_phantom(dir.string(), rig::default_skeleton(), o, true);
    run(dir.string(), "MyoHand bones");
    return 0;
  }
  return 1;
}
