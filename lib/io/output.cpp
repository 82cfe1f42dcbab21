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
