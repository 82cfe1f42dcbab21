#include "hand/subject/subject.h"

#include <cctype>
#include <cstdio>
#include <regex>
#include <set>

#include "hand/core/error.h"

namespace fs = std::filesystem;

namespace hand::subject {

const char* mode_name(Mode mode) { return mode == Mode::Full ? "full" : "cancellous"; }

bool is_pose(const std::string& name) {
  return name.size() == 3 && name[0] == 'p' && std::isdigit(static_cast<unsigned char>(name[1])) &&
         std::isdigit(static_cast<unsigned char>(name[2]));
}

std::string pose_name(int index) {
  if (index < 0 || index > 99) throw Error("pose " + std::to_string(index), "outside [0, 99]");
  char buf[8];
  std::snprintf(buf, sizeof buf, "p%02d", index);
  return buf;
}

namespace {
std::string label_file(const std::string& pose, Mode mode) {
  return pose + "-" + mode_name(mode) + ".nii.gz";
}
}  // namespace

Path skeleton(const Path& dir) { return dir / "skeleton.json"; }
Path mri(const Path& dir, const std::string& pose) { return dir / "mri" / (pose + ".nii.gz"); }
Path mri_picture(const Path& dir, const std::string& pose) { return dir / "mri" / (pose + ".png"); }
Path seeds(const Path& dir, const std::string& pose) { return dir / "seeds" / (pose + ".nii.gz"); }
Path skin(const Path& dir) { return dir / "skin" / "neutral.obj"; }
Path labelled_skin(const Path& dir) { return dir / "skin" / "neutral.ply"; }

Path seg_dir(const Path& dir) { return dir / "seg"; }
Path labels(const Path& dir, const std::string& pose, Mode mode) {
  return seg_dir(dir) / label_file(pose, mode);
}
Path bones_dir(const Path& dir) { return dir / "bones"; }
Path bone_meshes(const Path& dir, const std::string& pose, Mode mode) {
  return bones_dir(dir) / pose / mode_name(mode);
}
Path bone_mesh(const Path& folder, const std::string& bone) { return folder / (bone + ".obj"); }
Path reg_dir(const Path& dir) { return dir / "reg"; }
Path transforms(const Path& dir) { return reg_dir(dir) / "transforms.json"; }
Path registered_meshes(const Path& dir, const std::string& pose) { return reg_dir(dir) / pose; }
Path rig_dir(const Path& dir) { return dir / "rig"; }
Path rig(const Path& dir) { return rig_dir(dir) / "rig.json"; }
Path rig_report(const Path& dir) { return rig_dir(dir) / "report.csv"; }
Path rig_angles(const Path& dir) { return rig_dir(dir) / "angles.csv"; }
Path tet_dir(const Path& dir) { return dir / "tet"; }
Path tet_mesh(const Path& dir) { return tet_dir(dir) / "hand.vtu"; }
Path tet_constraints(const Path& dir) { return tet_dir(dir) / "constraints.json"; }
Path tet_summary(const Path& dir) { return tet_dir(dir) / "summary.json"; }
Path tet_outer(const Path& dir) { return tet_dir(dir) / "outer.obj"; }
Path tet_inner(const Path& dir) { return tet_dir(dir) / "inner.obj"; }
Path tet_creases(const Path& dir) { return tet_dir(dir) / "creases.ply"; }
Path animation(const Path& dir, const std::string& name) { return dir / "anim" / (name + ".csv"); }
Path sim_dir(const Path& dir, const std::string& anim) { return dir / "sim" / anim; }
Path skinning_dir(const Path& dir, const std::string& anim) { return dir / "skinning" / anim; }
Path pictures_dir(const Path& dir) { return dir / "pictures"; }

Path truth_dir(const Path& dir) { return dir / "truth"; }
Path truth_labels(const Path& dir, const std::string& pose, Mode mode) {
  return seg_dir(truth_dir(dir)) / label_file(pose, mode);
}
Path truth_bone_meshes(const Path& dir, const std::string& pose, Mode mode) {
  return bone_meshes(truth_dir(dir), pose, mode);
}
Path truth_tissue(const Path& dir, const std::string& pose) {
  return truth_dir(dir) / "tissue" / (pose + ".nii.gz");
}
Path truth_skin(const Path& dir, const std::string& pose) {
  return truth_dir(dir) / "skin" / (pose + ".obj");
}
Path truth_transforms(const Path& dir) { return truth_dir(dir) / "transforms.json"; }
Path truth_rig(const Path& dir) { return truth_dir(dir) / "rig.json"; }
Path truth_angles(const Path& dir) { return truth_dir(dir) / "angles.csv"; }
Path truth_phantom(const Path& dir) { return truth_dir(dir) / "phantom.json"; }

std::vector<std::string> find_poses(const Path& dir, PoseData what) {
  // The folder to list and, per candidate pose, what must be there.
  Path folder;
  Path (*item)(const Path&, const std::string&) = nullptr;
  switch (what) {
    case PoseData::Mri:
      folder = dir / "mri";
      item = mri;
      break;
    case PoseData::Seeds:
      folder = dir / "seeds";
      item = seeds;
      break;
    case PoseData::Labels:
      folder = seg_dir(dir);
      item = [](const Path& d, const std::string& p) { return labels(d, p, Mode::Cancellous); };
      break;
    case PoseData::BoneMeshes:
      folder = bones_dir(dir);
      item = [](const Path& d, const std::string& p) { return bone_meshes(d, p, Mode::Cancellous); };
      break;
    case PoseData::Registered:
      folder = reg_dir(dir);
      item = registered_meshes;
      break;
  }
  const bool folders = what == PoseData::BoneMeshes || what == PoseData::Registered;
  std::set<std::string> poses;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string pose = it->path().filename().string().substr(0, 3);
    if (!is_pose(pose) || poses.count(pose)) continue;
    const Path p = item(dir, pose);
    if (folders ? fs::is_directory(p, ec) : fs::is_regular_file(p, ec)) poses.insert(pose);
  }
  return {poses.begin(), poses.end()};
}

