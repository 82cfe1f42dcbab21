// VTK XML unstructured grids (.vtu) through VTK. Written appended, raw, zlib-compressed, with
// 64-bit headers; points Float64, integer fields Int32, other fields Float64, so a round trip
// is exact. The material table goes into the grid's field data (material_name,
// material_density, material_youngs_pa, material_poisson), which ParaView ignores.
// VTK reports problems through its output window and carries on with what it got; here every
// error the reader, its XML parser and its executive emit is caught by observers and becomes a
// hand::Error (nothing is printed), the markup is checked before VTK sees it (VTK 9.1 crashes
// on some malformed headers), and the result is checked for consistency after.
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

#include <charconv>
#include <cmath>
#include <initializer_list>
#include <map>
#include <mutex>
#include <new>
#include <stdexcept>
#include <system_error>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "tet_formats.h"
#include "text_scan.h"
#include "xml_scan.h"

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

// VTK 9.1 trusts what a file says: it dereferences a null pointer on some malformed headers
// (an unknown DataArray type or compressor crashes vtkXMLReader::ReadXMLInformation), and it
// allocates whatever a corrupt NumberOfPoints or compression header asks for (a flipped byte
// can mean terabytes). So before VTK sees a file, its markup is checked here, and for raw
// appended data (what we write) every array's block header is checked against the file size
// and against the values the piece needs. For other encodings, the counts are bounded by the
// file size (at most ~1000:1 compression).
constexpr long long kAbsent = -2, kMalformed = -1;
long long count_of(const std::string* v) {
  if (!v) return kAbsent;
  long long x = 0;
  auto r = std::from_chars(v->data(), v->data() + v->size(), x);
  if (r.ec != std::errc() || r.ptr != v->data() + v->size() || x < 0) return kMalformed;
  return x;
}

bool one_of(const std::string* v, std::initializer_list<const char*> allowed) {
  if (!v) return true;
  for (const char* a : allowed)
    if (*v == a) return true;
  return false;
}

int type_size(const std::string& t) {
  if (t == "Int8" || t == "UInt8") return 1;
  if (t == "Int16" || t == "UInt16") return 2;
  if (t == "Int32" || t == "UInt32" || t == "Float32") return 4;
  if (t == "Int64" || t == "UInt64" || t == "Float64") return 8;
  return 0;  // String
}

