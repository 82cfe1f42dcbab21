// hview's subject mode: the figures of each stage, from the subject folder's standard paths.
#include "hand/view/stages.h"

#include <algorithm>
#include <filesystem>
#include <memory>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/tet_io.h"
#include "hand/io/volume_io.h"
#include "hand/rig/anim.h"
#include "hand/subject/subject.h"
#include "hand/view/frames.h"
#include "hand/view/render.h"
#include "hand/view/scene.h"
#include "stage_context.h"

namespace fs = std::filesystem;

namespace hand::view {

bool parse_stage(const std::string& name, Stage& stage) {
  static const std::pair<const char*, Stage> names[] = {{"seg", Stage::Seg},     {"bones", Stage::Bones},
                                                        {"reg", Stage::Reg},     {"rig", Stage::Rig},
                                                        {"tet", Stage::Tet},     {"sim", Stage::Sim},
                                                        {"sheet", Stage::Sheet}, {"all", Stage::All}};
  for (const auto& [n, s] : names)
    if (name == n) {
      stage = s;
      return true;
    }
  return false;
}

namespace detail {

RenderOptions render_options(const Context& c) {
  RenderOptions r = c.o.render;
  if (c.rig) r.frame = hand_frame(*c.rig);
  return r;
}

namespace {
// Each panel's view: the user's (--camera PRESET), else the panel's own, else `fallback`.
void set_views(const Context& c, Figure& fig, View fallback) {
  for (auto& p : fig.panels) p.view = c.o.view ? *c.o.view : p.view.value_or(fallback);
}

}  // namespace

void write(Context& c, Figure fig, View fallback, const std::string& name) {
  Timer t;
  set_views(c, fig, fallback);
  const std::string path = (c.out / name).string();
  render_to_png(fig, render_options(c), path);
  c.report.pictures.push_back(path);
  log::verbose("hview: " + name + " rendered in " + fixed(t.seconds(), 2) + " s");
}

// --pose, else every pose that has `what`; a missing stage folder names its maker.
std::vector<std::string> poses(const Context& c, subject::PoseData what, const Path& stage_dir) {
  if (!c.o.pose.empty()) {
    if (!subject::is_pose(c.o.pose)) throw Error(c.o.pose, "not a pose name (pNN)");
    return {c.o.pose};
  }
  subject::require(c.dir, stage_dir);
  std::vector<std::string> p = subject::find_poses(c.dir, what);
  if (p.empty()) throw Error(stage_dir.string(), "holds no pose");
  return p;
}

Panel bones_panel(const Context& c, const Path& folder, const std::string& caption) {
  subject::require(c.dir, folder);
  Panel p;
  p.meshes = read_mesh_folder(folder.string(), c.skeleton);
  p.caption = caption;
  return p;
}

}  // namespace detail

namespace {

using namespace detail;

// Every pose of a per-pose stage in one grid, or the one pose given.
void poses_figure(Context& c, subject::PoseData what, const Path& stage_dir, const std::string& name,
                  const std::string& title, const std::function<Path(const std::string&)>& folder) {
  Figure fig;
  const std::vector<std::string> list = poses(c, what, stage_dir);
  for (const auto& pose : list) fig.panels.push_back(bones_panel(c, folder(pose), pose));
  fig.title = title;
  write(c, std::move(fig), View::Side, c.o.pose.empty() ? name + "-poses.png" : name + "-" + c.o.pose + ".png");
}

void seg_stage(Context& c) {
  for (const auto& pose : poses(c, subject::PoseData::Labels, subject::seg_dir(c.dir))) {
    const Path full = subject::labels(c.dir, pose, subject::Mode::Full);
    const Path labels = fs::exists(full) ? full : subject::labels(c.dir, pose, subject::Mode::Cancellous);
    subject::require(c.dir, subject::mri(c.dir, pose));
    subject::require(c.dir, labels);
    auto mri = std::make_shared<const Volume>(io::read_volume(subject::mri(c.dir, pose).string()));
    auto lab = std::make_shared<const Volume>(io::read_volume(labels.string()));
    Figure fig;
    Panel p;
    p.image = slices_item(mri, lab, c.skeleton, labels.string());
    fig.panels.push_back(std::move(p));
    fig.legend = label_legend(*lab, c.skeleton);
    fig.title = pose + ": " + labels.filename().string() + " over " + subject::mri(c.dir, pose).filename().string();
    write(c, std::move(fig), View::Back, "seg-" + pose + ".png");
  }
}

void bones_stage(Context& c) {
  const Path full = subject::bone_meshes(c.dir, subject::kNeutral, subject::Mode::Full);
  if (c.o.pose.empty() && fs::exists(full)) {
    Figure fig;
    fig.panels = {bones_panel(c, full, "palm"), bones_panel(c, full, "back")};
    fig.panels[0].view = View::Palm;
    fig.panels[1].view = View::Back;
    fig.title = "Full bones of the neutral pose (hsurf)";
    write(c, std::move(fig), View::Back, "bones-p00-full.png");
  }
  poses_figure(c, subject::PoseData::BoneMeshes, subject::bones_dir(c.dir), "bones",
               "Cancellous bones in every pose (hsurf)", [&](const std::string& pose) {
                 return subject::bone_meshes(c.dir, pose, subject::Mode::Cancellous);
               });
}

void reg_stage(Context& c) {
  poses_figure(c, subject::PoseData::Registered, subject::reg_dir(c.dir), "reg",
               "Registered full bones in every pose (hreg)",
               [&](const std::string& pose) { return subject::registered_meshes(c.dir, pose); });
}

void require_rig(const Context& c) {
  if (!c.rig) subject::require(c.dir, subject::rig(c.dir));
}

void rig_stage(Context& c) {
  require_rig(c);
  Panel p = bones_panel(c, subject::bone_meshes(c.dir, subject::kNeutral, subject::Mode::Full), "back");
  for (auto& m : p.meshes) m.opacity = 0.45;
  p.arrows = rig_arrows(*c.rig);
  Figure fig;
  fig.panels = {p, p};
  fig.panels[0].view = View::Back;
  fig.panels[1].view = View::Side;
  fig.panels[1].caption = "side";
  fig.legend = rig_legend();
  fig.title = "Joint axes and centres of the fitted rig (hrig fit)";
  write(c, std::move(fig), View::Back, "rig.png");
}

// The faces of a mesh whose centroid lies on the kept side of a tet cut.
TriMesh clip(const TriMesh& m, const TetItem& cut) {
  TriMesh out;
  out.V = m.V;
  std::vector<int> keep;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d c = (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))).transpose() / 3.0;
    if (cut.cut_normal.dot(c - cut.cut_point) < 0) keep.push_back(static_cast<int>(f));
  }
  out.F.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) out.F.row(static_cast<Eigen::Index>(i)) = m.F.row(keep[i]);
  return out;
}

