#pragma once
// What every benchmark program prints: one JSON line per case, read by scripts/bench.sh.
#include <sys/resource.h>

#include <cstdio>
#include <string>

namespace hand::bench {

/// Peak resident memory of this process so far, MB.
inline double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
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
