#pragma once
// Small fixtures shared by the unit tests.
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "hand/core/error.h"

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

/// Whole file as bytes ("" when unreadable).
inline std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

/// Writes a fixture file byte for byte (corrupt files included).
inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// Runs `f`, which must throw hand::Error whose message contains every one of `words`.
inline void expect_error(const std::function<void()>& f, const std::vector<std::string>& words) {
  try {
    f();
    ADD_FAILURE() << "no hand::Error thrown; expected one mentioning '" << words.front() << "'";
  } catch (const Error& e) {
    const std::string msg = e.what();
    for (const auto& w : words) EXPECT_NE(msg.find(w), std::string::npos) << msg;
  }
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
