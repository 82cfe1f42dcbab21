// VTK XML image data (.vti) through vtkXMLImageDataReader / vtkXMLImageDataWriter.
// Since VTK 9.0 both keep vtkImageData's DirectionMatrix in the "Direction" attribute of
// <ImageData>, so an oblique grid survives. World coordinates are taken as they are (RAS).
// VTK reports problems through error events; an observer on the reader, its executive and
// its XML parser turns them into hand::Error. Internal helpers (the zlib decompressor, XML
// elements) have no observer of their own: their messages reach vtkOutputWindow and
// vtkLogger, so while a file is read or written (VtkMessages below) the output window is
// observed too and stderr logging is off.
//
// Before VTK reads any voxels, the header is checked here: the extent against the file size,
// and the block table of compressed arrays, because vtkXMLDataParser trusts it: a block size
// of 0 divides by zero (SIGFPE, found by fuzzing) and a last block larger than the others
// indexes past the table. Only the voxel array is read (the others are deselected).
#include <vtkCommand.h>
#include <vtkDataArray.h>
#include <vtkDataArraySelection.h>
#include <vtkExecutive.h>
#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkLogger.h>
#include <vtkMatrix3x3.h>
#include <vtkNew.h>
#include <vtkOutputWindow.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkStreamingDemandDrivenPipeline.h>
#include <vtkType.h>
#include <vtkXMLDataElement.h>
#include <vtkXMLDataParser.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "volume_formats.h"

namespace fs = std::filesystem;

namespace hand::io::detail {
namespace {

/// Collects the first VTK error (and swallows warnings) of the objects it observes.
class ErrorCatcher : public vtkCommand {
 public:
  static ErrorCatcher* New() { return new ErrorCatcher; }
  void Execute(vtkObject*, unsigned long event, void* data) override {
    if (event == vtkCommand::ErrorEvent) {
      ++errors;
      if (message.empty() && data) message = static_cast<const char*>(data);
    }
  }
  /// The first error message without VTK's "ERROR: In FILE, line N\nvtkClass (0x...): ".
  std::string text() const {
    std::string m = message;
    const auto close = m.find("): ");
    if (close != std::string::npos) m = m.substr(close + 3);
    return trim(m);
  }
  int errors = 0;
  std::string message;
};

/// For its lifetime: VTK messages of objects without observers go to `catcher` instead of
/// stderr. Process-wide state (a VTK call in another thread meanwhile would be quiet too);
/// restored on destruction.
class VtkMessages {
 public:
  VtkMessages()
      : window_(vtkOutputWindow::GetInstance()),
        mode_(window_->GetDisplayMode()),
        verbosity_(vtkLogger::GetCurrentVerbosityCutoff()) {
    window_->SetDisplayMode(vtkOutputWindow::NEVER);
    vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);
    error_tag_ = window_->AddObserver(vtkCommand::ErrorEvent, catcher);
    warning_tag_ = window_->AddObserver(vtkCommand::WarningEvent, catcher);
  }
  ~VtkMessages() {
    window_->RemoveObserver(error_tag_);
    window_->RemoveObserver(warning_tag_);
    vtkLogger::SetStderrVerbosity(verbosity_);
    window_->SetDisplayMode(mode_);
  }
  VtkMessages(const VtkMessages&) = delete;
  VtkMessages& operator=(const VtkMessages&) = delete;

  vtkNew<ErrorCatcher> catcher;

