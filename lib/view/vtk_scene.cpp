// The VTK actors of hview's figure items.
#include "vtk_scene.h"

#include <vtkActor.h>
#include <vtkActor2D.h>
#include <vtkArrowSource.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataMapper2D.h>
#include <vtkPolyDataNormals.h>
#include <vtkProperty.h>
#include <vtkProperty2D.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSphereSource.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>
#include <array>
#include <map>
#include <set>

#include "hand/core/error.h"
#include "hand/io/mesh_io.h"
#include "hand/sim/embed.h"
#include "hand/view/colours.h"

namespace hand::view {
namespace {

vtkSmartPointer<vtkPolyData> to_polydata(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  vtkNew<vtkPoints> points;
  points->SetDataTypeToDouble();
  points->SetNumberOfPoints(V.rows());
  for (Eigen::Index i = 0; i < V.rows(); ++i) points->SetPoint(i, V(i, 0), V(i, 1), V(i, 2));
  vtkNew<vtkCellArray> cells;
  cells->AllocateExact(F.rows(), F.rows() * 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const vtkIdType ids[3] = {F(f, 0), F(f, 1), F(f, 2)};
    cells->InsertNextCell(3, ids);
  }
  auto poly = vtkSmartPointer<vtkPolyData>::New();
  poly->SetPoints(points);
  poly->SetPolys(cells);
  return poly;
}

vtkSmartPointer<vtkPolyData> with_normals(vtkPolyData* poly) {
  vtkNew<vtkPolyDataNormals> normals;
  normals->SetInputData(poly);
  normals->SplittingOff();
  normals->ConsistencyOff();
  normals->ComputePointNormalsOn();
  normals->Update();
  return normals->GetOutput();
}

// White (0) to dark red (max): how far the surface is from the other one.
vtkSmartPointer<vtkLookupTable> heat_table(double max) {
  auto lut = vtkSmartPointer<vtkLookupTable>::New();
  lut->SetNumberOfTableValues(256);
  for (int i = 0; i < 256; ++i) {
    const double t = i / 255.0;
    lut->SetTableValue(i, 1.0 - 0.25 * t, 1.0 - 0.85 * t, 1.0 - 0.85 * t - 0.1 * t * t, 1.0);
  }
  lut->SetRange(0, max > 0 ? max : 1);
  lut->Build();
  return lut;
}

void style_surface(vtkProperty* p, const MeshItem& m) {
  p->SetColor(m.colour[0], m.colour[1], m.colour[2]);
  p->SetOpacity(m.opacity);
  p->SetAmbient(0.18);
  p->SetDiffuse(0.82);
  p->SetSpecular(m.style == Style::Bone ? 0.18 : 0.08);
  p->SetSpecularPower(24);
}

int find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

// The boundary faces of the whole mesh that are not on its outer surface (the component of
// boundary faces that reaches furthest out in x), as sorted corner triples.
std::set<std::array<int, 3>> cavity_faces(const TetMesh& mesh) {
  const Eigen::MatrixXi B = sim::boundary_faces(mesh.T);
  std::vector<int> parent(static_cast<std::size_t>(mesh.V.rows()));
  for (std::size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  for (Eigen::Index f = 0; f < B.rows(); ++f)
    for (int k = 1; k < 3; ++k) parent[find(parent, B(f, k))] = find(parent, B(f, 0));
  int outer = -1;
  for (Eigen::Index f = 0; f < B.rows(); ++f)
    if (outer < 0 || mesh.V(B(f, 0), 0) > mesh.V(outer, 0)) outer = B(f, 0);
  std::set<std::array<int, 3>> out;
  for (Eigen::Index f = 0; f < B.rows(); ++f)
    if (find(parent, B(f, 0)) != find(parent, outer)) {
      std::array<int, 3> t = {B(f, 0), B(f, 1), B(f, 2)};
      std::sort(t.begin(), t.end());
      out.insert(t);
    }
  return out;
}

// The faces of F (with their owner tets) that are not cavity faces.
void drop_cavities(const TetMesh& mesh, Eigen::MatrixXi& F, Eigen::VectorXi& owner) {
  const auto cavity = cavity_faces(mesh);
  Eigen::Index n = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::array<int, 3> t = {F(f, 0), F(f, 1), F(f, 2)};
    std::sort(t.begin(), t.end());
    if (cavity.count(t)) continue;
    F.row(n) = F.row(f), owner[n] = owner[f], ++n;
  }
  F.conservativeResize(n, 3);
  owner.conservativeResize(n);
}

}  // namespace

void add_mesh(vtkRenderer* r, const MeshItem& m) {
  io::validate_mesh(m.mesh.V, m.mesh.F, m.name.empty() ? "mesh" : m.name);
  auto poly = to_polydata(m.mesh.V, m.mesh.F);
  vtkNew<vtkPolyDataMapper> mapper;
  vtkSmartPointer<vtkLookupTable> lut;
  if (m.scalars.size() == m.mesh.V.rows() && m.scalars.size() > 0) {
    vtkNew<vtkDoubleArray> s;
    s->SetName("value");
    s->SetNumberOfValues(m.scalars.size());
    for (Eigen::Index i = 0; i < m.scalars.size(); ++i) s->SetValue(i, m.scalars[i]);
    poly->GetPointData()->SetScalars(s);
    lut = heat_table(m.scalar_max);
  }
  mapper->SetInputData(with_normals(poly));
  if (lut) {
    mapper->SetLookupTable(lut);
    mapper->SetScalarRange(lut->GetRange());
    mapper->ScalarVisibilityOn();
  } else {
    mapper->ScalarVisibilityOff();
  }
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  style_surface(actor->GetProperty(), m);
  r->AddActor(actor);
}

void add_tets(vtkRenderer* r, const TetItem& item) {
  const TetMesh& mesh = item.mesh;
  if (mesh.T.size() && (mesh.T.minCoeff() < 0 || mesh.T.maxCoeff() >= mesh.V.rows()))
    throw Error("tet mesh: a tet index is out of range");
  std::vector<int> kept;
  for (Eigen::Index t = 0; t < mesh.T.rows(); ++t) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) c += mesh.V.row(mesh.T(t, k)).transpose() / 4.0;
    if (!item.cut || item.cut_normal.dot(c - item.cut_point) < 0) kept.push_back(static_cast<int>(t));
  }
  Eigen::MatrixXi T(static_cast<Eigen::Index>(kept.size()), 4);
  for (std::size_t i = 0; i < kept.size(); ++i) T.row(static_cast<Eigen::Index>(i)) = mesh.T.row(kept[i]);
  Eigen::VectorXi owner;
  Eigen::MatrixXi F = sim::boundary_faces(T, &owner);
  if (item.hide_cavities) drop_cavities(mesh, F, owner);
  auto poly = to_polydata(mesh.V, F);
  const auto mat = mesh.cell_data.find("material");
  vtkNew<vtkUnsignedCharArray> colours;
  colours->SetNumberOfComponents(3);
  colours->SetNumberOfTuples(F.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const int t = kept[owner[f]];
    int m = mat == mesh.cell_data.end() ? -1 : static_cast<int>(mat->second.values(t, 0));
    const std::string name = m >= 0 && m < static_cast<int>(mesh.materials.size()) ? mesh.materials[m].name : "";
    const auto c = to_rgb8(name.empty() ? Eigen::Vector3d(0.8, 0.8, 0.8) : material_colour(name));
    colours->SetTypedTuple(f, c.data());
  }
  poly->GetCellData()->SetScalars(colours);
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(poly);
  mapper->SetScalarModeToUseCellData();
  mapper->SetColorModeToDirectScalars();
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetEdgeVisibility(item.edges);
  actor->GetProperty()->SetEdgeColor(0.33, 0.3, 0.3);
  actor->GetProperty()->SetAmbient(0.25);
  actor->GetProperty()->SetDiffuse(0.75);
  r->AddActor(actor);
}

