#pragma once
// Picture sequences of animations (frame meshes) and contact sheets of pictures.
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "hand/view/figure.h"

namespace hand::view {

/// The files matching a shell pattern ("sim/opposition/f*.obj"), sorted by name; throws
/// hand::Error naming the pattern when nothing matches.
std::vector<std::string> glob_files(const std::string& pattern);

/// The number of frame `path`: the digits that end its name ("f0012.obj" -> 12), else `index`.
long frame_number(const std::string& path, std::size_t index);

/// PATTERN (one printf integer conversion such as %04d, and %% for a percent sign) with the
/// frame_number of `path`. Throws hand::Error for a pattern without exactly one %d-style conversion.
std::string frame_output(const std::string& pattern, const std::string& path, std::size_t index);

/// One picture per frame mesh, written to frame_output(pattern, ...): `base`'s panel (its first,
/// or an empty one) with the frame's mesh as skin (translucent when the panel has bones) and
/// what `extra(number, panel)` adds (number: frame_number, or `numbers[i]` when given: the
/// frames' numbers where their names do not say them, such as the poses p00, p02 of a poses
/// CSV). One camera for all frames (fitted to the first and the last frame, or
/// options.camera), so that the pictures line up. Returns the files written.
std::vector<std::string> render_frames(const std::vector<std::string>& frames, const Figure& base,
                                       const std::string& pattern, const RenderOptions& options,
                                       const std::function<void(std::size_t, Panel&)>& extra = {},
                                       const std::vector<long>& numbers = {});

/// A contact sheet: each picture as a panel captioned with its file name (without extension),
/// scaled to fit its cell (OpenImageIO). Throws hand::Error naming a picture it cannot read.
Figure sheet_figure(const std::vector<std::string>& pictures, int columns = 0);

}  // namespace hand::view
