#include "hand/seg/bone_surfaces.h"

#include <filesystem>
#include <memory>

#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/output.h"
#include "hand/io/volume_io.h"
#include "hand/subject/subject.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace hand::seg {

std::vector<SurfaceJob> subject_surface_jobs(const std::string& subject_dir, const std::string& pose,
                                             bool truth) {
  const fs::path dir(subject_dir);
  if (!fs::is_directory(dir)) throw Error(subject_dir, "no such subject folder");
  std::vector<subject::Mode> modes = {subject::Mode::Cancellous};
  if (pose == subject::kNeutral) modes.push_back(subject::Mode::Full);
  std::vector<SurfaceJob> jobs;
  for (const subject::Mode m : modes) {
    const fs::path in = subject::labels(dir, pose, m);
    if (!fs::exists(in)) {
      log::info("hsurf: no " + in.string() + ", skipped");
      continue;
    }
    SurfaceJob j;
    j.input = in.string();
    j.out_dir = subject::bone_meshes(dir, pose, m).string();
    j.key = subject::mode_name(m);
    if (truth) j.compare = subject::truth_bone_meshes(dir, pose, m).string();
    jobs.push_back(std::move(j));
  }
  // Neither map: the cancellous one is what every pose needs.
  if (jobs.empty()) subject::require(dir, subject::labels(dir, pose, subject::Mode::Cancellous));
  return jobs;
}

namespace {
constexpr std::size_t kMaxUnknownLabels = 64;
}

void load_surface_job(SurfaceJob& job, const rig::Skeleton& skeleton) {
  job.labels = io::read_volume(job.input);
  try {
    check_label_map(job.labels);
    job.ids = present_labels(job.labels, 2);
  } catch (const Error& e) {
    throw Error(job.input, e.what());
  }
  if (job.ids.empty())
    throw Error(job.input, "no bone labels: no voxel holds a label >= 2 (0 is unlabeled, 1 background)");
  std::vector<std::string> unknown;
  for (int id : job.ids) {
    const int b = skeleton.bone_with_label(id);
    if (b >= 0) {
      job.names.push_back(skeleton.bones[b].name);
    } else {
      job.names.push_back("label_" + std::to_string(id));
      unknown.push_back(std::to_string(id));
    }
  }
  // An integer-typed MRI reads as a label map too; it has thousands of "labels".
  if (unknown.size() > kMaxUnknownLabels)
    throw Error(job.input, std::to_string(unknown.size()) + " labels that no bone of skeleton '" +
                               skeleton.name + "' has (" + unknown.front() + ", " + unknown[1] +
                               ", ...): not a bone label map (an integer-typed scan?)");
  if (!unknown.empty()) {
    std::string list;
    for (const auto& u : unknown) list += (list.empty() ? "" : ", ") + ("label_" + u + ".obj");
    log::warn(job.input + ": " + std::to_string(unknown.size()) + " label" +
              (unknown.size() > 1 ? "s" : "") + " not in skeleton '" + skeleton.name +
              "', written as " + list);
  }
}

void compare_surfaces(SurfaceJob& job) {
  job.compared.assign(job.ids.size(), false);
  job.distances.assign(job.ids.size(), {});
  if (job.compare.empty()) return;
  for (std::size_t b = 0; b < job.ids.size(); ++b) {
    if (job.meshes[b].F.rows() == 0) continue;
    const std::string ref = subject::bone_mesh(job.compare, job.names[b]).string();
    if (!fs::exists(ref)) {
      log::warn("no reference mesh " + ref);
      continue;
    }
    job.distances[b] = mesh::surface_distance(job.meshes[b], io::read_mesh(ref));
    job.compared[b] = true;
  }
}

json surface_figures(const SurfaceJob& job, std::size_t b) {
  const LabelSurfaceSummary& s = job.sums[b];
  json e = {{"bone", job.names[b]},      {"label", s.label},
            {"status", status_name(s.status)},
            {"voxels", s.voxels},        {"label_volume_mm3", s.label_volume_mm3},
            {"vertices", s.vertices},    {"triangles", s.faces},
            {"components", s.components}, {"dropped_components", s.dropped_components},
            {"closed", s.closed},        {"manifold", s.manifold},
            {"oriented", s.oriented},    {"self_intersections", s.self_intersections},
            {"area_mm2", s.area_mm2},    {"volume_mm3", s.volume_mm3},
            {"seconds", s.seconds}};
  if (!s.message.empty()) e["message"] = s.message;
  if (b < job.compared.size() && job.compared[b]) {
    const mesh::SurfaceDistance& d = job.distances[b];
    e["distance_mean_mm"] = d.mean;
    e["distance_rms_mm"] = d.rms;
    e["hausdorff_mm"] = d.hausdorff;
  }
  return e;
}

void write_surface_jobs(const std::vector<SurfaceJob>& jobs) {
  std::vector<std::unique_ptr<io::StagedFolder>> staged;
  for (const SurfaceJob& j : jobs) {
    staged.push_back(std::make_unique<io::StagedFolder>(j.out_dir, io::StagedFolder::Mode::Merge));
    for (std::size_t b = 0; b < j.ids.size(); ++b) {
      if (j.meshes[b].F.rows() == 0) {
        log::warn("hsurf: " + j.key + "/" + j.names[b] + ": no mesh to write");
        continue;
      }
      io::write_mesh(subject::bone_mesh(staged.back()->temp(), j.names[b]).string(), j.meshes[b]);
    }
  }
  for (auto& s : staged) s->move_into_place();
  for (auto& s : staged) s->commit();
}

}  // namespace hand::seg