// The palmar half of the tets, cut through the bones' middle (the MP III centre), seen from the
// back and a little from the ulnar side.
void tet_cut(Context& c, TetMesh mesh) {
  Panel cut;
  cut.tets.push_back(cut_tets(std::move(mesh), c.rig.get(), render_options(c).frame.dorsal));
  cut.tets.back().hide_cavities = true;
  const Path bones = subject::bone_meshes(c.dir, subject::kNeutral, subject::Mode::Full);
  if (fs::exists(bones))
    for (auto& m : read_mesh_folder(bones.string(), c.skeleton)) {
      m.mesh = clip(m.mesh, cut.tets.front());
      m.legend = false;
      if (m.mesh.F.rows() > 0) cut.meshes.push_back(std::move(m));
    }
  Figure fig;
  fig.title = "Palmar half of the tets, cut through the bones: materials, bones, joint gaps (htet)";
  fig.panels = {std::move(cut)};
  const RenderOptions r = render_options(c);
  if (!c.o.view && !r.camera) {
    const Eigen::Vector4i cell = panel_cells(fig, r).front();
    const Eigen::Vector3d eye = r.frame.dorsal + 0.35 * r.frame.ulnar - 0.25 * r.frame.distal;
    fig.panels[0].camera = fit_camera_along(eye, r.frame, figure_points(fig),
                                            static_cast<double>(cell[2] - cell[0]) / (cell[3] - cell[1]), r.view_angle_deg, 0.03);
  }
  write(c, std::move(fig), View::Back, "tet.png");
}

void tet_stage(Context& c) {
  subject::require(c.dir, subject::tet_mesh(c.dir));
  TetMesh mesh = io::read_tet_mesh(subject::tet_mesh(c.dir).string());
  Figure fig;
  fig.panels.resize(2);
  for (int i = 0; i < 2; ++i) {
    fig.panels[i].tets.push_back(TetItem{mesh});
    fig.panels[i].tets.back().edges = false;
    fig.panels[i].view = i == 0 ? View::Palm : View::Back;
    fig.panels[i].caption = i == 0 ? "palm" : "back";
  }
  fig.title = "Tet materials on the skin: creases, palmar and dorsal tissue (htet)";
  write(c, std::move(fig), View::Palm, "tet-surface.png");
  tet_cut(c, std::move(mesh));
}

