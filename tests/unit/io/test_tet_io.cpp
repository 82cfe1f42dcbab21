#include <gtest/gtest.h>

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "test_util.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

double orientation(const TetMesh& m, Eigen::Index t) {
  Eigen::Matrix3d d;
  for (int k = 0; k < 3; ++k) d.col(k) = (m.V.row(m.T(t, k + 1)) - m.V.row(m.T(t, 0))).transpose();
  return d.determinant();
}

// An n^3 grid of 2 mm cubes, each split into 6 positively oriented tets sharing the main
// diagonal; points jittered by random doubles. Fields: point "displacement" (3, Float64) and
// "bone" (1, integer); cell "material" (integer, 0..2) and "quality" (Float64). 3 materials.
TetMesh grid(int n) {
  TetMesh m;
  const int np = n + 1;
  auto id = [&](int i, int j, int k) { return (k * np + j) * np + i; };
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> jitter(-0.2, 0.2);
  m.V.resize(np * np * np, 3);
  for (int k = 0; k < np; ++k)
    for (int j = 0; j < np; ++j)
      for (int i = 0; i < np; ++i)
        m.V.row(id(i, j, k)) << 80 + 2.0 * i + jitter(rng), -20 + 2.0 * j + jitter(rng),
            35 + 2.0 * k + jitter(rng);
  std::vector<std::array<int, 4>> tets;
  const int paths[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        for (const auto& p : paths) {
          int c[3] = {i, j, k};
          std::array<int, 4> t;
          t[0] = id(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[p[s]];
            t[s + 1] = id(c[0], c[1], c[2]);
          }
          tets.push_back(t);
        }
  m.T.resize(tets.size(), 4);
  for (std::size_t t = 0; t < tets.size(); ++t)
    m.T.row(t) << tets[t][0], tets[t][1], tets[t][2], tets[t][3];
  for (Eigen::Index t = 0; t < m.T.rows(); ++t)
    if (orientation(m, t) < 0) std::swap(m.T(t, 2), m.T(t, 3));

  Eigen::MatrixXd disp = Eigen::MatrixXd::Random(m.V.rows(), 3) * 0.5;
  Eigen::MatrixXd bone(m.V.rows(), 1), mat(m.T.rows(), 1), quality(m.T.rows(), 1);
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) bone(i, 0) = static_cast<double>(i % 4) - 1;
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    mat(t, 0) = static_cast<double>(t % 3);
    quality(t, 0) = 1.0 / (3.0 + static_cast<double>(t));
  }
  m.point_data["displacement"] = Field{disp, false};
  m.point_data["bone"] = Field{bone, true};
  m.cell_data["material"] = Field{mat, true};
  m.cell_data["quality"] = Field{quality, false};
  m.materials = {{"fat", 900, 8000, 0.49},
                 {"muscle tissue", 1060, 12000.5, 0.495},
                 {"skin", 1100, 3.3e5, 0.45}};
  return m;
}

using test::expect_error;
using test::read_bytes;
using test::write_bytes;

void expect_same_geometry(const TetMesh& r, const TetMesh& m) {
  EXPECT_EQ(r.T, m.T);
  ASSERT_EQ(r.V.rows(), m.V.rows());
  EXPECT_EQ((r.V - m.V).cwiseAbs().maxCoeff(), 0.0);
}

void expect_material(const TetMesh& r, const TetMesh& m) {
  ASSERT_EQ(r.cell_data.count("material"), 1u);
  EXPECT_TRUE(r.cell_data.at("material").integer);
  EXPECT_EQ(r.cell_data.at("material").values, m.cell_data.at("material").values);
}

}  // namespace

// ----------------------------------------------------------------------------- VTU

TEST(VtuIo, RoundTripIsExactWithFieldsAndMaterials) {
  test::TempDir dir;
  TetMesh m = grid(2);
  io::write_tet_mesh(dir / "hand.vtu", m);
  TetMesh r = io::read_tet_mesh(dir / "hand.vtu");
  expect_same_geometry(r, m);
  ASSERT_EQ(r.point_data.size(), 2u);
  ASSERT_EQ(r.cell_data.size(), 2u);
  for (const auto* fields : {&m.point_data, &m.cell_data}) {
    const auto& got = fields == &m.point_data ? r.point_data : r.cell_data;
    for (const auto& [name, f] : *fields) {
      ASSERT_EQ(got.count(name), 1u) << name;
      EXPECT_EQ(got.at(name).integer, f.integer) << name;
      EXPECT_EQ(got.at(name).values, f.values) << name;
    }
  }
  ASSERT_EQ(r.materials.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r.materials[i].name, m.materials[i].name);
    EXPECT_EQ(r.materials[i].density, m.materials[i].density);
    EXPECT_EQ(r.materials[i].youngs_pa, m.materials[i].youngs_pa);
    EXPECT_EQ(r.materials[i].poisson, m.materials[i].poisson);
  }
}

