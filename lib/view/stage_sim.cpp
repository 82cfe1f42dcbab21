// hview's sim stage: the frames of hsim and hskin with the bones posed by the rig, a strip of
// frames across the animation (the paper's Fig. 1) and FEM beside skinning (its Fig. 17).
#include <algorithm>
#include <filesystem>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/io/csv.h"
#include "hand/io/mesh_io.h"
#include "hand/rig/anim.h"
#include "hand/subject/subject.h"
#include "hand/view/colours.h"
#include "hand/view/frames.h"
#include "hand/view/render.h"
#include "hand/view/scene.h"
#include "stage_context.h"

namespace fs = std::filesystem;

namespace hand::view::detail {
namespace {

// An animation's frame meshes from one tool, and how to pose the bones in them.
struct Sequence {
  std::string tool;                  ///< "FEM (hsim)" or "skinning (hskin)"
  std::string name;                  ///< sim-NAME or skinning-NAME
  std::vector<std::string> frames;   ///< the frame meshes in frame order
  std::vector<long> numbers;         ///< each one's frame: its row of the animation
};

// The frames' meshes in frame order with their frame numbers: those frames.csv lists (its
// `frame` and `name` columns: NAME.obj is fNNNN, or the pose of a poses CSV such as p02), else
// every fNNNN.obj of the folder, numbered by its name.
Sequence frame_files(const std::string& tool, const std::string& name, const Path& folder) {
  Sequence s{tool, name, {}, {}};
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return s;
  const Path listed = folder / "frames.csv";
  if (fs::exists(listed, ec)) {
    const io::CsvTable t = io::read_csv(listed.string());
    const auto col = [&](const char* c) { return std::find(t.header.begin(), t.header.end(), c) - t.header.begin(); };
    const std::size_t f = static_cast<std::size_t>(col("frame")), n = static_cast<std::size_t>(col("name"));
    if (f < t.header.size() && n < t.header.size()) {
      for (const auto& row : t.rows) {
        long frame = 0;
        if (row.size() <= std::max(f, n) || !fs::exists(folder / (row[n] + ".obj"), ec)) continue;
        try {
          frame = std::stol(row[f]);
        } catch (const std::exception&) {
          frame = -1;
        }
        if (frame < 0) throw Error(listed.string(), "frame '" + row[f] + "' is not a frame number (0, 1, ...)");
        s.frames.push_back((folder / (row[n] + ".obj")).string());
        s.numbers.push_back(frame);
      }
      return s;
    }
  }
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string f = e.path().filename().string();
    if (e.is_regular_file() && f.size() > 5 && f[0] == 'f' && e.path().extension() == ".obj") s.frames.push_back(e.path().string());
  }
  std::sort(s.frames.begin(), s.frames.end());
  for (std::size_t i = 0; i < s.frames.size(); ++i) s.numbers.push_back(frame_number(s.frames[i], i));
  return s;
}

// The rig's bones at each frame of anim/NAME.csv (nothing when the rig, the animation or the
// neutral full bones are missing: then frames show the skin alone).
struct Posing {
  std::vector<MeshItem> neutral;
  rig::Animation anim;
  bool ok = false;
};

Posing posing(const Context& c, const std::string& anim) {
  Posing p;
  const Path csv = subject::animation(c.dir, anim);
  const Path bones = subject::bone_meshes(c.dir, subject::kNeutral, subject::Mode::Full);
  if (!c.rig || !fs::exists(csv) || !fs::exists(bones)) return p;
  p.anim = rig::read_animation(csv.string(), c.skeleton);
  p.neutral = read_mesh_folder(bones.string(), c.skeleton);
  p.ok = true;
  return p;
}

void pose_into(const Context& c, const Posing& p, std::size_t frame, Panel& panel) {
  if (!p.ok || frame >= p.anim.frames.size()) return;
  for (auto& m : posed_bones(p.neutral, c.skeleton, *c.rig, p.anim.frames[frame])) panel.meshes.push_back(std::move(m));
}

std::string caption(const Posing& p, const std::string& frame, std::size_t index) {
  std::string s = fs::path(frame).stem().string();
  if (p.ok && index < p.anim.times.size()) s += "  t = " + fixed(p.anim.times[index], 2) + " s";
  return s;
}

// Up to `count` frames evenly spread from the first to the last, as panels of one figure.
void strip(Context& c, const Sequence& s, const Posing& p, const std::string& anim) {
  const std::size_t n = s.frames.size(), k = std::min<std::size_t>(n, std::max(1, c.o.strip_frames));
  Figure fig;
  for (std::size_t i = 0; i < k; ++i) {
    const std::size_t at = k == 1 ? 0 : i * (n - 1) / (k - 1);
    Panel panel;
    const std::size_t number = static_cast<std::size_t>(s.numbers[at]);
    pose_into(c, p, number, panel);
    panel.meshes.push_back(skin_item(io::read_mesh(s.frames[at]), "skin", p.ok ? 0.4 : 1.0));
    panel.caption = caption(p, s.frames[at], number);
    fig.panels.push_back(std::move(panel));
  }
  fig.title = anim + ": " + s.tool + ", " + std::to_string(k) + " of " + std::to_string(n) + " frames";
  write(c, std::move(fig), View::Palm, "sim-" + anim + (s.name.rfind("sim", 0) == 0 ? "" : "-skinning") + "-strip.png");
}

// The last frame both tools wrote: FEM, skinning, and FEM coloured by the distance between them.
void compare(Context& c, const Sequence& fem, const Sequence& lbs, const std::string& anim) {
  std::string frame;
  for (auto it = fem.frames.rbegin(); it != fem.frames.rend() && frame.empty(); ++it) {
    const Path other = Path(lbs.frames.front()).parent_path() / fs::path(*it).filename();
    if (fs::exists(other)) frame = fs::path(*it).filename().string();
  }
  if (frame.empty()) return;
  const TriMesh a = io::read_mesh((Path(fem.frames.front()).parent_path() / frame).string());
  const TriMesh b = io::read_mesh((Path(lbs.frames.front()).parent_path() / frame).string());
  Figure fig;
  fig.panels = {Panel{}, Panel{}};
  fig.panels[0].meshes.push_back(skin_item(a, "FEM", 1.0));
  fig.panels[0].caption = "FEM (hsim)";
  fig.panels[1].meshes.push_back(skin_item(b, "skinning", 1.0));
  fig.panels[1].caption = "linear blend skinning (hskin)";
  if (a.V.rows() == b.V.rows()) {
    MeshItem d = skin_item(a, "distance", 1.0);
    d.scalars = (a.V - b.V).rowwise().norm();
    std::vector<double> sorted(d.scalars.data(), d.scalars.data() + d.scalars.size());
    std::sort(sorted.begin(), sorted.end());
    d.scalar_max = std::max(0.05, sorted.empty() ? 0.0 : sorted[sorted.size() * 99 / 100]);
    d.scalar_title = "mm";
    Panel dist;
    dist.meshes.push_back(std::move(d));
    dist.caption = "FEM to skinning: up to " + fixed(sorted.empty() ? 0.0 : sorted.back(), 2) + " mm";
    fig.panels.push_back(std::move(dist));
  }
  fig.columns = static_cast<int>(fig.panels.size());
  fig.title = anim + ", " + fs::path(frame).stem().string() + ": FEM beside skinning";
  write(c, std::move(fig), View::Palm, "sim-" + anim + "-vs-skinning.png");
}

void frames(Context& c, const Sequence& s, const Posing& p) {
  std::string pattern = (c.out / s.name).string();
  std::string escaped;
  for (char ch : pattern) escaped += ch == '%' ? std::string("%%") : std::string(1, ch);
  Figure base;
  RenderOptions r = render_options(c);
  r.view = c.o.view.value_or(View::Palm);
  const auto written = render_frames(s.frames, base, escaped + "/f%04d.png", r,
                                     [&](std::size_t number, Panel& panel) { pose_into(c, p, number, panel); },
                                     s.numbers);
  c.report.pictures.insert(c.report.pictures.end(), written.begin(), written.end());
}

std::vector<std::string> animations(const Context& c) {
  if (!c.o.anim.empty()) return {c.o.anim};
  std::vector<std::string> names;
  for (const Path& root : {c.dir / "sim", c.dir / "skinning"}) {
    std::error_code ec;
    if (fs::is_directory(root, ec))
      for (const auto& e : fs::directory_iterator(root))
        if (e.is_directory() && !frame_files("", "", e.path()).frames.empty()) names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
  if (names.empty()) throw Error((c.dir / "sim").string(), "no frames in sim/ or skinning/ (run hsim or hskin --subject DIR --anim NAME)");
  return names;
}

}  // namespace

void sim_stage(Context& c) {
  for (const std::string& anim : animations(c)) {
    const Sequence fem = frame_files("FEM (hsim)", "sim-" + anim, subject::sim_dir(c.dir, anim));
    const Sequence lbs = frame_files("skinning (hskin)", "skinning-" + anim, subject::skinning_dir(c.dir, anim));
    if (fem.frames.empty() && lbs.frames.empty())
      throw Error(subject::sim_dir(c.dir, anim).string(), "no frame meshes (fNNNN.obj, or those frames.csv names; run hsim --subject DIR --anim " + anim + ")");
    const Posing p = posing(c, anim);
    for (const Sequence* s : {&fem, &lbs})
      if (!s->frames.empty()) frames(c, *s, p);
    strip(c, fem.frames.empty() ? lbs : fem, p, anim);
    if (!fem.frames.empty() && !lbs.frames.empty()) compare(c, fem, lbs, anim);
  }
}

}  // namespace hand::view::detail