void add_arrow(vtkRenderer* r, const Arrow& a) {
  const Eigen::Vector3d d = a.to - a.from;
  const double len = d.norm();
  vtkSmartPointer<vtkPolyData> shape;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity() * a.radius_mm;
  if (len < 1e-9) {
    vtkNew<vtkSphereSource> s;
    s->SetThetaResolution(24), s->SetPhiResolution(16), s->SetRadius(1.0);
    s->Update();
    shape = s->GetOutput();
  } else {
    vtkNew<vtkArrowSource> s;  // along +x from 0 to 1
    s->SetShaftResolution(20), s->SetTipResolution(24);
    s->SetShaftRadius(a.radius_mm / len), s->SetTipRadius(2.4 * a.radius_mm / len);
    s->SetTipLength(std::min(0.35, 7.0 * a.radius_mm / len));
    s->Update();
    shape = s->GetOutput();
    const Eigen::Vector3d x = d / len;
    const Eigen::Vector3d y = (std::abs(x.z()) < 0.9 ? x.cross(Eigen::Vector3d::UnitZ()) : x.cross(Eigen::Vector3d::UnitX())).normalized();
    R.col(0) = d, R.col(1) = y * len, R.col(2) = x.cross(y) * len;
  }
  vtkPoints* p = shape->GetPoints();
  for (vtkIdType i = 0; i < p->GetNumberOfPoints(); ++i) {
    double q[3];
    p->GetPoint(i, q);
    const Eigen::Vector3d w = a.from + R * Eigen::Vector3d(q[0], q[1], q[2]);
    p->SetPoint(i, w.data());
  }
  shape->GetPointData()->SetNormals(nullptr);
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(with_normals(shape));
  mapper->ScalarVisibilityOff();
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetColor(a.colour[0], a.colour[1], a.colour[2]);
  actor->GetProperty()->SetSpecular(0.3);
  r->AddActor(actor);
}

