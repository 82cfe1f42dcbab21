// VTK XML unstructured grids (.vtu) through VTK. Written appended, raw, zlib-compressed, with
// 64-bit headers; points Float64, integer fields Int32, other fields Float64, so a round trip
// is exact. The material table goes into the grid's field data (material_name,
// material_density, material_youngs_pa, material_poisson), which ParaView ignores.
// VTK reports problems through its output window and carries on with what it got; here every
// error the reader, its XML parser and its executive emit is caught by observers and becomes a
// hand::Error (nothing is printed), and the result is checked for consistency on top.
#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkCellTypes.h>
#include <vtkCommand.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkExecutive.h>
#include <vtkFieldData.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridReader.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "tet_formats.h"

namespace hand::io::detail {
namespace {

// Collects VTK error and warning texts: "ERROR: In file, line N\nClass (0x..): message\n\n".
struct VtkMessages {
  std::vector<std::string> errors, warnings;

  static void callback(vtkObject*, unsigned long event, void* self, void* call_data) {
    auto* m = static_cast<VtkMessages*>(self);
    std::string text = call_data ? static_cast<const char*>(call_data) : "";
    // Keep the message itself: drop the source-location line and the object prefix.
    auto nl = text.find('\n');
    if (text.rfind("ERROR: In ", 0) == 0 || text.rfind("Warning: In ", 0) == 0)
      text = nl == std::string::npos ? "" : text.substr(nl + 1);
    auto obj = text.find("): ");
    if (obj != std::string::npos && obj < 80) text = text.substr(obj + 3);
    while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
    auto cut = text.find('\n');
    if (cut != std::string::npos) text = text.substr(0, cut);
    (event == vtkCommand::ErrorEvent ? m->errors : m->warnings).push_back(text);
  }

  /// The most specific error: the executive's "returned failure" note comes last and says
  /// least, so prefer an earlier one.
  std::string first_error() const {
    for (const auto& e : errors)
      if (e.find("returned failure for request") == std::string::npos) return e;
    return errors.empty() ? std::string() : errors.front();
  }
};

vtkSmartPointer<vtkCallbackCommand> make_observer(VtkMessages& messages) {
  auto cb = vtkSmartPointer<vtkCallbackCommand>::New();
  cb->SetCallback(&VtkMessages::callback);
  cb->SetClientData(&messages);
  return cb;
}

bool is_integer_type(int vtk_type) { return vtk_type != VTK_FLOAT && vtk_type != VTK_DOUBLE; }

vtkSmartPointer<vtkDataArray> to_vtk(const std::string& name, const Field& f) {
  vtkSmartPointer<vtkDataArray> a;
  if (f.integer)
    a = vtkSmartPointer<vtkIntArray>::New();
  else
    a = vtkSmartPointer<vtkDoubleArray>::New();
  a->SetName(name.c_str());
  a->SetNumberOfComponents(static_cast<int>(f.values.cols()));
  a->SetNumberOfTuples(f.values.rows());
  for (Eigen::Index i = 0; i < f.values.rows(); ++i)
    for (Eigen::Index c = 0; c < f.values.cols(); ++c)
      a->SetComponent(i, static_cast<int>(c), f.values(i, c));
  return a;
}

void read_fields(const std::string& path, vtkFieldData* data, vtkIdType n, const char* kind,
                 std::map<std::string, Field>& out) {
  for (int i = 0; i < data->GetNumberOfArrays(); ++i) {
    vtkAbstractArray* abstract = data->GetAbstractArray(i);
    vtkDataArray* a = vtkDataArray::SafeDownCast(abstract);
    std::string name = abstract && abstract->GetName() ? abstract->GetName() : "";
    if (name.empty()) name = log::str(kind, "_array_", i);
    if (!a) {
      log::warn(log::str(path, ": skipped non-numeric ", kind, " array '", name, "'"));
      continue;
    }
    if (a->GetNumberOfTuples() != n)
      throw Error(path, log::str(kind, " array '", name, "' has ", a->GetNumberOfTuples(),
                                 " tuples, expected ", n));
    Field f;
    f.integer = is_integer_type(a->GetDataType());
    const int nc = a->GetNumberOfComponents();
    f.values.resize(n, nc);
    for (vtkIdType t = 0; t < n; ++t)
      for (int c = 0; c < nc; ++c) f.values(t, c) = a->GetComponent(t, c);
    out[name] = f;
  }
}

const char* kMatName = "material_name";
const char* kMatDensity = "material_density";
const char* kMatYoungs = "material_youngs_pa";
const char* kMatPoisson = "material_poisson";

}  // namespace

TetMesh read_vtu(const std::string& path) {
  require_readable_file(path);
  VtkMessages messages;
  auto observer = make_observer(messages);
  vtkNew<vtkXMLUnstructuredGridReader> reader;
  reader->AddObserver(vtkCommand::ErrorEvent, observer);
  reader->AddObserver(vtkCommand::WarningEvent, observer);
  reader->SetParserErrorObserver(observer);
  reader->SetReaderErrorObserver(observer);
  reader->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, observer);
  reader->SetFileName(path.c_str());
  reader->Update();
  if (!messages.errors.empty())
    throw Error(path, "corrupt or truncated VTU file: " + messages.first_error());
  vtkUnstructuredGrid* grid = reader->GetOutput();
  if (!grid || !grid->GetPoints() || grid->GetNumberOfCells() == 0)
    throw Error(path, "the file has no tetrahedra (empty or not an unstructured grid)");