 private:
  vtkSmartPointer<vtkOutputWindow> window_;
  int mode_;
  vtkLogger::Verbosity verbosity_;
  unsigned long error_tag_ = 0, warning_tag_ = 0;
};

bool sample_from_vtk(int type, Sample& s) {
  switch (type) {
    case VTK_UNSIGNED_CHAR: s = Sample::U8; return true;
    case VTK_CHAR:
    case VTK_SIGNED_CHAR: s = Sample::I8; return true;
    case VTK_UNSIGNED_SHORT: s = Sample::U16; return true;
    case VTK_SHORT: s = Sample::I16; return true;
    case VTK_UNSIGNED_INT: s = Sample::U32; return true;
    case VTK_INT: s = Sample::I32; return true;
    case VTK_UNSIGNED_LONG: s = sizeof(unsigned long) == 8 ? Sample::U64 : Sample::U32; return true;
    case VTK_LONG: s = sizeof(long) == 8 ? Sample::I64 : Sample::I32; return true;
    case VTK_UNSIGNED_LONG_LONG: s = Sample::U64; return true;
    case VTK_LONG_LONG: s = Sample::I64; return true;
    case VTK_ID_TYPE: s = sizeof(vtkIdType) == 8 ? Sample::I64 : Sample::I32; return true;
    case VTK_FLOAT: s = Sample::F32; return true;
    case VTK_DOUBLE: s = Sample::F64; return true;
    default: return false;
  }
}

int vtk_type(Sample s) {
  switch (s) {
    case Sample::U8: return VTK_UNSIGNED_CHAR;
    case Sample::I8: return VTK_SIGNED_CHAR;
    case Sample::U16: return VTK_UNSIGNED_SHORT;
    case Sample::I16: return VTK_SHORT;
    case Sample::U32: return VTK_UNSIGNED_INT;
    case Sample::I32: return VTK_INT;
    case Sample::U64: return VTK_UNSIGNED_LONG_LONG;
    case Sample::I64: return VTK_LONG_LONG;
    case Sample::F32: return VTK_FLOAT;
    case Sample::F64: return VTK_DOUBLE;
  }
  return VTK_FLOAT;
}

/// Reads raw or base64-encoded bytes from a file position (base64 skipping whitespace).
class HeaderBytes {
 public:
  HeaderBytes(const std::string& path, std::streamoff pos, bool base64)
      : in_(path, std::ios::binary), base64_(base64) {
    if (pos < 0) in_.setstate(std::ios::failbit);
    in_.seekg(pos);
  }
  bool read(unsigned char* out, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!base64_) {
        const int c = in_.get();
        if (c == EOF) return false;
        out[i] = static_cast<unsigned char>(c);
        continue;
      }
      if (next_ == available_ && !decode_quad()) return false;
      out[i] = quad_[next_++];
    }
    return true;
  }

 private:
  bool decode_quad() {
    unsigned v = 0;
    int got = 0, pad = 0;
    while (got < 4) {
      const int c = in_.get();
      if (c == EOF) return false;
      if (std::isspace(c)) continue;
      int d;
      if (c >= 'A' && c <= 'Z') d = c - 'A';
      else if (c >= 'a' && c <= 'z') d = c - 'a' + 26;
      else if (c >= '0' && c <= '9') d = c - '0' + 52;
      else if (c == '+') d = 62;
      else if (c == '/') d = 63;
      else if (c == '=') d = 0, ++pad;
      else return false;
      v = (v << 6) | static_cast<unsigned>(d);
      ++got;
    }
    quad_[0] = static_cast<unsigned char>(v >> 16);
    quad_[1] = static_cast<unsigned char>(v >> 8);
    quad_[2] = static_cast<unsigned char>(v);
    available_ = 3 - std::min(pad, 2);
    next_ = 0;
    return true;
  }
  std::ifstream in_;
  bool base64_;
  unsigned char quad_[3] = {0, 0, 0};
  int available_ = 0, next_ = 0;
};

