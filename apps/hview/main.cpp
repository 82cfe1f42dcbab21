// hview: PNG pictures of meshes, tet meshes, rigs, volumes and label maps, and of every stage of
// a subject folder, rendered offscreen by VTK (issue 15).
//   hview SCENE... --out PNG [--camera palm|back|side|radial|ulnar|FILE.json] [--size 1600x1000]
//         [--frames 'GLOB' --out-pattern frames/f%04d.png]
//   hview --subject DIR --stage seg|bones|reg|rig|tet|sim|sheet|all [--pose pNN] [--anim NAME] [--out DIR]
//   hview --sheet PNG... --out SHEET.png
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/rig/skeleton.h"
#include "hand/subject/subject.h"
#include "hand/view/frames.h"
#include "hand/view/render.h"
#include "hand/view/scene.h"
#include "hand/view/stages.h"

namespace fs = std::filesystem;
using namespace hand;

namespace {

struct Options {
  std::vector<std::string> scene;
  std::string out, camera, size = "1600x1000", frames, pattern, subject, stage, pose, anim, skeleton, title;
  bool cut = false, no_legend = false, sheet = false;
  int columns = 0;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("scene", o.scene, "Meshes, folders of bone meshes, tet meshes, rig.json, volumes (or PNGs with --sheet)");
  app.add_option("--out", o.out, "Output PNG (subject mode: folder, default SUBJECT/pictures)");
  app.add_option("--camera", o.camera, "palm, back, side, radial, ulnar, or a camera FILE.json");
  app.add_option("--size", o.size, "Picture size WIDTHxHEIGHT")->capture_default_str();
  app.add_option("--frames", o.frames, "Frame meshes, a quoted shell pattern: one picture per frame");
  app.add_option("--out-pattern", o.pattern, "With --frames: output names, e.g. frames/f%04d.png");
  app.add_option("--subject", o.subject, "Subject folder: pictures of a stage's outputs");
  app.add_option("--stage", o.stage, "seg, bones, reg, rig, tet, sim, sheet or all");
  app.add_option("--pose", o.pose, "Subject mode: one pose (pNN) for seg, bones, reg");
  app.add_option("--anim", o.anim, "Subject mode, stage sim: one animation (default: all in sim/ and skinning/)");
  app.add_option("--skeleton", o.skeleton, "skeleton.json naming the bones (default: the subject's, else share/)");
  app.add_option("--title", o.title, "A title strip on top of the picture");
  app.add_option("--columns", o.columns, "Panels per row (default: chosen for the picture's shape)");
  app.add_flag("--cut", o.cut, "Cut tet meshes open through the middle finger (explicit mode)");
  app.add_flag("--no-legend", o.no_legend, "No legend strip");
  app.add_flag("--sheet", o.sheet, "Compose the SCENE pictures (PNGs) into one contact sheet");
}

// Runs this process again under a virtual X server when there is no display (VTK would abort).
void rerun_under_xvfb(int argc, char** argv) {
  if (view::display_available() || std::getenv("HAND_VIEW_XVFB")) return;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return;
  setenv("HAND_VIEW_XVFB", "1", 1);
  std::vector<std::string> args = {"xvfb-run", "-a", "-s", "-screen 0 1280x1024x24 -noreset", self.string()};
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  std::vector<char*> c;
  for (auto& a : args) c.push_back(a.data());
  c.push_back(nullptr);
  log::verbose("hview: no X display, running under xvfb-run");
  execvp("xvfb-run", c.data());  // returns only when xvfb-run is not there
}

view::RenderOptions render_options(const Options& o, bool& view_given) {
  view::RenderOptions r;
  std::smatch m;
  static const std::regex size("([0-9]{2,5})x([0-9]{2,5})");
  if (!std::regex_match(o.size, m, size)) throw CLI::ValidationError("--size", "expected WIDTHxHEIGHT, e.g. 1600x1000");
  r.width = std::stoi(m[1]), r.height = std::stoi(m[2]);
  r.legend = !o.no_legend;
  view_given = false;
  if (o.camera.empty()) return r;
  view::View v;
  if (view::parse_view(o.camera, v)) {
    r.view = v;
    view_given = true;
  } else {
    r.camera = view::load_camera(o.camera);
  }
  return r;
}

rig::Skeleton skeleton_of(const Options& o) {
  if (!o.skeleton.empty()) return rig::load_skeleton(o.skeleton);
  if (!o.subject.empty() && fs::exists(subject::skeleton(o.subject))) return rig::load_skeleton(subject::skeleton(o.subject));
  return rig::default_skeleton();
}

int run_files(const Options& o, const view::RenderOptions& r0, cli::Tool& tool) {
  view::RenderOptions r = r0;
  const rig::Skeleton skeleton = skeleton_of(o);
  view::Figure fig;
  if (o.sheet) {
    fig = view::sheet_figure(o.scene, o.columns);
  } else if (!o.scene.empty()) {
    view::HandFrame frame;
    fig = view::figure_from_files(o.scene, skeleton, o.cut, &frame);
    r.frame = frame;
  }
  fig.title = o.title;
  if (o.columns > 0) fig.columns = o.columns;
  if (!o.frames.empty()) {
    const auto written = view::render_frames(view::glob_files(o.frames), fig, o.pattern, r);
    tool.summary().set("pictures", written);
    tool.set_result_line("hview: " + std::to_string(written.size()) + " frames -> " + o.pattern);
    return 0;
  }
  const view::Rendered out = view::render_to_png(fig, r, o.out);
  nlohmann::json panels = nlohmann::json::array(), legend = nlohmann::json::array();
  for (const auto& p : out.panels)
    panels.push_back({{"camera", view::camera_to_json(p.camera)},
                      {"viewport_px", {p.viewport_px[0], p.viewport_px[1], p.viewport_px[2], p.viewport_px[3]}}});
  for (const auto& l : out.legend)
    legend.push_back({{"label", l.label},
                      {"rgb", {l.colour[0], l.colour[1], l.colour[2]}},
                      {"box_px", {l.box_px[0], l.box_px[1], l.box_px[2], l.box_px[3]}}});
  tool.summary().set("pictures", {o.out});
  tool.summary().set("panels", panels);
  tool.summary().set("legend", legend);
  tool.set_result_line("hview: wrote " + o.out);
  return 0;
}

int run_subject(const Options& o, const view::RenderOptions& r, bool view_given, cli::Tool& tool) {
  view::Stage stage;
  if (!view::parse_stage(o.stage, stage)) throw CLI::ValidationError("--stage", "expected seg, bones, reg, rig, tet, sim, sheet or all");
  view::StageOptions s;
  s.pose = o.pose, s.anim = o.anim, s.render = r;
  if (view_given) s.view = r.view;
  const std::string out = o.out.empty() ? subject::pictures_dir(o.subject).string() : o.out;
  const view::StageReport rep = view::render_stage(o.subject, stage, out, s);
  for (const auto& n : rep.notes) log::info(n);
  tool.summary().set("pictures", rep.pictures);
  tool.set_result_line("hview: " + std::to_string(rep.pictures.size()) + " pictures in " + out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hview", "PNG pictures of meshes, tets, rigs, volumes and of a subject's stages (offscreen VTK)");
  Options o;
  add_options(tool.app(), o);
  return tool.run(argc, argv, [&]() -> int {
    const bool subject_mode = !o.subject.empty();
    if (subject_mode == (!o.scene.empty() || !o.frames.empty()) || (subject_mode && o.stage.empty()))
      throw CLI::ValidationError("hview", "give SCENE files (or --frames), or --subject DIR --stage STAGE");
    if (!subject_mode && o.out.empty() && o.frames.empty()) throw CLI::ValidationError("--out", "required");
    if (!o.frames.empty() && o.pattern.empty()) throw CLI::ValidationError("--out-pattern", "required with --frames");
    if (o.sheet && (o.scene.empty() || !o.frames.empty())) throw CLI::ValidationError("--sheet", "needs PNG files and no --frames");
    bool view_given = false;
    const view::RenderOptions r = render_options(o, view_given);
    rerun_under_xvfb(argc, argv);
    std::string why;
    if (!view::display_available(&why)) {
      log::error(why + "; hview renders with VTK, which needs one: install xvfb (scripts/setup.sh) or run "
                       "under xvfb-run -a");
      return kExitUsage;
    }
    return subject_mode ? run_subject(o, r, view_given, tool) : run_files(o, r, tool);
  });
}