namespace {

// The one table of who makes what in the subject folder (DESIGN.md). A pattern matches the
// path relative to the subject folder, and everything below it; {pose} is a pose name and
// {name} one path component. In the text, DIR is the subject folder and {pose} and {name}
// what the pattern matched.
struct Maker {
  const char* pattern;
  const char* text;
};
const Maker kMakers[] = {
    {"skeleton.json", "run hphantom DIR, or copy share/skeleton.json there"},
    {"mri/{pose}.nii.gz", "the MRI scan of pose {pose}; hphantom DIR makes a synthetic subject"},
    {"mri/{pose}.png", "run hphantom DIR (the mid slices of pose {pose})"},
    {"seeds/{pose}.nii.gz",
     "the seed strokes of pose {pose} (ITK-SNAP); hphantom DIR makes a synthetic subject"},
    {"skin/neutral.obj", "the optical scan of the neutral hand; hphantom DIR makes a synthetic subject"},
    {"skin/neutral.ply", "the crease-labelled neutral skin; run hphantom DIR"},
    {"seg/{pose}-cancellous.nii.gz", "run hseg --subject DIR --pose {pose}"},
    {"seg/{pose}-full.nii.gz", "run hseg --subject DIR --pose {pose} --mode full"},
    {"bones/{pose}/cancellous", "run hsurf --subject DIR --pose {pose}"},
    {"bones/{pose}/full",
     "run hseg --subject DIR --pose {pose} --mode full, then hsurf --subject DIR --pose {pose}"},
    {"seg", "run hseg --subject DIR --pose pNN for each pose"},
    {"bones", "run hsurf --subject DIR --pose pNN for each pose"},
    {"reg", "run hreg --subject DIR"},
    {"rig", "run hrig fit --subject DIR"},
    {"anim/opposition.csv", "run hrig ik --subject DIR --opposition"},
    {"anim/sweep-{name}.csv", "run hrig sweep --subject DIR --joint {name}"},
    {"anim/{name}.csv", "run hrig ik or hrig retarget --subject DIR"},
    {"tet", "run htet --subject DIR"},
    {"sim/{name}", "run hsim --subject DIR on anim/{name}.csv"},
    {"skinning/{name}", "run hskin --subject DIR on anim/{name}.csv"},
    {"pictures", "run hview --subject DIR"},
    {"truth", "the ground truth of a synthetic subject: run hphantom DIR"},
};

// A pattern as a regex: {pose} and {name} capture, the rest is literal, anything below matches.
std::regex pattern_regex(const std::string& pattern) {
  std::string re = "^";
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    if (pattern.compare(i, 6, "{pose}") == 0) {
      re += "(p[0-9][0-9])";
      i += 5;
    } else if (pattern.compare(i, 6, "{name}") == 0) {
      re += "([^/]+)";
      i += 5;
    } else {
      if (std::string(".[]()*+?^$|\\{}").find(pattern[i]) != std::string::npos) re += '\\';
      re += pattern[i];
    }
  }
  return std::regex(re + "(/.*)?$");
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (std::size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
}

}  // namespace

std::string maker(const Path& dir, const Path& path) {
  const std::string rel = path.lexically_normal().lexically_relative(dir.lexically_normal()).generic_string();
  if (rel.empty() || rel.rfind("..", 0) == 0) return "";
  for (const Maker& m : kMakers) {
    const std::string pattern = m.pattern;
    std::smatch match;
    if (!std::regex_match(rel, match, pattern_regex(pattern))) continue;
    std::string text = m.text;
    const char* holder = pattern.find("{pose}") != std::string::npos ? "{pose}" : "{name}";
    if (match.size() > 2) replace_all(text, holder, match[1].str());
    replace_all(text, "DIR", dir.string());
    return text;
  }
  return "";
}

void require(const Path& dir, const Path& path) {
  std::error_code ec;
  if (fs::exists(path, ec)) return;
  const std::string m = maker(dir, path);
  throw Error(path.string(), m.empty() ? "missing" : "missing (" + m + ")");
}

}  // namespace hand::subject
