#pragma once
// Offscreen rendering of a figure (figure.h) with VTK: needs an X display (under Xvfb where
// there is none: `xvfb-run -a hview ...`).
#include <string>
#include <vector>

#include "hand/view/figure.h"

namespace hand::view {

/// True when an X display opens (VTK aborts the process without one); `why` says what failed.
bool display_available(std::string* why = nullptr);

/// Renders every panel into one picture. Throws hand::Error when no display opens or a panel
/// holds bad data (a mesh failing io::validate_mesh, a tet index out of range).
Rendered render_figure(const Figure& figure, const RenderOptions& options);

/// The pixel boxes (x0, y0, x1, y1; top-left origin) render_figure gives the figure's panels.
std::vector<Eigen::Vector4i> panel_cells(const Figure& figure, const RenderOptions& options);

/// render_figure's picture written as PNG through a staged file (none on failure).
Rendered render_to_png(const Figure& figure, const RenderOptions& options, const std::string& path);

}  // namespace hand::view
