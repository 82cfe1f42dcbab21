#include "hand/io/output.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "hand/core/error.h"

namespace fs = std::filesystem;

namespace hand::io {
namespace {
std::atomic<int> g_counter{0};
}

StagedFile::StagedFile(const std::string& path) : path_(path) {
  fs::path p(path);
  if (p.filename().empty()) throw Error(path, "output path names no file");
  std::error_code ec;
  if (p.has_parent_path()) {
    fs::create_directories(p.parent_path(), ec);
    if (ec) throw Error(path, "cannot create the output folder: " + ec.message());
  }
  temp_ = (p.parent_path() / (".tmp-" + std::to_string(getpid()) + "-" +
                              std::to_string(g_counter++) + "-" + p.filename().string()))
              .string();
}

StagedFile::~StagedFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

void StagedFile::commit() {
  std::error_code ec;
  if (!fs::is_regular_file(temp_, ec)) throw Error(path_, "writing failed: no output was produced");
  fs::rename(temp_, path_, ec);
  if (ec) throw Error(path_, "cannot move the finished file into place: " + ec.message());
  committed_ = true;
}

StagedFolder::StagedFolder(const std::string& folder, Mode mode) : mode_(mode) {
  fs::path p = fs::absolute(folder).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();
  path_ = p.string();
  // The outermost folder this run creates, removed again on failure.
  for (fs::path q = p.parent_path(); !q.empty() && !fs::exists(q); q = q.parent_path())
    created_ = q.string();
  std::error_code ec;
  fs::create_directories(p.parent_path(), ec);
  if (ec) throw Error(p.parent_path().string(), "cannot create the folder: " + ec.message());
  const std::string stem = ".tmp-" + std::to_string(getpid()) + "-" + p.filename().string();
  temp_ = (p.parent_path() / stem).string();
  old_ = (p.parent_path() / (stem + "-old")).string();
  fs::remove_all(temp_, ec);
  fs::remove_all(old_, ec);
  fs::create_directory(temp_, ec);
  if (ec) throw Error(temp_, "cannot create the staging folder: " + ec.message());
}

StagedFolder::~StagedFolder() {
  std::error_code ec;
  fs::remove_all(temp_, ec);
  if (committed_) return;
  for (const auto& f : moved_) fs::remove(f, ec);
  if (made_final_) fs::remove_all(path_, ec);
  if (fs::exists(old_, ec)) fs::rename(old_, path_, ec);
  if (!created_.empty()) fs::remove_all(created_, ec);
}

std::string StagedFolder::file(const std::string& name) const {
  const fs::path f = fs::path(temp_) / name;
  std::error_code ec;
  fs::create_directories(f.parent_path(), ec);
  if (ec) throw Error(f.parent_path().string(), "cannot create the folder: " + ec.message());
  return f.string();
}

void StagedFolder::move_into_place() {
  if (placed_) return;
  std::error_code ec;
  if (fs::exists(path_) && !fs::is_directory(path_)) throw Error(path_, "exists and is not a folder");
  if (fs::exists(path_) && mode_ == Mode::Replace) {
    fs::remove_all(old_, ec);
    fs::rename(path_, old_, ec);
    if (ec) throw Error(path_, "cannot move the old folder aside: " + ec.message());
  }
  if (!fs::exists(path_)) {
    fs::rename(temp_, path_, ec);
    if (ec) throw Error(path_, "cannot move the finished folder into place: " + ec.message());
    made_final_ = placed_ = true;
    return;
  }
  for (const auto& e : fs::directory_iterator(temp_)) {
    const fs::path to = fs::path(path_) / e.path().filename();
    fs::rename(e.path(), to, ec);
    if (ec) throw Error(to.string(), "cannot move the file into place: " + ec.message());
    moved_.push_back(to.string());
  }
  placed_ = true;
}

void StagedFolder::commit() {
  move_into_place();
  committed_ = true;
  std::error_code ec;
  fs::remove_all(old_, ec);
}

std::string extension(const std::string& path) {
  std::string name = fs::path(path).filename().string();
  std::transform(name.begin(), name.end(), name.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* compound : {".nii.gz", ".tar.gz"}) {
    std::string c(compound);
    if (name.size() > c.size() && name.compare(name.size() - c.size(), c.size(), c) == 0) return c;
  }
  auto dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) return "";
  return name.substr(dot);
}

void require_readable_file(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path, "no such file");
  if (fs::is_directory(path, ec)) throw Error(path, "is a folder, expected a file");
  auto size = fs::file_size(path, ec);
  if (ec) throw Error(path, "cannot read: " + ec.message());
  if (size == 0) throw Error(path, "file is empty");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw Error(path, "cannot open for reading");
}

std::string read_text_file(const std::string& path) {
  require_readable_file(path);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw Error(path, "read error");
  return s.str();
}

void write_bytes(const std::string& temp, const std::string& bytes, const std::string& path) {
  std::ofstream f(temp, std::ios::binary);
  if (!f) throw Error(path, "cannot open for writing");
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  f.flush();
  if (!f) throw Error(path, "write error (disk full?)");
}

void write_text_file(const std::string& path, const std::string& text) {
  StagedFile out(path);
  write_bytes(out.temp(), text, path);
  out.commit();
}

}  // namespace hand::io