// The stage's pictures that exist in `out`, in the order of the stages, for the contact sheet:
// of the per-pose segmentation pictures the first two (p00's full bones and the next pose).
std::vector<std::string> sheet_pictures(const Path& out) {
  std::vector<std::string> all;
  std::error_code ec;
  if (fs::is_directory(out, ec))
    for (const auto& e : fs::directory_iterator(out))
      if (e.is_regular_file() && e.path().extension() == ".png" && e.path().filename() != "contact-sheet.png" &&
          e.path().filename().string()[0] != '.')
        all.push_back(e.path().string());
  std::vector<std::string> ordered;
  for (const char* prefix : {"seg-", "bones-", "reg-", "rig", "tet", "sim-"}) {
    std::vector<std::string> part;
    for (const auto& p : all)
      if (fs::path(p).filename().string().rfind(prefix, 0) == 0) part.push_back(p);
    std::sort(part.begin(), part.end());
    if (std::string(prefix) == "seg-" && part.size() > 2) part.resize(2);
    ordered.insert(ordered.end(), part.begin(), part.end());
  }
  return ordered;
}

void sheet_stage(Context& c) {
  const std::vector<std::string> pictures = sheet_pictures(c.out);
  if (pictures.empty()) throw Error(c.out.string(), "no pictures for a contact sheet (run hview --subject DIR --stage all)");
  Figure fig = sheet_figure(pictures);
  fig.title = "mrihand: " + fs::absolute(c.dir).lexically_normal().filename().string();
  RenderOptions r = render_options(c);
  r.legend = false;
  r.width *= 2, r.height *= 2;  // tiles of about half the pictures' size
  const std::string path = (c.out / "contact-sheet.png").string();
  render_to_png(fig, r, path);
  c.report.pictures.push_back(path);
}

void run(Context& c, Stage s) {
  switch (s) {
    case Stage::Seg: return seg_stage(c);
    case Stage::Bones: return bones_stage(c);
    case Stage::Reg: return reg_stage(c);
    case Stage::Rig: return rig_stage(c);
    case Stage::Tet: return tet_stage(c);
    case Stage::Sim: return sim_stage(c);
    case Stage::Sheet: return sheet_stage(c);
    case Stage::All: break;
  }
}

// Stage::All: each stage whose first input exists.
void all_stages(Context& c) {
  const std::pair<Stage, Path> first[] = {{Stage::Seg, subject::seg_dir(c.dir)},
                                          {Stage::Bones, subject::bones_dir(c.dir)},
                                          {Stage::Reg, subject::reg_dir(c.dir)},
                                          {Stage::Rig, subject::rig(c.dir)},
                                          {Stage::Tet, subject::tet_mesh(c.dir)},
                                          {Stage::Sim, c.dir / "sim"}};
  static const char* names[] = {"seg", "bones", "reg", "rig", "tet", "sim"};
  for (std::size_t i = 0; i < std::size(first); ++i) {
    const bool sim_or_skin = first[i].first == Stage::Sim && fs::exists(c.dir / "skinning");
    if (fs::exists(first[i].second) || sim_or_skin) run(c, first[i].first);
    else c.report.notes.push_back(std::string("hview: no ") + names[i] + " pictures: " + first[i].second.string() + " is missing");
  }
  sheet_stage(c);
}

}  // namespace

StageReport render_stage(const std::string& subject, Stage stage, const std::string& out_dir,
                         const StageOptions& options) {
  StageReport report;
  detail::Context c{subject, out_dir, options, {}, nullptr, report};
  std::error_code ec;
  if (!fs::is_directory(c.dir, ec)) throw Error(subject, "no such subject folder");
  const detail::Path sk = subject::skeleton(c.dir);
  c.skeleton = fs::exists(sk) ? rig::load_skeleton(sk.string()) : rig::default_skeleton();
  if (fs::exists(subject::rig(c.dir))) c.rig = std::make_unique<rig::Rig>(rig::load_rig(subject::rig(c.dir).string(), c.skeleton));
  if (stage == Stage::All) all_stages(c);
  else run(c, stage);
  return report;
}

}  // namespace hand::view