/// Checks the block table of one compressed array (see the file comment).
void check_compression_header(const std::string& path, const std::string& array,
                              std::streamoff pos, bool base64, std::size_t word, bool swap,
                              std::size_t file_size) {
  HeaderBytes bytes(path, pos, base64);
  auto next = [&](std::uint64_t& value) {
    unsigned char b[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    if (!bytes.read(b, word)) return false;
    if (swap) std::reverse(b, b + word);
    if (word == 4) {
      std::uint32_t v32;
      std::memcpy(&v32, b, 4);
      value = v32;
    } else {
      std::memcpy(&value, b, 8);
    }
    return true;
  };
  const std::string what = "compressed array '" + array + "': ";
  std::uint64_t blocks, block_size, last_size;
  if (!next(blocks) || !next(block_size) || !next(last_size))
    throw Error(path, what + "truncated compression header");
  if (blocks > file_size / word + 1 || (blocks > 0 && block_size == 0) || last_size > block_size)
    throw Error(path, what + "corrupt compression header (" + std::to_string(blocks) +
                          " blocks of " + std::to_string(block_size) + " bytes, last " +
                          std::to_string(last_size) + ")");
  std::uint64_t total = 0;
  for (std::uint64_t b = 0; b < blocks; ++b) {
    std::uint64_t size;
    if (!next(size)) throw Error(path, what + "truncated compression header");
    total += size;
    if (size > file_size || total > file_size)
      throw Error(path, what + "compressed blocks are larger than the file (truncated?)");
  }
}

/// File offsets of the base64 text of every inline binary DataArray named `name` (VTK keeps
/// these positions private, so the tags are found in the text).
std::vector<std::streamoff> inline_binary_positions(const std::string& path,
                                                    const std::string& name) {
  const std::string text = read_binary_file(path);
  std::vector<std::streamoff> out;
  const std::size_t stop = text.find("<AppendedData");
  for (std::size_t p = text.find("<DataArray"); p < stop && p != std::string::npos;
       p = text.find("<DataArray", p + 1)) {
    const std::size_t close = text.find('>', p);
    if (close == std::string::npos) break;
    const std::string tag = text.substr(p, close - p);
    auto value = [&](const std::string& key) {
      const std::size_t k = tag.find(" " + key + "=\"");
      if (k == std::string::npos) return std::string();
      const std::size_t b = k + key.size() + 3;
      const std::size_t e = tag.find('"', b);
      return e == std::string::npos ? std::string() : tag.substr(b, e - b);
    };
    if (value("format") == "binary" && value("Name") == name && tag.back() != '/')
      out.push_back(static_cast<std::streamoff>(close + 1));
  }
  return out;
}

/// Validates the XML header before any data is read; returns the name of the voxel array
/// ("" when the array has no name).
std::string check_vti_header(const std::string& path, std::size_t file_size,
                             vtkXMLDataParser* parser) {
  vtkXMLDataElement* root = parser ? parser->GetRootElement() : nullptr;
  vtkXMLDataElement* image = root ? root->FindNestedElementWithName("ImageData") : nullptr;
  if (!image) throw Error(path, "no ImageData element in the XML header");
  auto attr = [](vtkXMLDataElement* e, const char* name) {
    const char* v = e ? e->GetAttribute(name) : nullptr;
    return std::string(v ? v : "");
  };
  const std::string header_type = attr(root, "header_type");
  if (!header_type.empty() && header_type != "UInt32" && header_type != "UInt64")
    throw Error(path, "unsupported header_type '" + header_type + "'");
  const std::size_t word = header_type == "UInt64" ? 8 : 4;
  const bool swap = (attr(root, "byte_order") == "BigEndian") == host_is_little_endian();
  const bool compressed = !attr(root, "compressor").empty();
  const bool appended_base64 =
      attr(root->FindNestedElementWithName("AppendedData"), "encoding") == "base64";

  std::string name;
  bool found = false;
  bool inline_binary = false;
  for (int p = 0; p < image->GetNumberOfNestedElements(); ++p) {
    vtkXMLDataElement* piece = image->GetNestedElement(p);
    if (!piece || !piece->GetName() || std::strcmp(piece->GetName(), "Piece") != 0) continue;
    vtkXMLDataElement* pd = piece->FindNestedElementWithName("PointData");
    if (!pd) continue;
    if (!found) name = attr(pd, "Scalars");
    for (int a = 0; a < pd->GetNumberOfNestedElements(); ++a) {
      vtkXMLDataElement* da = pd->GetNestedElement(a);
      if (!da || !da->GetName() || std::strcmp(da->GetName(), "DataArray") != 0) continue;
      if (!found && name.empty()) name = attr(da, "Name");
      if (attr(da, "Name") != name) continue;
      found = true;
      int components = 1;
      if (da->GetAttribute("NumberOfComponents") &&
          !da->GetScalarAttribute("NumberOfComponents", components))
        components = -1;
      if (components != 1)
        throw Error(path, "point data array '" + name + "' has NumberOfComponents " +
                              attr(da, "NumberOfComponents") +
                              "; only scalar volumes are supported");
      const std::string format = attr(da, "format");
      if (!compressed || format == "ascii") continue;
      if (format == "appended") {
        long long offset = 0;
        if (!da->GetScalarAttribute("offset", offset) || offset < 0)
          throw Error(path, "array '" + name + "' has no valid offset");
        check_compression_header(path, name, parser->GetAppendedDataPosition() + offset,
                                 appended_base64, word, swap, file_size);
      } else if (format == "binary") {
        inline_binary = true;
      } else {
        throw Error(path, "array '" + name + "' has unknown format '" + format + "'");
      }
    }
  }
  if (!found) throw Error(path, "no point data array (the voxels) in the file");
  if (inline_binary)
    for (std::streamoff pos : inline_binary_positions(path, name))
      check_compression_header(path, name, pos, true, word, swap, file_size);
  return name;
}

}  // namespace

