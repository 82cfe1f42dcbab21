#pragma once
#include <string>

namespace hand::io {

/// An output file written under a temporary name in its destination folder and renamed
/// over the final path by commit(), so that a failed run never leaves a half-written file
/// (and Make never takes a failed step for a finished one). The temporary name keeps the
/// full extension (".nii.gz"), because format-guessing writers look at it. Parent folders
/// are created. Without commit() the temporary file is removed by the destructor.
class StagedFile {
 public:
  explicit StagedFile(const std::string& path);
  ~StagedFile();
  StagedFile(const StagedFile&) = delete;
  StagedFile& operator=(const StagedFile&) = delete;

  /// Where to write now.
  const std::string& temp() const { return temp_; }
  /// The final path.
  const std::string& path() const { return path_; }
  /// Renames temp() to path(); throws hand::Error if temp() is missing or the rename fails.
  void commit();

 private:
  std::string path_;
  std::string temp_;
  bool committed_ = false;
};

/// Lower-case extension including compound ones: "a/b.NII.GZ" -> ".nii.gz", "x.obj" -> ".obj".
std::string extension(const std::string& path);

/// Throws hand::Error naming the file when it does not exist, is a folder or is empty.
void require_readable_file(const std::string& path);

/// Whole file as bytes; throws hand::Error naming the file on failure.
std::string read_text_file(const std::string& path);

/// Writes `bytes` to `temp` (a StagedFile's temporary); errors name `path`, the final file.
void write_bytes(const std::string& temp, const std::string& bytes, const std::string& path);

/// Writes text through a StagedFile.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace hand::io
