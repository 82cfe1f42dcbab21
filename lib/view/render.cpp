// Offscreen VTK rendering of hview's figures. VTK stays in this file (and vtk_scene.cpp).
#include "hand/view/render.h"

#include <X11/Xlib.h>
#include <vtkAutoInit.h>
#include <vtkCamera.h>
#include <vtkImageActor.h>
#include <vtkImageData.h>
#include <vtkImageMapper3D.h>
#include <vtkLightKit.h>
#include <vtkNew.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/image.h"
#include "hand/io/output.h"
#include "vtk_scene.h"

VTK_MODULE_INIT(vtkRenderingOpenGL2);
VTK_MODULE_INIT(vtkRenderingFreeType);

namespace hand::view {
namespace {

// Pixel boxes (x0, y0, x1, y1), top-left origin, of the strips and the panel cells.
struct Layout {
  int width = 0, height = 0, title_h = 0, legend_w = 0, font = 16, columns = 1, rows = 1;
  int legend_font = 16, per_column = 1;
  std::vector<Eigen::Vector4i> cells;
  Eigen::Vector4i legend, title;
};

// The legend's width; its font shrinks (to 3/4) before the entries take a second column.
// The first mesh with scalars: the one colour bar of a figure.
const MeshItem* scalar_mesh(const Figure& figure) {
  for (const auto& p : figure.panels)
    for (const auto& m : p.meshes)
      if (m.scalars.size() > 0) return &m;
  return nullptr;
}

void size_legend(Layout& L, const std::vector<LegendEntry>& entries, int avail_h, bool bar) {
  L.legend_w = bar ? L.font * 8 : 0;
  if (entries.empty()) return;
  const int n = static_cast<int>(entries.size());
  L.legend_font = L.font;
  while (L.legend_font > std::max(10, L.font * 3 / 4) && n * L.legend_font * 1.6 > avail_h - 2 * L.legend_font)
    --L.legend_font;
  const int row = static_cast<int>(L.legend_font * 1.6);
  L.per_column = std::max(1, (avail_h - 2 * L.legend_font) / row);
  const int cols = (n + L.per_column - 1) / L.per_column;
  std::size_t longest = 0;
  for (const auto& e : entries) longest = std::max(longest, e.label.size());
  const int col_w = static_cast<int>(L.legend_font * (2.2 + 0.62 * static_cast<double>(longest))) + L.legend_font;
  L.legend_w = std::max(L.legend_w, cols * col_w + L.legend_font);
}

// The long and short extents of the figure's 3D scenes across the view (1.25 : 1 without any).
std::pair<double, double> content_shape(const Figure& figure, const HandFrame& frame) {
  Eigen::AlignedBox3d box;
  for (const auto& p : figure.panels) box.extend(scene_bounds(p));
  if (box.isEmpty()) return {1.25, 1.0};
  const Eigen::Vector3d s = box.sizes();
  const double along = s.dot(frame.distal.cwiseAbs()), across = s.dot(frame.ulnar.cwiseAbs());
  return {std::max({along, across, 1e-6}), std::max(std::min(along, across), 1e-6)};
}

// The number of columns that shows the content largest (it may lie either way in a cell).
int grid_columns(int n, int columns, int w, int h, std::pair<double, double> shape) {
  if (columns > 0) return std::min(columns, n);
  int best = 1;
  double best_scale = -1;
  for (int c = 1; c <= n; ++c) {
    const double cw = static_cast<double>(w) / c, ch = static_cast<double>(h) / ((n + c - 1) / c);
    const auto [L, S] = shape;
    const double scale = std::max(std::min(cw / L, ch / S), std::min(cw / S, ch / L));
    if (scale > best_scale * (1 + 1e-9)) best_scale = scale, best = c;
  }
  return best;
}

Layout make_layout(const Figure& figure, const RenderOptions& o, const std::vector<LegendEntry>& legend) {
  Layout L;
  L.width = o.width, L.height = o.height;
  L.font = std::clamp(o.height / 48, 12, 24);
  L.title_h = figure.title.empty() ? 0 : std::clamp(o.height / 18, 24, 72);
  if (o.legend) size_legend(L, legend, o.height - L.title_h, scalar_mesh(figure) != nullptr);
  L.legend_w = std::min(L.legend_w, o.width / 2);
  const int n = std::max<int>(1, static_cast<int>(figure.panels.size()));
  const int aw = o.width - L.legend_w, ah = o.height - L.title_h;
  L.columns = grid_columns(n, figure.columns, aw, ah, content_shape(figure, o.frame));
  L.rows = (n + L.columns - 1) / L.columns;
  for (int i = 0; i < n; ++i) {
    const int c = i % L.columns, r = i / L.columns;
    L.cells.emplace_back(aw * c / L.columns, L.title_h + ah * r / L.rows, aw * (c + 1) / L.columns,
                         L.title_h + ah * (r + 1) / L.rows);
  }
  L.legend = Eigen::Vector4i(aw, L.title_h, o.width, o.height);
  L.title = Eigen::Vector4i(0, 0, o.width, L.title_h);
  return L;
}

// A renderer covering a pixel box of the window.
vtkSmartPointer<vtkRenderer> add_renderer(vtkRenderWindow* window, const Eigen::Vector4i& box, int w, int h) {
  auto r = vtkSmartPointer<vtkRenderer>::New();
  r->SetViewport(static_cast<double>(box[0]) / w, 1.0 - static_cast<double>(box[3]) / h,
                 static_cast<double>(box[2]) / w, 1.0 - static_cast<double>(box[1]) / h);
  r->SetBackground(1, 1, 1);
  window->AddRenderer(r);
  return r;
}

void add_text(vtkRenderer* r, const std::string& text, int x, int y, int size, bool bold) {
  vtkNew<vtkTextActor> t;
  t->SetInput(text.c_str());
  t->GetTextProperty()->SetFontSize(size);
  t->GetTextProperty()->SetColor(0.12, 0.12, 0.12);
  t->GetTextProperty()->SetBold(bold);
  t->GetTextProperty()->SetVerticalJustificationToTop();
  t->SetPosition(x, y);
  r->AddActor2D(t);
}

void set_camera(vtkRenderer* r, const Camera& c) {
  vtkCamera* cam = r->GetActiveCamera();
  cam->SetPosition(c.position.data());
  cam->SetFocalPoint(c.focal_point.data());
  cam->SetViewUp(c.view_up.data());
  cam->SetViewAngle(c.view_angle_deg);
  cam->SetParallelProjection(c.parallel_scale > 0);
  if (c.parallel_scale > 0) cam->SetParallelScale(c.parallel_scale);
  r->ResetCameraClippingRange();
}

// A picture panel: draw() at the cell's size, shown pixel for pixel at the top, centred.
void add_picture(vtkRenderer* r, const ImageItem& item, int w, int h) {
  const io::Image img = item.draw(w, h);
  if (img.width <= 0 || img.height <= 0) return;
  vtkNew<vtkImageData> data;
  data->SetDimensions(img.width, img.height, 1);
  data->SetOrigin((w - img.width) / 2, h - img.height, 0);  // centred, at the top
  data->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* px = static_cast<unsigned char*>(data->GetScalarPointer());
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        const int src = img.channels >= 3 ? c : 0;
        px[(static_cast<std::size_t>(y) * img.width + x) * 3 + c] =
            img.pixels[(static_cast<std::size_t>(img.height - 1 - y) * img.width + x) * img.channels + src];
      }
  vtkNew<vtkImageActor> actor;
  actor->GetMapper()->SetInputData(data);
  actor->InterpolateOff();
  r->AddActor(actor);
  Camera cam;  // 1 world unit = 1 pixel
  cam.focal_point = Eigen::Vector3d(w / 2.0 - 0.5, h / 2.0 - 0.5, 0);
  cam.position = cam.focal_point + Eigen::Vector3d(0, 0, 1000);
  cam.parallel_scale = h / 2.0;
  set_camera(r, cam);
}

Camera panel_camera(const Figure& f, std::size_t i, const RenderOptions& o, const Layout& L) {
  const Panel& p = f.panels[i];
  if (p.camera) return *p.camera;
  if (o.camera) return *o.camera;
  const Eigen::MatrixXd points = f.shared_camera ? figure_points(f) : scene_points(p);
  const Eigen::Vector4i& c = L.cells[i];
  const double aspect = static_cast<double>(c[2] - c[0]) / std::max(1, c[3] - c[1]);
  return fit_camera(p.view.value_or(o.view), o.frame, points, aspect, o.view_angle_deg);
}

void add_scene(vtkRenderer* r, const Panel& p, const Camera& cam) {
  for (const auto& m : p.meshes) add_mesh(r, m);
  for (const auto& t : p.tets) add_tets(r, t);
  for (const auto& a : p.arrows) add_arrow(r, a);
  // Translucent skin: without depth peeling VTK 9 blends translucent surfaces order-independently
  // (weighted blending, one pass): here as good as peeling, at a third of its time in llvmpipe.
  r->SetUseDepthPeeling(0);
  r->GradientBackgroundOn();
  r->SetBackground(0.84, 0.86, 0.89);
  r->SetBackground2(1, 1, 1);
  r->SetUseFXAA(true);
  vtkNew<vtkLightKit> lights;
  lights->SetKeyLightIntensity(0.85);
  lights->AddLightsToRenderer(r);
  set_camera(r, cam);
}

// The legend strip: a colour square and a label per entry, then the colour bar of the scalars.
void add_legend(vtkRenderWindow* window, const Layout& L, const Figure& figure, const std::vector<LegendEntry>& entries,
                Rendered& out) {
  const MeshItem* scalars = scalar_mesh(figure);
  if (L.legend_w <= 0 || (entries.empty() && !scalars)) return;
  auto r = add_renderer(window, L.legend, L.width, L.height);
  const int f = L.legend_font, row = static_cast<int>(f * 1.6), lh = L.legend[3] - L.legend[1];
  const int n = static_cast<int>(entries.size());
  if (scalars) {
    const int top = f + std::min(n, L.per_column) * row + f;
    add_colour_bar(r, Eigen::Vector4i(f / 2, top, L.legend_w - f / 2, std::min(lh - f, top + lh / 2)), lh,
                   scalars->scalar_max, scalars->scalar_title, L.font);
  }
  const int col_w = (L.legend_w - f) / std::max(1, (n + L.per_column - 1) / L.per_column);
  for (int i = 0; i < n; ++i) {
    const int col = i / L.per_column, k = i % L.per_column;
    const int x0 = f / 2 + col * col_w, top = f + k * row;  // from the strip's top
    const Eigen::Vector4i box(x0, top, x0 + f, top + f);
    add_swatch(r, box, lh, entries[i].colour);
    add_text(r, entries[i].label, x0 + f * 3 / 2, lh - top + f / 5, f, false);
    out.legend.push_back({entries[i].label, entries[i].colour,
                          Eigen::Vector4i(L.legend[0] + box[0], L.legend[1] + box[1], L.legend[0] + box[2],
                                          L.legend[1] + box[3])});
  }
}

io::Image capture(vtkRenderWindow* window, int w, int h) {
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(window);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->Update();
  vtkImageData* data = grab->GetOutput();
  int dims[3];
  data->GetDimensions(dims);
  if (dims[0] != w || dims[1] != h) throw Error("internal: the rendered picture has the wrong size");
  io::Image img(w, h, 3);
  const auto* px = static_cast<const unsigned char*>(data->GetScalarPointer());
  for (int y = 0; y < h; ++y)
    std::copy_n(px + static_cast<std::size_t>(h - 1 - y) * w * 3, static_cast<std::size_t>(w) * 3,
                img.pixel(0, y));
  return img;
}

}  // namespace

