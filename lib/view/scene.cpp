#include "hand/view/scene.h"

#include <algorithm>
#include <filesystem>

#include "hand/core/error.h"
#include "hand/io/json.h"
#include "hand/io/output.h"
#include "hand/io/tet_io.h"
#include "hand/io/volume_io.h"
#include "hand/view/colours.h"

namespace fs = std::filesystem;

namespace hand::view {

MeshItem bone_item(TriMesh mesh, const std::string& name) {
  MeshItem m;
  m.mesh = std::move(mesh);
  m.name = name;
  m.style = Style::Bone;
  m.colour = bone_colour(name);
  return m;
}

MeshItem skin_item(TriMesh mesh, const std::string& name, double opacity) {
  MeshItem m;
  m.mesh = std::move(mesh);
  m.name = name;
  m.style = Style::Skin;
  m.colour = skin_colour();
  m.opacity = opacity;
  m.legend = false;
  return m;
}

MeshItem read_mesh_item(const std::string& path, const rig::Skeleton& skeleton) {
  const std::string stem = fs::path(path).stem().string();
  TriMesh mesh = io::read_mesh(path);
  if (skeleton.bone_index(stem) >= 0) return bone_item(std::move(mesh), stem);
  return skin_item(std::move(mesh), stem, 1.0);
}

std::vector<MeshItem> read_mesh_folder(const std::string& folder, const rig::Skeleton& skeleton) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) throw Error(folder, "no such folder");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.is_regular_file() && io::is_mesh_path(e.path().string()) && e.path().filename().string()[0] != '.')
      files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(folder, "holds no mesh (.obj .ply .off .stl)");
  std::vector<MeshItem> items;
  for (const auto& f : files) items.push_back(read_mesh_item(f, skeleton));
  return items;
}

std::vector<Arrow> rig_arrows(const rig::Rig& rig, double length_mm) {
  std::vector<Arrow> out;
  const Eigen::Vector3d colour[2] = {{0.85, 0.1, 0.08}, {0.1, 0.25, 0.9}};
  for (const auto& j : rig.joints) {
    if (j.dofs == 0) continue;
    for (int d = 0; d < j.dofs; ++d) {
      const Eigen::Vector3d a = (d == 0 ? j.axis_a : j.axis_b).normalized();
      out.push_back({j.center - 0.5 * length_mm * a, j.center + 0.5 * length_mm * a, colour[d], length_mm / 26});
    }
    out.push_back({j.center, j.center, Eigen::Vector3d(0.1, 0.1, 0.1), length_mm / 13});
  }
  return out;
}

std::vector<LegendEntry> rig_legend() {
  return {{"axis 1 (flexion)", {0.85, 0.1, 0.08}}, {"axis 2 (abduction)", {0.1, 0.25, 0.9}},
          {"joint centre", {0.1, 0.1, 0.1}}};
}

std::vector<MeshItem> posed_bones(const std::vector<MeshItem>& neutral, const rig::Skeleton& skeleton,
                                  const rig::Rig& rig, const rig::Angles& angles) {
  const std::vector<rig::Rigid> pose = rig::neutral_kinematics(skeleton, rig, angles);
  std::vector<MeshItem> out = neutral;
  for (auto& m : out) {
    const int b = skeleton.bone_index(m.name);
    if (b < 0) continue;
    const Eigen::Matrix3d R = pose[b].linear();
    m.mesh.V = (m.mesh.V * R.transpose()).rowwise() + pose[b].translation().transpose();
  }
  return out;
}

TetItem cut_tets(TetMesh mesh, const rig::Rig* rig, const Eigen::Vector3d& normal) {
  TetItem t;
  Eigen::AlignedBox3d box;
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) box.extend(mesh.V.row(i).transpose());
  t.cut_point = box.isEmpty() ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(box.center());
  const int mp3 = rig ? rig->joint_index("mp3") : -1;
  if (mp3 >= 0 && rig->joints[mp3].dofs > 0) t.cut_point = rig->joints[mp3].center;
  t.mesh = std::move(mesh);
  t.cut = true;
  t.cut_normal = normal.normalized();
  return t;
}

