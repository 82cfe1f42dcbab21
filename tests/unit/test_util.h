#pragma once
// Small fixtures shared by the unit tests.
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>

namespace hand::test {

/// A fresh folder under the system temp dir, removed with everything in it at scope end.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> n{0};
    path_ = std::filesystem::temp_directory_path() /
            ("mrihand-test-" + std::to_string(getpid()) + "-" + std::to_string(n++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// True when no staged ".tmp-*" file was left behind in `folder`.
inline bool folder_has_no_temp_files(const std::string& folder) {
  std::error_code ec;
  if (!std::filesystem::exists(folder, ec)) return true;
  for (const auto& e : std::filesystem::directory_iterator(folder))
    if (e.path().filename().string().rfind(".tmp-", 0) == 0) return false;
  return true;
}

/// The shared real-data folder (../shared/data), or "" when it is absent.
inline std::string data_dir() {
#ifdef HAND_TEST_DATA_DIR
  std::error_code ec;
  if (std::filesystem::is_directory(HAND_TEST_DATA_DIR, ec)) return HAND_TEST_DATA_DIR;
#endif
  return "";
}

}  // namespace hand::test