void check_vtu_markup(const std::string& path) {
  const std::string data = read_text_file(path);
  const std::vector<xml::Tag> tags = xml::scan_tags(path, data, "AppendedData");
  auto bad = [&](const xml::Tag& t, const std::string& what) {
    return Error(path, text::at_line(t.line) + "corrupt VTU file: " + what);
  };
  std::size_t i = 0;
  while (i < tags.size() && tags[i].name != "VTKFile") ++i;
  if (i == tags.size()) throw Error(path, "not a VTK XML file (no <VTKFile> element)");
  const xml::Tag& root = tags[i];
  const std::string* type = root.get("type");
  if (!type || *type != "UnstructuredGrid")
    throw Error(path, "not a VTK unstructured grid (VTKFile type is '" +
                          (type ? *type : std::string()) + "')");
  if (!one_of(root.get("byte_order"), {"LittleEndian", "BigEndian"}))
    throw bad(root, "unknown byte_order '" + *root.get("byte_order") + "'");
  if (!one_of(root.get("header_type"), {"UInt32", "UInt64"}))
    throw bad(root, "unknown header_type '" + *root.get("header_type") + "'");
  if (!one_of(root.get("compressor"),
              {"vtkZLibDataCompressor", "vtkLZ4DataCompressor", "vtkLZMADataCompressor"}))
    throw bad(root, "unknown compressor '" + *root.get("compressor") + "'");
  const bool compressed = root.get("compressor") != nullptr;
  const unsigned long long ratio =
      !compressed ? 1 : *root.get("compressor") == "vtkLZMADataCompressor" ? 10000 : 1100;
  const bool big_endian = root.get("byte_order") && *root.get("byte_order") == "BigEndian";
  const std::size_t word = root.get("header_type") && *root.get("header_type") == "UInt64" ? 8 : 4;

  // Raw appended data starts after the '_' that follows <AppendedData encoding="raw">.
  const xml::Tag& last = tags.back();
  const bool raw = last.name == "AppendedData" && last.get("encoding") &&
                   *last.get("encoding") == "raw";
  std::size_t raw_begin = 0;
  if (raw) {
    raw_begin = data.find('_', last.end);
    if (raw_begin == std::string::npos) throw bad(last, "appended data has no '_' marker");
    ++raw_begin;
  }
  auto header_word = [&](std::size_t at) {
    unsigned long long v = 0;
    for (std::size_t b = 0; b < word; ++b) {
      const auto byte = static_cast<unsigned char>(data[at + (big_endian ? b : word - 1 - b)]);
      v = (v << 8) | byte;
    }
    return v;
  };
  // Bytes the appended array at `offset` decodes to, after checking its header fits the file.
  auto raw_bytes = [&](const xml::Tag& t, unsigned long long offset) -> unsigned long long {
    const unsigned long long size = data.size();
    const unsigned long long at = raw_begin + offset;
    if (offset > size || at + word > size) throw bad(t, "appended array offset is past the end");
    if (!compressed) {
      const unsigned long long n = header_word(at);
      if (n > size - at - word) throw bad(t, "appended array is longer than the file");
      return n;
    }
    if (at + 3 * word > size) throw bad(t, "truncated compression header");
    const unsigned long long nb = header_word(at), bs = header_word(at + word),
                             last_bs = header_word(at + 2 * word);
    if (nb > (size - at) / word - 3) throw bad(t, "compression header is corrupt (block count)");
    if (nb == 0) return 0;
    const unsigned long long full = last_bs == 0 ? bs : last_bs;
    // A block size of 0 makes vtkXMLDataParser divide by zero; a last block larger than the
    // others makes it index past its block table.
    if (bs == 0 || bs > (1ull << 28) || full > bs)
      throw bad(t, "compression header is corrupt (block size)");
    unsigned long long packed = 0;
    for (unsigned long long b = 0; b < nb; ++b) {
      const unsigned long long cs = header_word(at + (3 + b) * word);
      const unsigned long long us = b + 1 == nb ? full : bs;
      // No compressor shrinks a block more than this (zlib: 1032:1, LZ4: 255:1).
      if (us > ratio * cs + 64) throw bad(t, "compression header is corrupt (block sizes)");
      packed += cs;
      if (packed > size) break;
    }
    if (packed > size - at - (3 + nb) * word)
      throw bad(t, "compressed array is longer than the file (truncated?)");
    return (nb - 1) * bs + full;
  };

  // No count can exceed what ~1000:1 compression of the whole file could hold.
  const long double limit = 1000.0L * static_cast<long double>(data.size()) + 1e6L;
  long long np = -1, nc = -1;
  std::string section;
  bool grid = false;
  for (; i < tags.size(); ++i) {
    const xml::Tag& t = tags[i];
    if (t.name == "UnstructuredGrid") grid = true;
    if (t.name == "Points" || t.name == "PointData" || t.name == "CellData" ||
        t.name == "Cells" || t.name == "FieldData")
      section = t.name;
    if (t.name == "Piece") {
      np = count_of(t.get("NumberOfPoints"));
      nc = count_of(t.get("NumberOfCells"));
      if (np < 0 || nc < 0)
        throw bad(t, "Piece needs non-negative NumberOfPoints and NumberOfCells");
      if (static_cast<long double>(np) * 3 > limit || static_cast<long double>(nc) > limit)
        throw bad(t, "NumberOfPoints or NumberOfCells is far larger than the file can hold");
    }
    if (t.name != "DataArray" && t.name != "Array") continue;
    const std::string* dt = t.get("type");
    if (!dt || !one_of(dt, {"Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32",
                            "UInt64", "Float32", "Float64", "String"}))
      throw bad(t, "DataArray type '" + (dt ? *dt : std::string()) + "' is not a VTK data type");
    if (!one_of(t.get("format"), {"ascii", "binary", "appended"}))
      throw bad(t, "DataArray format '" + *t.get("format") + "' is unknown");
    const long long ncomp = count_of(t.get("NumberOfComponents"));
    const long long ntup = count_of(t.get("NumberOfTuples"));
    const long long offset = count_of(t.get("offset"));
    if (ncomp == kMalformed || ncomp == 0 || ntup == kMalformed || offset == kMalformed)
      throw bad(t, "DataArray has a malformed NumberOfComponents, NumberOfTuples or offset");
    if (ncomp > 65536 || static_cast<long double>(ntup) > limit)
      throw bad(t, "DataArray NumberOfComponents or NumberOfTuples is implausibly large");
    const bool appended = t.get("format") && *t.get("format") == "appended";
    if (appended && offset == kAbsent) throw bad(t, "appended DataArray has no offset");
    // Values this array must supply for its piece, which VTK allocates before reading.
    long long tuples = 0;
    if (section == "Points" || section == "PointData") tuples = np;
    if (section == "CellData") tuples = nc;
    if (section == "FieldData" && ntup > 0) tuples = ntup;
    const int size = type_size(*dt);
    unsigned long long need = 0;
    if (tuples > 0 && size > 0)
      need = static_cast<unsigned long long>(tuples) *
             static_cast<unsigned long long>(ncomp > 0 ? ncomp : 1) *
             static_cast<unsigned long long>(size);
    if (appended && raw) {
      if (raw_bytes(t, static_cast<unsigned long long>(offset)) < need)
        throw bad(t, "array holds fewer values than the piece declares (truncated?)");
    } else if (static_cast<long double>(need) > limit) {
      throw bad(t, "array declares far more values than the file can hold");
    }
  }
  if (!grid) throw Error(path, "corrupt VTU file: no <UnstructuredGrid> element");
}