Volume read_vti(const std::string& path) {
  require_readable_file(path);
  std::error_code ec;
  const std::size_t file_size = static_cast<std::size_t>(fs::file_size(path, ec));

  VtkMessages messages;
  ErrorCatcher* catcher = messages.catcher;
  vtkNew<vtkXMLImageDataReader> reader;
  reader->AddObserver(vtkCommand::ErrorEvent, catcher);
  reader->AddObserver(vtkCommand::WarningEvent, catcher);
  reader->SetReaderErrorObserver(catcher);
  reader->SetParserErrorObserver(catcher);
  reader->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, catcher);
  reader->GetExecutive()->AddObserver(vtkCommand::WarningEvent, catcher);
  if (!reader->CanReadFile(path.c_str()))
    throw Error(path, "not a VTK XML ImageData file (.vti)");
  reader->SetFileName(path.c_str());

  // Check the size the header claims before anything is allocated for it.
  reader->UpdateInformation();
  if (catcher->errors > 0) throw Error(path, "cannot read the header: " + catcher->text());
  int extent[6] = {0, -1, 0, -1, 0, -1};
  vtkInformation* info = reader->GetOutputInformation(0);
  if (!info || !info->Has(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT()))
    throw Error(path, "no WholeExtent in the header");
  info->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), extent);
  Eigen::Vector3i dims;
  for (int a = 0; a < 3; ++a) {
    const long long n = static_cast<long long>(extent[2 * a + 1]) - extent[2 * a] + 1;
    dims[a] = (n > 0 && n < (1LL << 30)) ? static_cast<int>(n) : 0;
  }
  const std::size_t nvox = checked_voxel_count(path, dims, "WholeExtent");
  if (nvox > max_inflated_size(file_size))
    throw Error(path, "WholeExtent claims " + std::to_string(nvox) +
                          " voxels, more than the file can hold (truncated or corrupt)");
  const std::string array_name = check_vti_header(path, file_size, reader->GetXMLParser());
  if (!array_name.empty()) {
    reader->GetPointDataArraySelection()->DisableAllArrays();
    reader->GetPointDataArraySelection()->EnableArray(array_name.c_str());
  }
  reader->GetCellDataArraySelection()->DisableAllArrays();

  reader->Update();
  if (catcher->errors > 0) throw Error(path, "cannot read: " + catcher->text());
  vtkImageData* image = reader->GetOutput();
  if (!image) throw Error(path, "no image data in the file");
  int got[3];
  image->GetDimensions(got);
  if (got[0] != dims[0] || got[1] != dims[1] || got[2] != dims[2])
    throw Error(path, "the image data does not match its WholeExtent (pieces missing?)");

  vtkPointData* pd = image->GetPointData();
  vtkDataArray* array = pd ? pd->GetScalars() : nullptr;
  if (!array && pd) {
    for (int i = 0; i < pd->GetNumberOfArrays() && !array; ++i) array = pd->GetArray(i);
  }
  if (!array) throw Error(path, "no numeric point data array (the voxels) in the file");
  const std::string name = array->GetName() ? array->GetName() : "(unnamed)";
  if (array->GetNumberOfComponents() != 1)
    throw Error(path, "point data array '" + name + "' has " +
                          std::to_string(array->GetNumberOfComponents()) +
                          " components; only scalar volumes are supported");
  if (static_cast<std::size_t>(array->GetNumberOfTuples()) != nvox)
    throw Error(path, "point data array '" + name + "' has " +
                          std::to_string(array->GetNumberOfTuples()) + " values, the grid needs " +
                          std::to_string(nvox));
  Sample sample;
  if (!sample_from_vtk(array->GetDataType(), sample))
    throw Error(path, std::string("point data array '") + name + "' has unsupported type " +
                          array->GetDataTypeAsString());

  Volume v;
  v.dims = dims;
  decode_samples(static_cast<const unsigned char*>(array->GetVoidPointer(0)), nvox, sample, false,
                 v.data);
  v.kind = kind_for(sample);

  double origin[3], spacing[3];
  image->GetOrigin(origin);
  image->GetSpacing(spacing);
  Eigen::Matrix3d D;
  vtkMatrix3x3* m = image->GetDirectionMatrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) D(r, c) = m ? m->GetElement(r, c) : (r == c ? 1.0 : 0.0);
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A.topLeftCorner<3, 3>() = D * Eigen::Vector3d(spacing[0], spacing[1], spacing[2]).asDiagonal();
  // Our voxel (0,0,0) is the first point of the extent, which need not start at 0.
  A.topRightCorner<3, 1>() = Eigen::Vector3d(origin[0], origin[1], origin[2]) +
                             A.topLeftCorner<3, 3>() *
                                 Eigen::Vector3d(extent[0], extent[2], extent[4]);
  if (!A.allFinite()) throw Error(path, "origin, spacing or direction is not finite");
  v.set_index_to_world(A, path + " (Origin/Spacing/Direction)");
  return v;
}