TEST(VtuIo, CorruptOrTruncatedFilesThrowQuietly) {
  test::TempDir dir;
  TetMesh m = grid(2);
  io::write_tet_mesh(dir / "ok.vtu", m);
  const std::string bytes = read_bytes(dir / "ok.vtu");
  const auto data = bytes.find("_") + 1;  // start of the appended raw data
  std::vector<std::pair<std::string, std::string>> cases = {
      {"head.vtu", bytes.substr(0, 100)},
      {"xml.vtu", bytes.substr(0, data - 40)},
      {"data.vtu", bytes.substr(0, data + (bytes.size() - data) / 2)},
      {"junk.vtu", "hello, I am not XML"},
  };
  std::string garbled = bytes;
  for (std::size_t i = data + 10; i < data + 200 && i < garbled.size(); ++i) garbled[i] = '\x5a';
  cases.emplace_back("garbled.vtu", garbled);
  std::string count = bytes;
  count.replace(count.find("NumberOfPoints=\"27\""), 19, "NumberOfPoints=\"99\"");
  cases.emplace_back("count.vtu", count);
  // Headers that crash VTK 9.1 or make it allocate without bound, if it is given them.
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string b = bytes;
    b.replace(b.find(from), from.size(), to);
    return b;
  };
  cases.emplace_back("compressor.vtu", edit("vtkZLibDataCompressor", "vtkZLataCompressor"));
  cases.emplace_back("type.vtu", edit("type=\"Float64\"", "type=\"F.oat64\""));
  cases.emplace_back("offset.vtu", edit(" offset=\"", " offse8=\""));
  cases.emplace_back("cells.vtu", edit("NumberOfCells=\"48\"", "NumberOfCells=\"48000000000000\""));
  std::string blocks = bytes;
  for (int k = 0; k < 8; ++k) blocks[data + k] = '\x7f';  // first array's block count
  cases.emplace_back("blocks.vtu", blocks);
  std::string zero = bytes;  // UInt64 header: block count, block size, last block size, ...
  for (int k = 8; k < 24; ++k) zero[data + k] = '\0';
  cases.emplace_back("zero.vtu", zero);
  for (const auto& [name, content] : cases) {
    write_bytes(dir / name, content);
    testing::internal::CaptureStderr();
    expect_error([&] { io::read_tet_mesh(dir / name); }, {name});
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "") << name << ": VTK printed to stderr";
  }
}

TEST(VtuIo, NonTetCellsAreNamed) {
  test::TempDir dir;
  io::write_text_file(
      dir / "tri.vtu",
      "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n"
      "<UnstructuredGrid><Piece NumberOfPoints=\"4\" NumberOfCells=\"2\">\n"
      "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
      "0 0 0 1 0 0 0 1 0 0 0 1</DataArray></Points>\n<Cells>\n"
      "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">0 1 2 3 0 1 2</DataArray>\n"
      "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">4 7</DataArray>\n"
      "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">10 5</DataArray>\n"
      "</Cells></Piece></UnstructuredGrid></VTKFile>\n");
  expect_error([&] { io::read_tet_mesh(dir / "tri.vtu"); }, {"tri.vtu", "cell 1", "vtkTriangle"});
}

// ----------------------------------------------------------------------------- TetGen

TEST(TetGenIo, RoundTripFromEitherName) {
  test::TempDir dir;
  TetMesh m = grid(2);
  io::write_tet_mesh(dir / "a.node", m);  // drops fields other than material, with a warning
  ASSERT_TRUE(fs::exists(dir / "a.ele"));
  TetMesh r = io::read_tet_mesh(dir / "a.ele");
  expect_same_geometry(r, m);
  expect_material(r, m);
  EXPECT_EQ(r.point_data.size(), 0u);
  // 0-based, as tetgen -z.
  const std::string node = read_bytes(dir / "a.node");
  EXPECT_NE(node.find("\n0 "), std::string::npos);

  io::write_tet_mesh(dir / "b.ele", m);
  ASSERT_TRUE(fs::exists(dir / "b.node"));
  expect_same_geometry(io::read_tet_mesh(dir / "b.node"), m);
}

