#pragma once
// What every benchmark program prints: one JSON line per case, read by scripts/bench.sh.
#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "hand/phantom/phantom.h"
#include "hand/rig/skeleton.h"

namespace hand::bench {

/// Peak resident memory of this process so far, MB.
inline double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

/// The phantom subject a benchmark reads: $ENV_VAR when set (an existing subject made with the
/// same options), else made once under the system temp dir as NAME and kept. make_phantom moves
/// its staging folder into place only on success, so a folder with skeleton.json is complete.
inline std::string cached_phantom(const char* env_var, const phantom::PhantomOptions& o, const std::string& name) {
  if (const char* given = std::getenv(env_var)) return given;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / name;
  if (!std::filesystem::exists(dir / "skeleton.json")) {
    std::fprintf(stderr, "making the phantom %s (once)\n", dir.c_str());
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
