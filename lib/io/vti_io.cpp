// VTK XML image data (.vti) through vtkXMLImageDataReader / vtkXMLImageDataWriter.
// Since VTK 9.0 both keep vtkImageData's DirectionMatrix in the "Direction" attribute of
// <ImageData>, so an oblique grid survives. World coordinates are taken as they are (RAS).
// VTK reports problems through error events; an observer turns them into hand::Error and
// keeps them off the terminal.
#include <vtkCommand.h>
#include <vtkDataArray.h>
#include <vtkImageData.h>
#include <vtkInformation.h>
#include <vtkMatrix3x3.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkStreamingDemandDrivenPipeline.h>
#include <vtkType.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>

#include <Eigen/Dense>
#include <cstring>
#include <filesystem>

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
  /// The first error message, cut to its first line and without VTK's "ERROR: In file..."
  std::string text() const {
    std::string m = message;
    // VTK messages look like "ERROR: In /path/file.cxx, line N\nvtkXMLImageDataReader (0x..): what"
    const auto close = m.find("): ");
    if (close != std::string::npos) m = m.substr(close + 3);
    return trim(m);
  }
  int errors = 0;
  std::string message;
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

}  // namespace

Volume read_vti(const std::string& path) {
  require_readable_file(path);
  std::error_code ec;
  const std::size_t file_size = static_cast<std::size_t>(fs::file_size(path, ec));

  vtkNew<vtkXMLImageDataReader> reader;
  vtkNew<ErrorCatcher> catcher;
  reader->AddObserver(vtkCommand::ErrorEvent, catcher);
  reader->AddObserver(vtkCommand::WarningEvent, catcher);
  reader->SetReaderErrorObserver(catcher);
  reader->SetParserErrorObserver(catcher);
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
  vtkNew<vtkXMLImageDataWriter> writer;
  vtkNew<ErrorCatcher> catcher;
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
