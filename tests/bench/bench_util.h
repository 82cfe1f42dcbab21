#pragma once
// What every benchmark program prints: one JSON line per case, read by scripts/bench.sh.
#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "anatomy.h"
#include "hand/phantom/phantom.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "poses.h"

namespace hand::bench {

/// Peak resident memory of this process so far, MB.
inline double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

/// Whether the subject in DIR is what the current phantom code makes with options O: its
/// truth/transforms.json equals the truth rig's forward kinematics of the built-in poses. A
/// subject cached by older code (another anatomy, other poses) would otherwise be benchmarked
/// silently in place of the current hand.
inline bool phantom_is_current(const std::filesystem::path& dir, const phantom::PhantomOptions& o) {
  try {
    const rig::Skeleton sk = rig::default_skeleton();
    phantom::Anatomy anatomy = phantom::build_anatomy(sk);
    phantom::spread_fingers(anatomy, o.spread_deg);
    const rig::Rig truth = phantom::build_truth_rig(anatomy, o.seed);
    const rig::PoseTransforms have = rig::load_transforms((dir / "truth" / "transforms.json").string());
    std::vector<phantom::PoseSpec> poses = phantom::builtin_poses();
    poses.resize(static_cast<std::size_t>(o.poses));
    const rig::PoseTransforms want = phantom::pose_transforms(sk, truth, poses, o.seed);
    if (have.poses.size() != want.poses.size()) return false;
    for (const auto& [pose, bones] : want.poses)
      for (const auto& [bone, T] : bones)
        if (!have.poses.at(pose).at(bone).matrix().isApprox(T.matrix(), 1e-9)) return false;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

/// The phantom subject a benchmark reads: $ENV_VAR when set (an existing subject made with the
/// same options), else made under the system temp dir as NAME and kept, and remade when the
/// phantom code has changed since. make_phantom moves its staging folder into place only on
/// success, so a folder with skeleton.json is complete.
inline std::string cached_phantom(const char* env_var, const phantom::PhantomOptions& o, const std::string& name) {
  if (const char* given = std::getenv(env_var)) return given;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / name;
  if (!std::filesystem::exists(dir / "skeleton.json") || !phantom_is_current(dir, o)) {
    std::fprintf(stderr, "making the phantom %s (once for this phantom code)\n", dir.c_str());
    phantom::make_phantom(dir.string(), rig::default_skeleton(), o, /*replace=*/true);
  }
  return dir.string();
}

/// {"stage": ..., "size": ..., "seconds": ..., "peak_mb": ..., "quality": ...}
inline void report(const std::string& stage, const std::string& size, double seconds,
                   const std::string& quality) {
  std::printf("{\"stage\": \"%s\", \"size\": \"%s\", \"seconds\": %.6f, \"peak_mb\": %.1f, "
              "\"quality\": \"%s\"}\n",
              stage.c_str(), size.c_str(), seconds, peak_mb(), quality.c_str());
  std::fflush(stdout);
}

}  // namespace hand::bench
