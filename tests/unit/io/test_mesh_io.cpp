#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/mesh_io.h"
#include "hand/io/output.h"
#include "test_util.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

// An icosphere of radius ~40 mm around (120, -35, 60), every vertex moved by a random double
// offset so that coordinates use all 53 bits; labels -2..2 per face.
TriMesh icosphere(int subdivisions) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0},  {-1, -t, 0}, {1, -t, 0},
                                    {0, -1, t}, {0, 1, t},  {0, -1, -t}, {0, 1, -t},
                                    {t, 0, -1}, {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto middle = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]) / 2);
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> g;
    for (const auto& tri : f) {
      int a = middle(tri[0], tri[1]), b = middle(tri[1], tri[2]), c = middle(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  TriMesh m;
  m.V.resize(v.size(), 3);
  for (std::size_t i = 0; i < v.size(); ++i) {
    Eigen::Vector3d p = v[i].normalized() * 40.0 + Eigen::Vector3d(120, -35, 60);
    for (int k = 0; k < 3; ++k) m.V(i, k) = p[k] + jitter(rng);
  }
  m.F.resize(f.size(), 3);
  m.face_labels.resize(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) {
    m.F.row(i) = f[i].transpose();
    m.face_labels[i] = static_cast<int>(i % 5) - 2;
  }
  return m;
}

using test::expect_error;
using test::read_bytes;
using test::write_bytes;

double max_relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return ((a - b).array().abs() / b.array().abs().max(1.0)).maxCoeff();
}

}  // namespace

// ----------------------------------------------------------------------------- round trips

TEST(MeshIo, ObjRoundTripIsExactInDouble) {
  test::TempDir dir;
  TriMesh m = icosphere(2);
  io::write_mesh(dir / "s.obj", m.V, m.F);
  TriMesh r = io::read_mesh(dir / "s.obj");
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.V.rows(), m.V.rows());
  EXPECT_EQ((r.V - m.V).cwiseAbs().maxCoeff(), 0.0);  // shortest round-trip decimals
  EXPECT_EQ(r.face_labels.size(), 0);
}

TEST(MeshIo, OffRoundTripIsExactInDouble) {
  test::TempDir dir;
  TriMesh m = icosphere(2);
  io::write_mesh(dir / "s.off", m.V, m.F);
  TriMesh r = io::read_mesh(dir / "s.off");
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.V.rows(), m.V.rows());
  EXPECT_EQ((r.V - m.V).cwiseAbs().maxCoeff(), 0.0);
}

TEST(MeshIo, PlyRoundTripKeepsLabelsAndFloat32Precision) {
  test::TempDir dir;
  TriMesh m = icosphere(2);
  io::write_mesh(dir / "s.ply", m);
  EXPECT_EQ(read_bytes(dir / "s.ply").compare(0, 35, "ply\nformat binary_little_endian 1.0"), 0);
  TriMesh r = io::read_mesh(dir / "s.ply");
  EXPECT_EQ(r.F, m.F);
  EXPECT_EQ(r.face_labels, m.face_labels);
  ASSERT_EQ(r.V.rows(), m.V.rows());
  // Written as double, read through OpenMesh's float importer: float32 rounding, 2^-24.
  EXPECT_LE(max_relative_error(r.V, m.V), 6e-8);
}

TEST(MeshIo, StlRoundTripKeepsTrianglesAtFloat32) {
  test::TempDir dir;
  TriMesh m = icosphere(2);
  io::write_mesh(dir / "s.stl", m);  // labels are dropped with a warning
  EXPECT_EQ(fs::file_size(dir / "s.stl"), 84u + 50u * m.F.rows());
  TriMesh r = io::read_mesh(dir / "s.stl");
  EXPECT_EQ(r.face_labels.size(), 0);
  ASSERT_EQ(r.F.rows(), m.F.rows());
  EXPECT_EQ(r.V.rows(), m.V.rows());  // corners merged back by position
  // STL has no indices: compare each triangle's corner positions, in order.
  double worst = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      worst = std::max(worst, ((r.V.row(r.F(f, k)) - m.V.row(m.F(f, k))).array().abs() /
                               m.V.row(m.F(f, k)).array().abs().max(1.0))
                                  .maxCoeff());
  EXPECT_LE(worst, 6e-8);
}