std::vector<Eigen::Vector4i> panel_cells(const Figure& figure, const RenderOptions& options) {
  return make_layout(figure, options, legend_entries(figure)).cells;
}

bool display_available(std::string* why) {
  // The connection stays open: an X server resets when its last client leaves, and refuses
  // connections for a moment while it does (VTK's window would then find no display).
  static Display* kept = nullptr;
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  if (!kept) kept = XOpenDisplay(nullptr);
  if (kept) return true;
  const char* name = std::getenv("DISPLAY");
  if (why)
    *why = name && *name ? std::string("cannot open the X display '") + name + "'"
                         : std::string("no X display (DISPLAY is not set)");
  return false;
}

Rendered render_figure(const Figure& figure, const RenderOptions& o) {
  std::string why;
  if (!display_available(&why)) throw Error(why + "; run under a virtual one: xvfb-run -a hview ...");
  if (o.width < 16 || o.height < 16 || o.width > 16384 || o.height > 16384)
    throw Error("picture size " + std::to_string(o.width) + "x" + std::to_string(o.height) + " out of range");
  Timer timer;
  const std::vector<LegendEntry> entries = legend_entries(figure);
  const Layout L = make_layout(figure, o, entries);
  vtkNew<vtkRenderWindow> window;
  window->SetOffScreenRendering(1);
  window->SetMultiSamples(0);
  window->SetSize(o.width, o.height);
  add_renderer(window, Eigen::Vector4i(0, 0, o.width, o.height), o.width, o.height);  // white where no cell is
  Rendered out;
  for (std::size_t i = 0; i < figure.panels.size(); ++i) {
    const Panel& p = figure.panels[i];
    const Eigen::Vector4i& cell = L.cells[i];
    auto r = add_renderer(window, cell, o.width, o.height);
    const int cw = cell[2] - cell[0], ch = cell[3] - cell[1];
    if (p.image) {
      add_picture(r, *p.image, cw, ch);
      out.panels.push_back({Camera{}, cell});
    } else {
      const Camera cam = panel_camera(figure, i, o, L);
      add_scene(r, p, cam);
      out.panels.push_back({cam, cell});
    }
    if (!p.caption.empty()) add_text(r, p.caption, L.font / 2, ch - L.font / 3, L.font, true);
  }
  add_legend(window, L, figure, entries, out);
  if (L.title_h > 0) {
    auto r = add_renderer(window, L.title, o.width, o.height);
    add_text(r, figure.title, L.font, L.title_h - (L.title_h - L.font * 5 / 4) / 2, L.font * 5 / 4, true);
  }
  const double built = timer.seconds();
  window->Render();
  out.image = capture(window, o.width, o.height);
  log::verbose("hview: scene built in " + fixed(built, 2) + " s, rendered in " + fixed(timer.seconds() - built, 2) + " s");
  return out;
}

Rendered render_to_png(const Figure& figure, const RenderOptions& options, const std::string& path) {
  Rendered r = render_figure(figure, options);
  io::write_image(path, r.image);
  return r;
}

}  // namespace hand::view