TEST(TetGenIo, ReadsOneBasedFilesWithAttributesAndComments) {
  test::TempDir dir;
  io::write_text_file(dir / "t.node",
                      "# from tetgen\n5 3 1 1\n1 0 0 0 0.5 1\n2 1 0 0 0.5 1\n"
                      "3 0 1 0 0.5 0  # comment\n4 0 0 1 0.5 0\n5 1 1 1 0.5 0\n");
  io::write_text_file(dir / "t.ele", "2 4 1\n1 1 2 3 4 2.0\n2 2 3 4 5 7\n");
  TetMesh r = io::read_tet_mesh(dir / "t.node");
  ASSERT_EQ(r.T.rows(), 2);
  EXPECT_EQ(r.T.row(1), Eigen::RowVector4i(1, 2, 3, 4));
  EXPECT_EQ(r.V.row(4), Eigen::RowVector3d(1, 1, 1));
  EXPECT_EQ(r.cell_data.at("material").values, Eigen::Vector2d(2, 7));
  EXPECT_TRUE(r.point_data.at("boundary_marker").integer);
  EXPECT_EQ(r.point_data.at("node_attributes").values.cols(), 1);
}

TEST(TetGenIo, EleIndexOutOfRange) {
  test::TempDir dir;
  io::write_text_file(dir / "x.node", "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n");
  io::write_text_file(dir / "x.ele", "1 4 0\n0 0 1 2 4\n");
  expect_error([&] { io::read_tet_mesh(dir / "x.node"); }, {"x.ele", "line 2", "out of range"});
  io::write_text_file(dir / "x.ele", "2 4 0\n0 0 1 2 3\n");
  expect_error([&] { io::read_tet_mesh(dir / "x.node"); }, {"x.ele", "truncated"});
  fs::remove(dir / "x.ele");
  expect_error([&] { io::read_tet_mesh(dir / "x.node"); }, {"x.ele", "no such file"});
}

// ----------------------------------------------------------------------------- Gmsh

TEST(GmshIo, RoundTripWithPhysicalTags) {
  test::TempDir dir;
  TetMesh m = grid(2);
  io::write_tet_mesh(dir / "h.msh", m);
  const std::string text = read_bytes(dir / "h.msh");
  EXPECT_EQ(text.rfind("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n", 0), 0u);
  EXPECT_NE(text.find("\n1 4 2 1 1 "), std::string::npos);  // tet 0: material 0 -> tag 1
  EXPECT_NE(text.find("3 2 \"muscle tissue\""), std::string::npos);
  TetMesh r = io::read_tet_mesh(dir / "h.msh");
  expect_same_geometry(r, m);
  expect_material(r, m);
}

TEST(GmshIo, MapsNodeIdsAndSkipsOtherElements) {
  test::TempDir dir;
  io::write_text_file(dir / "g.msh",
                      "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 5 \"x\"\n"
                      "$EndPhysicalNames\n$Nodes\n5\n10 0 0 0\n20 1 0 0\n30 0 1 0\n40 0 0 1\n"
                      "55 1 1 1\n$EndNodes\n$Elements\n4\n1 15 2 0 1 10\n2 2 2 3 1 10 20 30\n"
                      "7 4 2 5 1 10 20 30 40\n9 4 3 6 2 0 20 30 40 55\n$EndElements\n"
                      "$NodeData\n1\n\"t\"\n$EndNodeData\n");
  TetMesh r = io::read_tet_mesh(dir / "g.msh");
  ASSERT_EQ(r.T.rows(), 2);
  EXPECT_EQ(r.T.row(0), Eigen::RowVector4i(0, 1, 2, 3));
  EXPECT_EQ(r.T.row(1), Eigen::RowVector4i(1, 2, 3, 4));
  EXPECT_EQ(r.cell_data.at("material").values, Eigen::Vector2d(4, 5));
}