TEST(MeshIo, ObjWithPolygonsRelativeIndicesAndTexcoords) {
  test::TempDir dir;
  io::write_text_file(dir / "q.obj",
                      "# quad and a triangle\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\n"
                      "v 0 1 0 0.5 0.5 0.5\nvt 0 0\nvn 0 0 1\ng a\n"
                      "f 1/1/1 2/1/1 3//1 4\nf -4 -2 -1\n");
  TriMesh r = io::read_mesh(dir / "q.obj");
  ASSERT_EQ(r.V.rows(), 4);
  Eigen::MatrixXi expected(3, 3);
  expected << 0, 1, 2, 0, 2, 3, 0, 2, 3;
  EXPECT_EQ(r.F, expected);
}

TEST(MeshIo, AsciiPlyFromAnotherToolWithQuadAndCustomLabelName) {
  test::TempDir dir;
  io::write_text_file(dir / "a.ply",
                      "ply\nformat ascii 1.0\ncomment from elsewhere\nelement vertex 5\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "property uchar red\nelement face 2\nproperty list uchar int vertex_index\n"
                      "property uchar region\nend_header\n"
                      "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n0.5 0.5 1 5\n"
                      "4 0 1 2 3 7\n3 0 1 4 9\n");
  TriMesh r = io::read_mesh(dir / "a.ply", "region");
  ASSERT_EQ(r.F.rows(), 3);
  EXPECT_EQ(r.face_labels, Eigen::Vector3i(7, 7, 9));
  EXPECT_EQ(r.F.row(2), Eigen::RowVector3i(0, 1, 4));
  EXPECT_EQ(io::read_mesh(dir / "a.ply").face_labels.size(), 0);  // no "label" property
}

