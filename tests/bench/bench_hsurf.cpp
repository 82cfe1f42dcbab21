// hsurf benchmark (issue 4, "hsurf for the whole skeleton: seconds and triangle count"):
// the 27-bone skeleton of a 0.5 mm phantom made in-process (2 poses, coarse skins), meshed
// from its truth label maps with the default options; the meshes compared with the truth
// meshes. Only the meshing is timed (label_surfaces: implicit functions, CGAL meshing,
// smoothing, quality checks), not the phantom nor the comparison.
//   hand_bench_hsurf CASE    (cases: --list)
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>

#include "bench_util.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/surface_distance.h"
#include "hand/phantom/phantom.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/label_surface.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// Meshes one truth label map and prints one benchmark row.
void run(const fs::path& subject, const rig::Skeleton& skeleton, const std::string& map,
         const std::string& kind, int threads) {
  const Volume labels = io::read_volume((subject / "truth/seg" / (map + ".nii.gz")).string());
  const std::vector<int> ids = seg::present_labels(labels);
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  std::vector<seg::LabelSurfaceSummary> sums;
  Timer t;
  const std::vector<TriMesh> meshes = seg::label_surfaces(labels, ids, {}, &sums);
  const double seconds = t.seconds();
  limit.reset();
  long triangles = 0, samples = 0;
  int failed = 0;
  double sum = 0, hausdorff = 0;
  const std::string pose = map.substr(0, 3);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    triangles += sums[i].faces;
    failed += sums[i].status != seg::SurfaceStatus::Ok;
    const int b = skeleton.bone_with_label(ids[i]);
    if (b < 0 || meshes[i].F.rows() == 0) continue;
    const TriMesh truth = io::read_mesh(
        (subject / "truth/bones" / pose / kind / (skeleton.bones[b].name + ".obj")).string());
    const mesh::SurfaceDistance d = mesh::surface_distance(meshes[i], truth);
    const long n = d.a_to_b.samples + d.b_to_a.samples;
    sum += d.mean * n;
    samples += n;
    hausdorff = std::max(hausdorff, d.hausdorff);
  }
  char size[96], q[160];
  std::snprintf(size, sizeof size, "%zu bones, %s %s, 0.5 mm, %s", ids.size(), pose.c_str(), kind.c_str(),
                threads == 1 ? "1 thread" : "all cores");
  std::snprintf(q, sizeof q, "%ld tris, mean %.3f mm, Hausdorff %.3f mm to truth, %d failed", triangles,
                samples ? sum / samples : 0.0, hausdorff, failed);
  bench::report("hsurf", size, seconds, q);
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"hsurf-0.5mm"};
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  if (std::strcmp(argv[1], "hsurf-0.5mm")) return 1;
  log::set_level(log::Level::Quiet);
  phantom::PhantomOptions o;
  o.voxel_mm = 0.5;
  o.poses = 2;
  o.skin_facet_mm = 1.5;
  o.truth_skin_facet_mm = 3;
  o.pictures = false;
  const fs::path dir = fs::temp_directory_path() / ("hand-bench-hsurf-" + std::to_string(getpid()));
  const rig::Skeleton skeleton = rig::default_skeleton();
  phantom::make_phantom(dir.string(), skeleton, o);
  run(dir, skeleton, "p00-full", "full", 0);           // the whole skeleton: the figure
  run(dir, skeleton, "p00-cancellous", "cancellous", 0);
  run(dir, skeleton, "p00-full", "full", 1);           // the parallel speed-up
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