TEST(GmshIo, FileWithoutTetsOrInOtherVersions) {
  test::TempDir dir;
  const std::string head = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
  const std::string nodes = "$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n";
  io::write_text_file(dir / "tri.msh",
                      head + nodes + "$Elements\n1\n1 2 2 1 1 1 2 3\n$EndElements\n");
  expect_error([&] { io::read_tet_mesh(dir / "tri.msh"); }, {"tri.msh", "no tetrahedra"});
  io::write_text_file(dir / "v4.msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n");
  expect_error([&] { io::read_tet_mesh(dir / "v4.msh"); }, {"v4.msh", "4.1", "2.2"});
  io::write_text_file(dir / "bin.msh", "$MeshFormat\n2.2 1 8\n$EndMeshFormat\n");
  expect_error([&] { io::read_tet_mesh(dir / "bin.msh"); }, {"bin.msh", "binary"});
  io::write_text_file(dir / "ref.msh",
                      head + nodes + "$Elements\n1\n1 4 2 1 1 1 2 3 4\n$EndElements\n");
  expect_error([&] { io::read_tet_mesh(dir / "ref.msh"); }, {"ref.msh", "node id 4"});
  io::write_text_file(dir / "cut.msh", head + nodes + "$Elements\n2\n1 4 2 1 1 1 2 3 1\n");
  expect_error([&] { io::read_tet_mesh(dir / "cut.msh"); }, {"cut.msh", "truncated"});
}

// ----------------------------------------------------------------------------- Vega

TEST(VegIo, RoundTripWithMaterials) {
  test::TempDir dir;
  TetMesh m = grid(2);
  io::write_tet_mesh(dir / "h.veg", m);
  TetMesh r = io::read_tet_mesh(dir / "h.veg");
  expect_same_geometry(r, m);
  expect_material(r, m);
  ASSERT_EQ(r.materials.size(), 3u);
  EXPECT_EQ(r.materials[1].name, "muscle_tissue");  // Vega drops blanks; we write '_'
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r.materials[i].density, m.materials[i].density);
    EXPECT_EQ(r.materials[i].youngs_pa, m.materials[i].youngs_pa);  // Pa, as given
    EXPECT_EQ(r.materials[i].poisson, m.materials[i].poisson);
  }
}

TEST(VegIo, WithoutMaterialsWritesOneDefault) {
  test::TempDir dir;
  TetMesh m = grid(1);
  m.cell_data.clear();
  m.point_data.clear();
  m.materials.clear();
  io::write_tet_mesh(dir / "d.veg", m);
  EXPECT_NE(read_bytes(dir / "d.veg").find("*SET allElements"), std::string::npos);
  TetMesh r = io::read_tet_mesh(dir / "d.veg");
  ASSERT_EQ(r.materials.size(), 1u);
  EXPECT_EQ(r.materials[0].name, "defaultMaterial");
  EXPECT_EQ(r.materials[0].youngs_pa, Material{}.youngs_pa);
  EXPECT_EQ(r.cell_data.at("material").values, Eigen::MatrixXd::Zero(m.T.rows(), 1));
}

TEST(VegIo, ReadsVegaStyleFileAndRejectsBadOnes) {
  test::TempDir dir;
  const std::string body =
      "# Vega\n*VERTICES\n5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n\n"
      "*ELEMENTS\nTET\n2 4 0\n1 1 2 3 4\n2 2 3 4 5\n\n"
      "*MATERIAL soft\nENU, 1000, 5000, 0.45\n\n*SET second\n2,\n\n*REGION\nsecond, soft\n";
  io::write_text_file(dir / "v.veg", body);
  TetMesh r = io::read_tet_mesh(dir / "v.veg");
  ASSERT_EQ(r.materials.size(), 2u);  // "soft" + Vega's default for element 1
  EXPECT_EQ(r.materials[1].youngs_pa, 1e9);
  EXPECT_EQ(r.cell_data.at("material").values, Eigen::Vector2d(1, 0));
  std::string bad = body;
  bad.replace(bad.find("2 2 3 4 5"), 9, "2 2 3 4 6");
  io::write_text_file(dir / "range.veg", bad);
  expect_error([&] { io::read_tet_mesh(dir / "range.veg"); }, {"range.veg", "out of range"});
  bad = body;
  bad.replace(bad.find("ENU"), 3, "MOONEYRIVLIN");
  io::write_text_file(dir / "mr.veg", bad);
  expect_error([&] { io::read_tet_mesh(dir / "mr.veg"); }, {"mr.veg", "only ENU"});
}