TEST(MeshIo, BinaryPlyFromAnotherToolWithUcharLabelsBothEndians) {
  test::TempDir dir;
  for (bool big : {false, true}) {
    std::string b = std::string("ply\nformat ") +
                    (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                    "property float z\nelement face 2\nproperty list uchar uint vertex_indices\n"
                    "property uchar label\nend_header\n";
    auto put = [&](const void* p, std::size_t n) {
      const char* c = static_cast<const char*>(p);
      for (std::size_t i = 0; i < n; ++i) b += c[big ? n - 1 - i : i];  // host is little endian
    };
    const float xyz[12] = {0, 0, 0, 1.5f, 0, 0, 0, 1, 0, 0, 0, -2.25f};
    for (float x : xyz) put(&x, 4);
    const std::uint32_t faces[2][3] = {{0, 1, 2}, {0, 3, 1}};
    const unsigned char labels[2] = {200, 3};
    for (int f = 0; f < 2; ++f) {
      b += '\x03';
      for (std::uint32_t i : faces[f]) put(&i, 4);
      b += static_cast<char>(labels[f]);
    }
    write_bytes(dir / "b.ply", b);
    TriMesh r = io::read_mesh(dir / "b.ply");
    EXPECT_EQ(r.F.row(1), Eigen::RowVector3i(0, 3, 1)) << big;
    EXPECT_EQ(r.V(3, 2), -2.25) << big;
    EXPECT_EQ(r.face_labels, Eigen::Vector2i(200, 3)) << big;
  }
}

TEST(MeshIo, NonManifoldInputKeepsTheFilesVertices) {
  // Three triangles on one edge (0-1) and a second fan touching at vertex 0 only.
  test::TempDir dir;
  TriMesh m;
  m.V.resize(7, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0.5, 1, 0, 0.5, -1, 0, 0.5, 0, 1, -1, 0.2, 0.3, -1, -0.2, 0.4;
  m.F.resize(4, 3);
  m.F << 0, 1, 2, 1, 0, 3, 0, 1, 4, 0, 5, 6;
  m.face_labels = Eigen::Vector4i(1, 2, 3, 4);
  for (const char* name : {"n.obj", "n.off", "n.ply"}) {
    io::write_mesh(dir / name, m);
    TriMesh r = io::read_mesh(dir / name);
    EXPECT_EQ(r.V.rows(), 7) << name;
    EXPECT_EQ(r.F, m.F) << name;
  }
  EXPECT_EQ(io::read_mesh(dir / "n.ply").face_labels, m.face_labels);
  io::write_mesh(dir / "n.stl", m);
  EXPECT_EQ(io::read_mesh(dir / "n.stl").F.rows(), 4);
}

TEST(MeshIo, ValidateMeshNamesTheProblem) {
  Eigen::MatrixXd V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Eigen::MatrixXi F(1, 3);
  F << 0, 1, 2;
  EXPECT_NO_THROW(io::validate_mesh(V, F, "m"));
  F << 0, 1, 3;
  expect_error([&] { io::validate_mesh(V, F, "bones/x.obj"); }, {"bones/x.obj", "face 0", "3"});
  F << 0, 1, 1;
  expect_error([&] { io::validate_mesh(V, F, "m"); }, {"repeats"});
  F << 0, 1, 2;
  V(1, 2) = std::nan("");
  expect_error([&] { io::validate_mesh(V, F, "m"); }, {"vertex 1", "non-finite"});
}

TEST(MeshIo, IsMeshPath) {
  EXPECT_TRUE(io::is_mesh_path("a/b.OBJ"));
  EXPECT_TRUE(io::is_mesh_path("x.ply"));
  EXPECT_TRUE(io::is_mesh_path("x.off"));
  EXPECT_TRUE(io::is_mesh_path("x.stl"));
  EXPECT_FALSE(io::is_mesh_path("x.vtu"));
  EXPECT_FALSE(io::is_mesh_path("obj"));
}

// ----------------------------------------------------------------------------- bad input

TEST(MeshIo, MissingAndEmptyFilesNameTheFile) {
  test::TempDir dir;
  for (const char* ext : {".obj", ".ply", ".off", ".stl"}) {
    const std::string missing = dir / (std::string("missing") + ext);
    expect_error([&] { io::read_mesh(missing); }, {missing, "no such file"});
    const std::string empty = dir / (std::string("empty") + ext);
    write_bytes(empty, "");
    expect_error([&] { io::read_mesh(empty); }, {empty, "empty"});
  }
  expect_error([&] { io::read_mesh(dir / "x.vtk"); }, {"x.vtk", "not a triangle mesh"});
}

TEST(MeshIo, TruncatedBinaryStl) {
  test::TempDir dir;
  TriMesh m = icosphere(1);
  io::write_mesh(dir / "s.stl", m.V, m.F);
  std::string bytes = read_bytes(dir / "s.stl");
  write_bytes(dir / "cut.stl", bytes.substr(0, bytes.size() - 30));
  expect_error([&] { io::read_mesh(dir / "cut.stl"); }, {"cut.stl", "truncated"});
  write_bytes(dir / "header.stl", bytes.substr(0, 50));
  expect_error([&] { io::read_mesh(dir / "header.stl"); }, {"header.stl", "truncated"});
}

TEST(MeshIo, TruncatedBinaryPly) {
  test::TempDir dir;
  TriMesh m = icosphere(1);
  io::write_mesh(dir / "s.ply", m);
  std::string bytes = read_bytes(dir / "s.ply");
  for (std::size_t cut : {std::size_t(5), std::size_t(200), bytes.size() / 2}) {
    write_bytes(dir / "cut.ply", bytes.substr(0, bytes.size() - cut));
    expect_error([&] { io::read_mesh(dir / "cut.ply"); }, {"cut.ply", "truncated"});
  }
}

TEST(MeshIo, PlyWithWrongMagic) {
  test::TempDir dir;
  TriMesh m = icosphere(1);
  io::write_mesh(dir / "s.ply", m);
  std::string bytes = read_bytes(dir / "s.ply");
  bytes[2] = 'x';
  write_bytes(dir / "magic.ply", bytes);
  expect_error([&] { io::read_mesh(dir / "magic.ply"); }, {"magic.ply", "not a PLY file"});
  write_bytes(dir / "format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
  expect_error([&] { io::read_mesh(dir / "format.ply"); }, {"format.ply", "format"});
  // OpenMesh 9.0 loops forever on a header token it cannot parse; we must stop first.
  std::string version = bytes;
  version[2] = 'y';
  version.replace(version.find("1.0"), 3, "\x15.0");
  write_bytes(dir / "version.ply", version);
  expect_error([&] { io::read_mesh(dir / "version.ply"); }, {"version.ply", "format"});
  std::string count = bytes;
  count[2] = 'y';
  count.replace(count.find("vertex 42"), 9, "vertex 4x");
  write_bytes(dir / "count.ply", count);
  expect_error([&] { io::read_mesh(dir / "count.ply"); }, {"count.ply", "element"});
}

TEST(MeshIo, AsciiPlyWithNanOrShortFace) {
  test::TempDir dir;
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  io::write_text_file(dir / "nan.ply", head + "nan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_error([&] { io::read_mesh(dir / "nan.ply"); }, {"nan.ply", "line 10", "'nan'"});
  io::write_text_file(dir / "short.ply", head + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n");
  expect_error([&] { io::read_mesh(dir / "short.ply"); }, {"short.ply", "truncated"});
  io::write_text_file(dir / "range.ply", head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  expect_error([&] { io::read_mesh(dir / "range.ply"); }, {"range.ply", "out of range"});
}

TEST(MeshIo, ObjFaceIndexOutOfRange) {
  test::TempDir dir;
  io::write_text_file(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n");
  expect_error([&] { io::read_mesh(dir / "bad.obj"); },
               {"bad.obj", "line 5", "face index 9", "out of range"});
  io::write_text_file(dir / "zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  expect_error([&] { io::read_mesh(dir / "zero.obj"); }, {"zero.obj", "index 0"});
  io::write_text_file(dir / "rel.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
  expect_error([&] { io::read_mesh(dir / "rel.obj"); }, {"rel.obj", "before the first vertex"});
  io::write_text_file(dir / "rep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 3\n");
  expect_error([&] { io::read_mesh(dir / "rep.obj"); }, {"rep.obj", "repeats vertex 1"});
}

TEST(MeshIo, ObjWithNanCoordinate) {
  test::TempDir dir;
  for (const char* bad : {"nan", "inf", "1e999", "1.5x"}) {
    io::write_text_file(dir / "nan.obj",
                        std::string("v 0 0 0\nv ") + bad + " 0 0\nv 0 1 0\nf 1 2 3\n");
    expect_error([&] { io::read_mesh(dir / "nan.obj"); }, {"nan.obj", "line 2", "not a finite"});
  }
  io::write_text_file(dir / "nof.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expect_error([&] { io::read_mesh(dir / "nof.obj"); }, {"nof.obj", "no faces"});
}

TEST(MeshIo, OffWithNanOrTruncated) {
  test::TempDir dir;
  io::write_text_file(dir / "nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n");
  expect_error([&] { io::read_mesh(dir / "nan.off"); }, {"nan.off", "line 4", "not a finite"});
  io::write_text_file(dir / "cut.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n");
  expect_error([&] { io::read_mesh(dir / "cut.off"); }, {"cut.off", "truncated"});
}

TEST(MeshIo, AsciiStlWithNanOrTruncated) {
  test::TempDir dir;
  const std::string facet =
      "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n"
      "endfacet\n";
  io::write_text_file(dir / "ok.stl", "solid x\n" + facet + facet + "endsolid x\n");
  EXPECT_EQ(io::read_mesh(dir / "ok.stl").F.rows(), 2);
  io::write_text_file(dir / "two.stl", "solid a\n" + facet + "endsolid a\nsolid b\n" + facet +
                                           "endsolid b\n");
  EXPECT_EQ(io::read_mesh(dir / "two.stl").F.rows(), 2);
  io::write_text_file(dir / "cut.stl", "solid x\n" + facet + facet.substr(0, 40));
  expect_error([&] { io::read_mesh(dir / "cut.stl"); }, {"cut.stl", "truncated"});
  std::string nan = facet;
  nan.replace(nan.find("vertex 1 0 0"), 12, "vertex 1 nan 0");
  io::write_text_file(dir / "nan.stl", "solid x\n" + nan + "endsolid x\n");
  expect_error([&] { io::read_mesh(dir / "nan.stl"); }, {"nan.stl", "not a finite"});
}

TEST(MeshIo, WriteToImpossiblePathLeavesNoTemp) {
  test::TempDir dir;
  TriMesh m = icosphere(1);
  io::write_text_file(dir / "file", "x");
  for (const char* ext : {".obj", ".ply", ".off", ".stl"}) {
    const std::string path = dir / (std::string("file/sub/m") + ext);
    EXPECT_THROW(io::write_mesh(path, m), Error) << ext;
  }
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}

TEST(MeshIo, WriteRejectsBadMeshAndLeavesNothing) {
  test::TempDir dir;
  TriMesh m = icosphere(1);
  m.F(3, 1) = static_cast<int>(m.V.rows());
  for (const char* name : {"m.obj", "m.ply", "m.off", "m.stl"}) {
    expect_error([&] { io::write_mesh(dir / name, m); }, {name, "face 3"});
    EXPECT_FALSE(fs::exists(dir / name));
  }
  m = icosphere(1);
  m.face_labels.resize(3);
  EXPECT_THROW(io::write_mesh(dir / "l.ply", m), Error);
  EXPECT_TRUE(test::folder_has_no_temp_files(dir.path().string()));
}