// VTK prints the errors of objects that have no observer (the parser's data elements, the
// zlib compressor) through its global output window; mute that while we read or write (the
// reader, its parser and executive report to our observers, which see everything that
// matters). The switch is process-wide, so one VTU at a time.
class QuietVtk {
 public:
  QuietVtk() : lock_(mutex()), previous_(vtkObject::GetGlobalWarningDisplay()) {
    vtkObject::GlobalWarningDisplayOff();
  }
  ~QuietVtk() { vtkObject::SetGlobalWarningDisplay(previous_); }
  QuietVtk(const QuietVtk&) = delete;
  QuietVtk& operator=(const QuietVtk&) = delete;

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  int previous_;
};

const char* kMatName = "material_name";
const char* kMatDensity = "material_density";
const char* kMatYoungs = "material_youngs_pa";
const char* kMatPoisson = "material_poisson";

}  // namespace

TetMesh read_vtu(const std::string& path) {
  check_vtu_markup(path);
  QuietVtk quiet;
  VtkMessages messages;
  auto observer = make_observer(messages);
  vtkNew<vtkXMLUnstructuredGridReader> reader;
  reader->AddObserver(vtkCommand::ErrorEvent, observer);
  reader->AddObserver(vtkCommand::WarningEvent, observer);
  reader->SetParserErrorObserver(observer);
  reader->SetReaderErrorObserver(observer);
  reader->GetExecutive()->AddObserver(vtkCommand::ErrorEvent, observer);
  reader->SetFileName(path.c_str());
  try {
    reader->Update();
  } catch (const std::bad_alloc&) {
    throw Error(path, "corrupt VTU file: a size in it asks for more memory than there is");
  } catch (const std::exception& e) {
    throw Error(path, std::string("corrupt VTU file: ") + e.what());
  }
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
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    points->SetPoint(i, m.V(i, 0), m.V(i, 1), m.V(i, 2));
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
  QuietVtk quiet;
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
    throw Error(path, "writing the VTU file failed" + (messages.errors.empty()
                                                           ? std::string()
                                                           : ": " + messages.first_error()));
  out.commit();
}

}  // namespace hand::io::detail