void add_colour_bar(vtkRenderer* r, const Eigen::Vector4i& box, int height, double max, const std::string& title,
                    int font) {
  vtkNew<vtkScalarBarActor> bar;
  bar->SetLookupTable(heat_table(max));
  bar->SetTitle(title.c_str());
  bar->SetNumberOfLabels(5);
  bar->SetLabelFormat("%.2f");
  bar->SetOrientationToVertical();
  bar->GetPositionCoordinate()->SetCoordinateSystemToViewport();
  bar->GetPositionCoordinate()->SetValue(box[0], height - box[3]);
  bar->GetPosition2Coordinate()->SetCoordinateSystemToViewport();
  bar->GetPosition2Coordinate()->SetValue(box[2] - box[0], box[3] - box[1]);
  bar->UnconstrainedFontSizeOn();
  bar->SetBarRatio(0.35);
  for (vtkTextProperty* t : {bar->GetTitleTextProperty(), bar->GetLabelTextProperty()}) {
    t->SetColor(0.1, 0.1, 0.1);
    t->SetFontSize(font);
    t->ShadowOff();
    t->ItalicOff();
    t->BoldOff();
  }
  r->AddActor2D(bar);
}

void add_swatch(vtkRenderer* r, const Eigen::Vector4i& box, int height, const Eigen::Vector3d& colour) {
  vtkNew<vtkPoints> pts;
  const double x0 = box[0], x1 = box[2], y0 = height - box[3], y1 = height - box[1];
  pts->InsertNextPoint(x0, y0, 0), pts->InsertNextPoint(x1, y0, 0);
  pts->InsertNextPoint(x1, y1, 0), pts->InsertNextPoint(x0, y1, 0);
  vtkNew<vtkCellArray> quad;
  const vtkIdType ids[4] = {0, 1, 2, 3};
  quad->InsertNextCell(4, ids);
  vtkNew<vtkPolyData> poly;
  poly->SetPoints(pts);
  poly->SetPolys(quad);
  vtkNew<vtkPolyDataMapper2D> mapper;
  mapper->SetInputData(poly);
  vtkNew<vtkActor2D> actor;
  actor->SetMapper(mapper);
  const auto c = to_rgb8(colour);
  actor->GetProperty()->SetColor(c[0] / 255.0, c[1] / 255.0, c[2] / 255.0);
  r->AddActor2D(actor);
}

}  // namespace hand::view