// ----------------------------------------------------------------------------- PVD

TEST(PvdIo, RoundTripAndErrors) {
  test::TempDir dir;
  io::PvdEntries e = {{0.0, "f0000.vtu"}, {1.0 / 30.0, "frames/f0001.vtu"}, {2.5, "a&b \"c\".vtu"}};
  io::write_pvd(dir / "hand.pvd", e);
  EXPECT_EQ(io::read_pvd(dir / "hand.pvd"), e);
  io::write_text_file(dir / "mesh.pvd",
                      "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\">\n");
  expect_error([&] { io::read_pvd(dir / "mesh.pvd"); }, {"mesh.pvd", "not a ParaView collection"});
  const std::string text = read_bytes(dir / "hand.pvd");
  io::write_text_file(dir / "cut.pvd", text.substr(0, text.size() - 40));
  expect_error([&] { io::read_pvd(dir / "cut.pvd"); }, {"cut.pvd", "truncated"});
  io::write_text_file(dir / "t.pvd",
                      "<VTKFile type='Collection'><Collection>\n<DataSet timestep='x' file='a'/>"
                      "</Collection></VTKFile>");
  expect_error([&] { io::read_pvd(dir / "t.pvd"); }, {"t.pvd", "line 2", "timestep"});
  expect_error([&] { io::read_pvd(dir / "none.pvd"); }, {"none.pvd", "no such file"});
}

// ----------------------------------------------------------------------------- all formats

TEST(TetIo, DoesNotReorientOnRead) {
  test::TempDir dir;
  TetMesh m = grid(1);
  std::swap(m.T(0, 0), m.T(0, 1));  // inverted
  ASSERT_LT(orientation(m, 0), 0);
  for (const char* name : {"i.vtu", "i.node", "i.msh", "i.veg"}) {
    io::write_tet_mesh(dir / name, m);
    EXPECT_EQ(io::read_tet_mesh(dir / name).T, m.T) << name;
  }
}

TEST(TetIo, MissingEmptyAndUnknownFiles) {
  test::TempDir dir;
  for (const char* ext : {".vtu", ".node", ".ele", ".msh", ".veg"}) {
    const std::string missing = dir / (std::string("missing") + ext);
    expect_error([&] { io::read_tet_mesh(missing); }, {"missing.", "no such file"});
    const std::string empty = dir / (std::string("empty") + ext);
    write_bytes(empty, "");
    write_bytes(dir / (std::string("empty") + (std::string(ext) == ".node" ? ".ele" : ".node")),
                "");
    expect_error([&] { io::read_tet_mesh(empty); }, {"empty.", "empty"});
  }
  expect_error([&] { io::read_tet_mesh(dir / "x.obj"); }, {"x.obj", "not a tet mesh"});
  EXPECT_TRUE(io::is_tet_path("a/B.VTU"));
  EXPECT_TRUE(io::is_tet_path("a.ele"));
  EXPECT_FALSE(io::is_tet_path("a.vtk"));
}

TEST(TetIo, WriteToImpossiblePathOrBadMeshLeavesNoTemp) {
  test::TempDir dir;
  TetMesh m = grid(1);
  io::write_text_file(dir / "file", "x");
  for (const char* ext : {".vtu", ".node", ".ele", ".msh", ".veg"}) {
    EXPECT_THROW(io::write_tet_mesh(dir / (std::string("file/sub/m") + ext), m), Error) << ext;
  }
  m.T(2, 3) = static_cast<int>(m.V.rows());
  for (const char* ext : {".vtu", ".node", ".msh", ".veg"}) {
    const std::string name = std::string("bad") + ext;
    expect_error([&] { io::write_tet_mesh(dir / name, m); }, {name, "tet 2"});
    EXPECT_FALSE(fs::exists(dir / name));
  }
  m = grid(1);
  m.cell_data["material"].values(0, 0) = 7;  // no such material
  EXPECT_THROW(io::write_tet_mesh(dir / "m.veg", m), Error);
  m.cell_data["material"].values(0, 0) = 0.5;
  EXPECT_THROW(io::write_tet_mesh(dir / "m.vtu", m), Error);
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
  EXPECT_FALSE(fs::exists(dir / "m.veg"));
}