  TetMesh m;
  const vtkIdType np = grid->GetNumberOfPoints(), nc = grid->GetNumberOfCells();
  m.V.resize(np, 3);
  for (vtkIdType i = 0; i < np; ++i) {
    double x[3];
    grid->GetPoint(i, x);
    m.V.row(i) << x[0], x[1], x[2];
  }
  vtkCellArray* cells = grid->GetCells();
  if (!cells || cells->GetNumberOfCells() != nc)
    throw Error(path, "cell connectivity is missing or inconsistent");
  m.T.resize(nc, 4);
  for (vtkIdType c = 0; c < nc; ++c) {
    const int type = grid->GetCellType(c);
    if (type != VTK_TETRA) {
      const char* tname = vtkCellTypes::GetClassNameFromTypeId(type);
      throw Error(path, log::str("cell ", c, " is a ", tname ? tname : "cell", " (VTK type ", type,
                                 "); only tetrahedra (VTK_TETRA) are supported"));
    }
    vtkIdType n = 0;
    const vtkIdType* ids = nullptr;
    cells->GetCellAtId(c, n, ids);
    if (n != 4) throw Error(path, log::str("tetrahedron ", c, " has ", n, " points"));
    for (int k = 0; k < 4; ++k) {
      if (ids[k] < 0 || ids[k] >= np)
        throw Error(path, log::str("tet ", c, " refers to point ", ids[k], " but there are ", np,
                                   " points"));
      m.T(c, k) = static_cast<int>(ids[k]);
    }
  }
  read_fields(path, grid->GetPointData(), np, "point", m.point_data);
  read_fields(path, grid->GetCellData(), nc, "cell", m.cell_data);

  vtkFieldData* fd = grid->GetFieldData();
  auto* names = fd ? vtkStringArray::SafeDownCast(fd->GetAbstractArray(kMatName)) : nullptr;
  if (names) {
    vtkDataArray* d = fd->GetArray(kMatDensity);
    vtkDataArray* e = fd->GetArray(kMatYoungs);
    vtkDataArray* p = fd->GetArray(kMatPoisson);
    const vtkIdType n = names->GetNumberOfValues();
    if (!d || !e || !p || d->GetNumberOfTuples() != n || e->GetNumberOfTuples() != n ||
        p->GetNumberOfTuples() != n)
      throw Error(path, "material table in the field data is incomplete");
    for (vtkIdType i = 0; i < n; ++i) {
      Material mat;
      mat.name = names->GetValue(i);
      mat.density = d->GetComponent(i, 0);
      mat.youngs_pa = e->GetComponent(i, 0);
      mat.poisson = p->GetComponent(i, 0);
      m.materials.push_back(mat);
    }
  }
  return m;
}

void write_vtu(const std::string& path, const TetMesh& m) {
  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(m.V.rows());
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) points->SetPoint(i, m.V(i, 0), m.V(i, 1), m.V(i, 2));
  vtkNew<vtkCellArray> cells;
  cells->AllocateExact(m.T.rows(), 4 * m.T.rows());
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    const vtkIdType ids[4] = {m.T(t, 0), m.T(t, 1), m.T(t, 2), m.T(t, 3)};
    cells->InsertNextCell(4, ids);
  }
  vtkNew<vtkUnstructuredGrid> grid;
  grid->SetPoints(points);
  grid->SetCells(VTK_TETRA, cells);
  for (const auto& [name, f] : m.point_data) grid->GetPointData()->AddArray(to_vtk(name, f));
  for (const auto& [name, f] : m.cell_data) grid->GetCellData()->AddArray(to_vtk(name, f));
  if (!m.materials.empty()) {
    vtkNew<vtkStringArray> names;
    vtkNew<vtkDoubleArray> density, youngs, poisson;
    names->SetName(kMatName);
    density->SetName(kMatDensity);
    youngs->SetName(kMatYoungs);
    poisson->SetName(kMatPoisson);
    for (const Material& mat : m.materials) {
      names->InsertNextValue(mat.name);
      density->InsertNextValue(mat.density);
      youngs->InsertNextValue(mat.youngs_pa);
      poisson->InsertNextValue(mat.poisson);
    }
    grid->GetFieldData()->AddArray(names);
    grid->GetFieldData()->AddArray(density);
    grid->GetFieldData()->AddArray(youngs);
    grid->GetFieldData()->AddArray(poisson);
  }

  StagedFile out(path);
  VtkMessages messages;
  auto observer = make_observer(messages);
  vtkNew<vtkXMLUnstructuredGridWriter> writer;
  writer->AddObserver(vtkCommand::ErrorEvent, observer);
  writer->AddObserver(vtkCommand::WarningEvent, observer);
  writer->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, observer);
  writer->SetInputData(grid);
  writer->SetFileName(out.temp().c_str());
  writer->SetDataModeToAppended();
  writer->EncodeAppendedDataOff();
  writer->SetCompressorTypeToZLib();
  writer->SetHeaderTypeToUInt64();
  const int ok = writer->Write();
  if (!ok || !messages.errors.empty())
    throw Error(path, "writing the VTU file failed" +
                          (messages.errors.empty() ? std::string() : ": " + messages.first_error()));
  out.commit();
}

}  // namespace hand::io::detail
