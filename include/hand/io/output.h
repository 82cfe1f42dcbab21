#pragma once
#include <string>
#include <vector>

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

/// An output folder written under a hidden temporary name beside it (PARENT/.tmp-PID-NAME)
/// and put in place at the end, so that a failed run leaves neither a half-written folder
/// nor new empty parent folders. Mode::Replace swaps the new folder in for an old one (a
/// folder the stage owns: reg/, tet/); Mode::Merge moves the files in one by one, and other
/// files of an existing folder stay (a folder the user names: --out DIR).
///
///   io::StagedFolder out(subject::reg_dir(dir));
///   io::write_mesh(out.file("p01/mc1.obj"), V, F);
///   out.commit();
///
/// Several folders that must land together: move_into_place() each, then commit() each;
/// the destructor of a folder not committed undoes its move (and removes the temporary).
class StagedFolder {
 public:
  enum class Mode { Replace, Merge };
  /// Creates the parent folders and the empty temporary; throws hand::Error naming them.
  explicit StagedFolder(const std::string& folder, Mode mode = Mode::Replace);
  ~StagedFolder();
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;

  /// Where to write now: the temporary folder.
  const std::string& temp() const { return temp_; }
  /// temp()/name, its parent folders created (name may hold a '/').
  std::string file(const std::string& name) const;
  /// The final folder.
  const std::string& path() const { return path_; }
  /// The staged files into the final folder (Replace: the old folder set aside); throws
  /// hand::Error naming the folder or file that could not be moved.
  void move_into_place();
  /// move_into_place() unless done; then the move stays and a replaced folder is removed.
  void commit();

 private:
  std::string path_, temp_, old_, created_;
  Mode mode_;
  std::vector<std::string> moved_;
  bool placed_ = false, made_final_ = false, committed_ = false;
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