void write_vti(const std::string& path, const Volume& volume) {
  const Sample sample = storage_sample(path, volume);
  const std::string bytes = encode_samples(volume, sample);

  vtkNew<vtkImageData> image;
  image->SetDimensions(volume.dims.x(), volume.dims.y(), volume.dims.z());
  image->SetOrigin(volume.origin.x(), volume.origin.y(), volume.origin.z());
  image->SetSpacing(volume.spacing.x(), volume.spacing.y(), volume.spacing.z());
  double d[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) d[3 * r + c] = volume.direction(r, c);  // row-major
  image->SetDirectionMatrix(d);

  vtkSmartPointer<vtkDataArray> array =
      vtkSmartPointer<vtkDataArray>::Take(vtkDataArray::CreateDataArray(vtk_type(sample)));
  array->SetName(volume.kind == VoxelKind::Label ? "labels" : "intensity");
  array->SetNumberOfComponents(1);
  array->SetNumberOfTuples(static_cast<vtkIdType>(volume.size()));
  std::memcpy(array->GetVoidPointer(0), bytes.data(), bytes.size());
  image->GetPointData()->SetScalars(array);

  StagedFile out(path);
  VtkMessages messages;
  ErrorCatcher* catcher = messages.catcher;
  vtkNew<vtkXMLImageDataWriter> writer;
  writer->AddObserver(vtkCommand::ErrorEvent, catcher);
  writer->AddObserver(vtkCommand::WarningEvent, catcher);
  writer->SetInputData(image);
  writer->SetFileName(out.temp().c_str());
  writer->SetDataModeToAppended();
  writer->EncodeAppendedDataOff();
  writer->SetCompressorTypeToZLib();
  writer->SetHeaderTypeToUInt64();  // block sizes above 4 GiB
  if (writer->Write() != 1 || catcher->errors > 0)
    throw Error(path, "cannot write: " + (catcher->errors ? catcher->text() : "VTK writer failed"));
  out.commit();
}

}  // namespace hand::io::detail
