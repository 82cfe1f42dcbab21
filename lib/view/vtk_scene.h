#pragma once
// Private to lib/view: the VTK actors of figure items (vtk_scene.cpp).
#include <Eigen/Core>
#include <string>

#include "hand/view/figure.h"

class vtkRenderer;

namespace hand::view {

/// Adds a mesh's actor (scalars through the colour map of add_colour_bar).
void add_mesh(vtkRenderer* renderer, const MeshItem& item);
/// Adds the boundary of the (cut) tets, coloured by material, edges drawn.
void add_tets(vtkRenderer* renderer, const TetItem& item);
void add_arrow(vtkRenderer* renderer, const Arrow& arrow);
/// The colour bar of meshes' scalars (0 to `max`), vertical, in `box` (as add_swatch).
void add_colour_bar(vtkRenderer* renderer, const Eigen::Vector4i& box, int height, double max,
                    const std::string& title, int font);
/// A flat colour square at `box` (x0, y0, x1, y1 from the renderer's top-left; `height`: the
/// renderer's height in pixels).
void add_swatch(vtkRenderer* renderer, const Eigen::Vector4i& box, int height, const Eigen::Vector3d& colour);

}  // namespace hand::view
