// hphantom benchmarks: the whole 12-pose subject at 1 mm and at 0.5 mm (the paper's voxel),
// and at 1 mm with the MyoHand bone meshes (--bones; listed only where ../shared/data has them).
//   hand_bench_phantom CASE    (cases: --list)
#include <unistd.h>

#include <cstring>
#include <filesystem>

#include "bench_util.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/phantom/phantom.h"

using namespace hand;

int main(int argc, char** argv) {
  const std::string myohand = std::string(HAND_BENCH_DATA_DIR) + "/myohand";
  const bool have_myohand = std::filesystem::exists(myohand + "/placement.json");
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : {"phantom-1mm", "phantom-0.5mm"}) std::printf("%s\n", c);
    if (have_myohand) std::printf("phantom-bones-1mm\n");
    return argc == 2 ? 0 : 1;
  }
  phantom::PhantomOptions o;
  const char* stage = "hphantom";
  if (!std::strcmp(argv[1], "phantom-1mm")) {
    o.voxel_mm = 1.0;
  } else if (!std::strcmp(argv[1], "phantom-0.5mm")) {
    o.voxel_mm = 0.5;
  } else if (!std::strcmp(argv[1], "phantom-bones-1mm") && have_myohand) {
    o.voxel_mm = 1.0;
    o.bones_dir = myohand;
    stage = "hphantom --bones myohand";
  } else {
    return 1;
  }
  log::set_level(log::Level::Quiet);
  auto dir = std::filesystem::temp_directory_path() / ("hand-bench-phantom-" + std::to_string(getpid()));
  Timer t;
  nlohmann::json f = phantom::make_phantom(dir.string(), rig::default_skeleton(), o);
  double s = t.seconds();
  std::filesystem::remove_all(dir);
  const auto& p0 = f["poses"][0]["dims"];
  char size[64], q[160];
  std::snprintf(size, sizeof size, "12 poses, p00 %dx%dx%d", p0[0].get<int>(), p0[1].get<int>(), p0[2].get<int>());
  double seeds = 0;
  for (const auto& p : f["poses"]) seeds = std::max(seeds, p["seed_fraction"].get<double>());
  std::snprintf(q, sizeof q, "skin %d tris, bones %d tris, seeds <= %.3f%%", f["skin_triangles"].get<int>(),
                f["truth_bone_triangles"].get<int>(), 100 * seeds);
  bench::report(stage, size, s, q);
  return 0;
}
