#pragma once
// What hview draws: a figure of one or more panels (3D scenes or pictures) in a grid, with a
// legend strip on the right and a title strip on top, rendered offscreen by VTK (render.h).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "hand/io/image.h"
#include "hand/io/mesh_io.h"
#include "hand/io/tet_io.h"
#include "hand/io/volume.h"
#include "hand/view/camera.h"

namespace hand::view {

/// How a triangle mesh is drawn: a bone (opaque, its colour, in the legend), the skin
/// (translucent skin colour) or a plain surface.
enum class Style { Bone, Skin, Surface };

struct MeshItem {
  TriMesh mesh;
  std::string name;  ///< the legend's label (bones: the bone name)
  Style style = Style::Surface;
  Eigen::Vector3d colour{0.75, 0.75, 0.75};
  double opacity = 1.0;
  bool legend = true;
  /// Per vertex (#V) values shown through a blue-white-red colour map from 0 to scalar_max,
  /// with a colour bar titled scalar_title; empty: the plain colour.
  Eigen::VectorXd scalars;
  double scalar_max = 1.0;
  std::string scalar_title;
};

/// A tet mesh drawn by its boundary faces coloured by material ("material" cell field and the
/// material table), optionally cut: only the tets whose centroid lies on the negative side of
/// the plane (n . (x - p) < 0) are kept, whole, so that the cut shows the tets themselves.
struct TetItem {
  TetMesh mesh;
  bool cut = false;
  Eigen::Vector3d cut_point = Eigen::Vector3d::Zero();
  Eigen::Vector3d cut_normal = Eigen::Vector3d::UnitX();
  bool edges = true;
  bool legend = true;  ///< the materials in the legend
  /// Leave out the faces on the mesh's inner boundaries (the bone cavities), so that bone
  /// meshes drawn with the tets show instead of the tets' faces on them.
  bool hide_cavities = false;
};

/// An arrow from `from` to `to` (mm); a sphere when they coincide.
struct Arrow {
  Eigen::Vector3d from = Eigen::Vector3d::Zero(), to = Eigen::Vector3d::Zero();
  Eigen::Vector3d colour{0, 0, 0};
  double radius_mm = 0.6;
};

/// A 2D picture drawn pixel for pixel: `draw(width, height)` is called with the panel's size
/// in pixels and returns an image of at most that size, shown at the top, centred across.
struct ImageItem {
  std::function<io::Image(int width, int height)> draw;
};

struct LegendEntry {
  std::string label;
  Eigen::Vector3d colour;
};

/// One cell of the figure's grid: a 3D scene (meshes, tets, arrows) or a picture.
struct Panel {
  std::vector<MeshItem> meshes;
  std::vector<TetItem> tets;
  std::vector<Arrow> arrows;
  std::optional<ImageItem> image;
  std::string caption;            ///< top left of the panel
  std::optional<Camera> camera;   ///< else fitted (RenderOptions)
  std::optional<View> view;       ///< the view fitted when there is no camera
};

struct Figure {
  std::vector<Panel> panels;
  int columns = 0;     ///< 0: a near-square grid for the picture's shape
  std::string title;   ///< a strip on top; none when empty
  /// Entries after the automatic ones (bones and surfaces with `legend`, tet materials).
  std::vector<LegendEntry> legend;
  /// One camera fitted to all panels' scenes together (poses side by side); else each its own.
  bool shared_camera = true;
};

struct RenderOptions {
  int width = 1600, height = 1000;
  std::optional<Camera> camera;  ///< for every panel without its own (--camera FILE.json)
  View view = View::Back;        ///< for panels without a camera or view of their own
  HandFrame frame;               ///< the anatomy the views refer to
  bool legend = true;            ///< the legend strip (when there is anything to list)
  double view_angle_deg = 25;
};

/// Where a panel landed: its camera and its viewport in pixels (x0, y0, x1, y1; top-left
/// origin, x1 and y1 excluded).
struct PanelLayout {
  Camera camera;
  Eigen::Vector4i viewport_px;
};
struct LegendSwatch {
  std::string label;
  Eigen::Vector3d colour;
  Eigen::Vector4i box_px;  ///< the colour square (x0, y0, x1, y1), top-left origin
};
struct Rendered {
  io::Image image;  ///< RGB, width x height
  std::vector<PanelLayout> panels;
  std::vector<LegendSwatch> legend;
};

/// The bounds of a panel's 3D scene (empty box for a picture panel).
Eigen::AlignedBox3d scene_bounds(const Panel& panel);
/// Points of a panel's 3D scene for fitting a camera: every vertex (and arrow end), every
/// k-th of each mesh's when there are more than about `max_points`.
Eigen::MatrixXd scene_points(const Panel& panel, Eigen::Index max_points = 60000);
/// scene_points of every panel of a figure together.
Eigen::MatrixXd figure_points(const Figure& figure, Eigen::Index max_points = 60000);

/// The legend entries of a figure: every mesh with `legend` (bones by name, first occurrence),
/// the materials of tet items with `legend`, then figure.legend.
std::vector<LegendEntry> legend_entries(const Figure& figure);

}  // namespace hand::view