namespace {

// What figure_from_files collects before it makes the panels.
struct FileScene {
  Panel panel;
  std::vector<std::shared_ptr<const Volume>> volumes;
  std::vector<std::string> volume_paths;
  std::unique_ptr<rig::Rig> rig;
};

void add_json(FileScene& s, const std::string& path) {
  const nlohmann::json j = io::read_json(path);
  if (!j.is_object() || j.value("format", "") != "mrihand-rig")
    throw Error(path, "not a rig.json (\"format\": \"mrihand-rig\"); a camera goes to --camera");
  s.rig = std::make_unique<rig::Rig>(rig::rig_from_json(j, path));
  for (const auto& a : rig_arrows(*s.rig)) s.panel.arrows.push_back(a);
}

void add_file(FileScene& s, const std::string& path, const rig::Skeleton& skeleton) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    for (auto& m : read_mesh_folder(path, skeleton)) s.panel.meshes.push_back(std::move(m));
  } else if (io::is_mesh_path(path)) {
    s.panel.meshes.push_back(read_mesh_item(path, skeleton));
  } else if (io::is_tet_path(path)) {
    TetItem t;
    t.mesh = io::read_tet_mesh(path);
    s.panel.tets.push_back(std::move(t));
  } else if (io::extension(path) == ".json") {
    add_json(s, path);
  } else if (io::is_volume_path(path)) {
    s.volumes.push_back(std::make_shared<const Volume>(io::read_volume(path)));
    s.volume_paths.push_back(path);
  } else {
    if (!fs::exists(path, ec)) throw Error(path, "no such file");
    throw Error(path, "not a mesh, tet mesh, rig.json, volume or folder of meshes");
  }
}

// The scan is the first intensity volume, the labels the first integer-typed one (else the
// second volume given).
void add_slices(Figure& fig, const FileScene& s, const rig::Skeleton& skeleton) {
  int scan = -1, labels = -1;
  for (int i = 0; i < static_cast<int>(s.volumes.size()); ++i) {
    if (s.volumes[i]->kind == VoxelKind::Label && labels < 0) labels = i;
    else if (scan < 0) scan = i;
  }
  if (labels < 0 && s.volumes.size() > 1) labels = 1;
  Panel p;
  p.image = slices_item(scan >= 0 ? s.volumes[scan] : nullptr, labels >= 0 ? s.volumes[labels] : nullptr, skeleton,
                        labels >= 0 ? s.volume_paths[labels] : "");
  fig.panels.push_back(std::move(p));
  if (labels >= 0)
    for (const auto& e : label_legend(*s.volumes[labels], skeleton)) fig.legend.push_back(e);
}

}  // namespace

Figure figure_from_files(const std::vector<std::string>& paths, const rig::Skeleton& skeleton, bool cut,
                         HandFrame* frame) {
  FileScene s;
  for (const auto& p : paths) add_file(s, p, skeleton);
  if (s.rig && frame) *frame = hand_frame(*s.rig);
  const bool bones = std::any_of(s.panel.meshes.begin(), s.panel.meshes.end(),
                                 [](const MeshItem& m) { return m.style == Style::Bone; });
  const bool inside = bones || !s.panel.tets.empty();
  for (auto& m : s.panel.meshes)
    if (m.style == Style::Skin && inside) m.opacity = 0.35;
  if (cut)
    for (auto& t : s.panel.tets) {
      t = cut_tets(std::move(t.mesh), s.rig.get(), (frame ? *frame : HandFrame{}).dorsal);
      t.hide_cavities = bones;  // the bones given show in the cavities
    }
  Figure fig;
  if (!s.panel.meshes.empty() || !s.panel.tets.empty() || !s.panel.arrows.empty()) fig.panels.push_back(std::move(s.panel));
  if (s.rig) fig.legend = rig_legend();
  if (!s.volumes.empty()) add_slices(fig, s, skeleton);
  if (fig.panels.empty()) throw Error("nothing to show");
  return fig;
}

}  // namespace hand::view
