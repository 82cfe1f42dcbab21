#include "hand/core/share.h"

#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "hand/core/config.h"
#include "hand/core/error.h"

namespace fs = std::filesystem;

namespace hand {

std::string share_dir() {
  if (const char* env = std::getenv("HAND_SHARE"); env && *env) return env;
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    fs::path installed = exe.parent_path().parent_path() / "share" / "mrihand";
    if (fs::is_directory(installed, ec)) return installed.string();
  }
  return HAND_SHARE_DIR;
}

std::string share_file(const std::string& name) {
  fs::path p = fs::path(share_dir()) / name;
  std::error_code ec;
  if (!fs::is_regular_file(p, ec))
    throw Error(p.string(), "shipped data file not found (set HAND_SHARE to the share/ folder)");
  return p.string();
}

}  // namespace hand
