// Foundation benchmarks: volume and mesh I/O at the sizes the pipeline handles, and the
// mesh checks hsurf and hinfo run. One case per process so that peak memory is the case's.
//   hand_bench_io CASE    (cases: list with --list)
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <random>

#include "bench_util.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/mesh_stats.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// A 0.5 mm grid of a smooth blob with noise: compresses like MRI, not like zeros.
Volume mri_like(int n) {
  Volume v(Eigen::Vector3i(n, n, n), Eigen::Vector3d(0.5, 0.5, 0.5));
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0, 0.05f);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        double x = (i - n / 2.0) / n, y = (j - n / 2.0) / n, z = (k - n / 2.0) / n;
        v.at(i, j, k) = static_cast<float>(std::exp(-8 * (x * x + y * y + z * z))) + noise(rng);
      }
  return v;
}

// A UV sphere of about `faces` triangles, radius 10 mm.
TriMesh sphere(int faces) {
  int rings = static_cast<int>(std::sqrt(faces / 2.0)), segs = 2 * rings / 2 * 2;
  segs = std::max(segs, 3);
  TriMesh m;
  m.V.resize(2 + (rings - 1) * segs, 3);
  m.V.row(0) << 0, 0, 10;
  m.V.row(1) << 0, 0, -10;
  for (int r = 1; r < rings; ++r)
    for (int s = 0; s < segs; ++s) {
      double th = M_PI * r / rings, ph = 2 * M_PI * s / segs;
      m.V.row(2 + (r - 1) * segs + s) << 10 * std::sin(th) * std::cos(ph),
          10 * std::sin(th) * std::sin(ph), 10 * std::cos(th);
    }
  std::vector<Eigen::Vector3i> F;
  auto id = [&](int r, int s) { return 2 + (r - 1) * segs + (s % segs); };
  for (int s = 0; s < segs; ++s) {
    F.emplace_back(0, id(1, s), id(1, s + 1));
    F.emplace_back(1, id(rings - 1, s + 1), id(rings - 1, s));
    for (int r = 1; r < rings - 1; ++r) {
      F.emplace_back(id(r, s), id(r + 1, s), id(r + 1, s + 1));
      F.emplace_back(id(r, s), id(r + 1, s + 1), id(r, s + 1));
    }
  }
  m.F.resize(F.size(), 3);
  for (std::size_t f = 0; f < F.size(); ++f) m.F.row(f) = F[f];
  return m;
}

void volume_case(const std::string& ext, int n) {
  fs::path dir = fs::temp_directory_path() / ("hand-bench-" + std::to_string(getpid()));
  fs::create_directories(dir);
  Volume v = mri_like(n);
  std::string path = (dir / ("v" + ext)).string();
  Timer t;
  io::write_volume(path, v);
  double w = t.seconds();
  t.reset();
  Volume r = io::read_volume(path);
  double rd = t.seconds();
  double mb = fs::file_size(path) / 1e6;
  fs::remove_all(dir);
  std::string size = std::to_string(n) + "^3";
  char q[96];
  std::snprintf(q, sizeof q, "%.1f MB on disk, identical=%s", mb, r.data == v.data ? "yes" : "NO");
  bench::report("io write " + ext, size, w, q);
  bench::report("io read " + ext, size, rd, q);
}

void mesh_case(const std::string& ext, int faces) {
  fs::path dir = fs::temp_directory_path() / ("hand-bench-" + std::to_string(getpid()));
  fs::create_directories(dir);
  TriMesh m = sphere(faces);
  std::string path = (dir / ("m" + ext)).string();
  Timer t;
  io::write_mesh(path, m);
  double w = t.seconds();
  t.reset();
  TriMesh r = io::read_mesh(path);
  double rd = t.seconds();
  double err = r.V.rows() == m.V.rows() ? (r.V - m.V).cwiseAbs().maxCoeff() : INFINITY;
  fs::remove_all(dir);
  std::string size = std::to_string(m.F.rows() / 1000) + "k tris";
  char q[64];
  std::snprintf(q, sizeof q, "max vertex error %.1e mm", err);
  bench::report("io write " + ext, size, w, q);
  bench::report("io read " + ext, size, rd, q);
}

void stats_case(int faces) {
  TriMesh m = sphere(faces);
  std::string size = std::to_string(m.F.rows() / 1000) + "k tris";
  Timer t;
  mesh::MeshStats s = mesh::mesh_stats(m.V, m.F);
  bench::report("mesh stats", size, t.seconds(), s.closed && s.manifold ? "closed manifold" : "BROKEN");
  t.reset();
  int n = mesh::count_self_intersections(m.V, m.F);
  bench::report("self-intersection test (CGAL)", size, t.seconds(),
                std::to_string(n) + " intersecting pairs");
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::function<void()>> cases = {
      {"nii-256", [] { volume_case(".nii", 256); }},
      {"niigz-256", [] { volume_case(".nii.gz", 256); }},
      {"mha-256", [] { volume_case(".mha", 256); }},
      {"obj-200k", [] { mesh_case(".obj", 200000); }},
      {"ply-200k", [] { mesh_case(".ply", 200000); }},
      {"stl-200k", [] { mesh_case(".stl", 200000); }},
      {"stats-200k", [] { stats_case(200000); }},
  };
  if (argc != 2 || !std::strcmp(argv[1], "--list")) {
    for (const auto& [name, f] : cases) std::printf("%s\n", name.c_str());
    return argc == 2 ? 0 : 1;
  }
  auto it = cases.find(argv[1]);
  if (it == cases.end()) {
    std::fprintf(stderr, "unknown case %s\n", argv[1]);
    return 1;
  }
  it->second();
  return 0;
}
