#include "hand/view/frames.h"

#include <glob.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <regex>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/view/render.h"
#include "hand/view/scene.h"

namespace fs = std::filesystem;

namespace hand::view {

std::vector<std::string> glob_files(const std::string& pattern) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> out;
  if (rc == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  if (out.empty()) throw Error(pattern, "no file matches");
  std::sort(out.begin(), out.end());
  return out;
}

long frame_number(const std::string& path, std::size_t index) {
  const std::string stem = fs::path(path).stem().string();
  std::size_t d = stem.size();
  while (d > 0 && std::isdigit(static_cast<unsigned char>(stem[d - 1]))) --d;
  return d < stem.size() && stem.size() - d < 10 ? std::stol(stem.substr(d)) : static_cast<long>(index);
}

namespace {

// PATTERN with `number`.
std::string numbered(const std::string& pattern, long number) {
  static const std::regex conv("%0?[0-9]*d");
  const std::string rest = std::regex_replace(pattern, std::regex("%%"), "");
  const auto n = std::distance(std::sregex_iterator(rest.begin(), rest.end(), conv), std::sregex_iterator());
  if (n != 1 || std::count(rest.begin(), rest.end(), '%') != 1)
    throw Error(pattern, "the output pattern needs exactly one integer conversion such as %04d");
  std::vector<char> buf(pattern.size() + 32);
  std::snprintf(buf.data(), buf.size(), pattern.c_str(), static_cast<int>(number));
  return buf.data();
}

}  // namespace

std::string frame_output(const std::string& pattern, const std::string& path, std::size_t index) {
  return numbered(pattern, frame_number(path, index));
}

namespace {

Panel frame_panel(const Figure& base, const std::string& path, long number,
                  const std::function<void(std::size_t, Panel&)>& extra) {
  Panel p = base.panels.empty() ? Panel{} : base.panels.front();
  if (extra) extra(static_cast<std::size_t>(number), p);
  const bool inside = !p.tets.empty() || std::any_of(p.meshes.begin(), p.meshes.end(), [](const MeshItem& m) {
                        return m.style == Style::Bone;
                      });
  p.meshes.push_back(skin_item(io::read_mesh(path), fs::path(path).stem().string(), inside ? 0.4 : 1.0));
  return p;
}

}  // namespace

std::vector<std::string> render_frames(const std::vector<std::string>& frames, const Figure& base,
                                       const std::string& pattern, const RenderOptions& options,
                                       const std::function<void(std::size_t, Panel&)>& extra,
                                       const std::vector<long>& numbers) {
  if (frames.empty()) throw Error(pattern, "no frames");
  if (!numbers.empty() && numbers.size() != frames.size())
    throw Error(pattern, std::to_string(numbers.size()) + " frame numbers for " + std::to_string(frames.size()) + " frames");
  std::vector<long> number(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    number[i] = numbers.empty() ? frame_number(frames[i], i) : numbers[i];
    numbered(pattern, number[i]);  // check first
  }
  RenderOptions o = options;
  if (!o.camera) {
    Figure first = base;
    first.panels = {frame_panel(base, frames.front(), number.front(), extra)};
    const Eigen::Vector4i cell = panel_cells(first, o).front();
    first.panels.push_back(frame_panel(base, frames.back(), number.back(), extra));
    o.camera = fit_camera(first.panels.front().view.value_or(o.view), o.frame, figure_points(first),
                          static_cast<double>(cell[2] - cell[0]) / (cell[3] - cell[1]), o.view_angle_deg, 0.05);
  }
  std::vector<std::string> written;
  Progress progress("frames", frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    Figure fig = base;
    fig.panels = {frame_panel(base, frames[i], number[i], extra)};
    fig.panels.front().caption = fs::path(frames[i]).stem().string();
    const std::string out = numbered(pattern, number[i]);
    render_to_png(fig, o, out);
    written.push_back(out);
    progress.advance();
  }
  return written;
}

}  // namespace hand::view
