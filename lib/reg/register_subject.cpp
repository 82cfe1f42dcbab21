#include "hand/reg/register_subject.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <filesystem>
#include <iterator>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/output.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/smooth.h"
#include "hand/subject/subject.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace hand::reg {

bool registration_failed(const RegisterSummary& s, double max_rms_mm) {
  return s.icp.status == IcpStatus::TooFewPairs || s.icp.rms_mm > max_rms_mm;
}

json registration_figures(const RegisterSummary& s, bool failed) {
  return {{"rms_mm", s.icp.rms_mm},          {"inlier_fraction", s.icp.inlier_fraction},
          {"iterations", s.icp.iterations},  {"status", status_name(s.icp.status)},
          {"hypothesis", s.hypothesis},      {"failed", failed}};
}

json registration_figures(const BoneRegistration& r, bool failed) {
  json j = registration_figures(r.summary, failed);
  if (r.image_tried) {
    const ImageRefineSummary& m = r.image;
    j["image"] = {{"accepted", m.accepted},         {"residual_initial", m.residual_initial},
                  {"residual_final", m.residual_final}, {"change_deg", m.change_deg},
                  {"change_mm", m.change_mm},       {"iterations", m.iterations},
                  {"samples", m.samples},           {"neighbours", m.neighbours},
                  {"sigma_deg", m.sigma_deg},       {"sigma_mm", m.sigma_mm}};
    if (!m.message.empty()) j["image"]["message"] = m.message;
  }
  return j;
}

namespace {

Eigen::MatrixXd moved(const Eigen::Isometry3d& M, const Eigen::MatrixXd& V) {
  return (V * M.linear().transpose()).rowwise() + M.translation().transpose();
}

// FOLDER/<bone>.obj for every bone; a missing file leaves an empty mesh and is listed.
std::vector<TriMesh> read_bones(const rig::Skeleton& sk, const fs::path& folder,
                                std::vector<std::string>& missing) {
  std::vector<TriMesh> m(sk.bones.size());
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const fs::path f = subject::bone_mesh(folder, sk.bones[b].name);
    if (fs::exists(f))
      m[b] = io::read_mesh(f.string());
    else
      missing.push_back(f.string());
  }
  return m;
}

// The poses to register: every pose but p00 with cancellous meshes, p00's required.
std::vector<std::string> poses_to_register(const fs::path& dir) {
  subject::require(dir, subject::bone_meshes(dir, subject::kNeutral, subject::Mode::Cancellous));
  std::vector<std::string> poses = subject::find_poses(dir, subject::PoseData::BoneMeshes);
  poses.erase(std::remove(poses.begin(), poses.end(), subject::kNeutral), poses.end());
  if (poses.empty())
    throw Error(subject::bones_dir(dir).string(),
                "no pose other than p00 with cancellous meshes (bones/pNN/cancellous/: run hsurf "
                "--subject " + dir.string() + " --pose pNN)");
  return poses;
}

// Whether the neutral scan and its labels are there for the refinement (else a warning).
bool neutral_scans(const fs::path& dir, bool use_image) {
  const fs::path mri = subject::mri(dir, subject::kNeutral);
  const fs::path seg = subject::labels(dir, subject::kNeutral, subject::Mode::Cancellous);
  const bool scans = use_image && fs::exists(mri) && fs::exists(seg);
  if (use_image && !scans)
    log::warn("hreg: no " + (fs::exists(mri) ? seg : mri).string() +
              ": surface ICP only, no image refinement");
  return scans;
}

// The refinement's templates from the neutral scan and its cancellous labels.
std::vector<ImageTemplate> neutral_templates(const fs::path& dir, const rig::Skeleton& sk,
                                             const ImageRefineOptions& options) {
  const fs::path mri_path = subject::mri(dir, subject::kNeutral);
  const fs::path seg_path = subject::labels(dir, subject::kNeutral, subject::Mode::Cancellous);
  Volume mri, seg;
  tbb::parallel_invoke([&] { mri = io::read_volume(mri_path.string()); },
                       [&] { seg = io::read_volume(seg_path.string()); });
  if (!mri.same_grid(seg)) throw Error(seg_path.string(), "not on the grid of " + mri_path.string());
  std::vector<int> ids;
  for (const auto& b : sk.bones) ids.push_back(b.label);
  return image_templates(mri, seg, ids, options);
}

// Surface ICP of every pose in parallel while `build` makes the templates; then each pose
// refined on its scan (a pose without one keeps ICP's result). Returns per pose, per bone.
std::vector<std::vector<BoneRegistration>> register_poses(
    const fs::path& dir, const rig::Skeleton& sk, const std::vector<std::string>& poses,
    const SubjectMeshes& m, bool scans, const SubjectRegisterOptions& o, bool& refined) {
  std::vector<ImageTemplate> templates;
  tbb::task_group building;
  if (scans) building.run([&] { templates = neutral_templates(dir, sk, o.image); });
  std::vector<std::vector<BoneRegistration>> result(poses.size());
  Progress progress("hreg", 2 * poses.size());
  try {
    tbb::parallel_for(std::size_t(0), poses.size(), [&](std::size_t i) {
      result[i] = register_pose(sk, m.neutral, m.posed[i], o.registration);
      progress.advance();
    });
  } catch (...) {
    try {
      building.wait();
    } catch (...) {
    }
    throw;
  }
  building.wait();  // rethrows what building the templates threw
  refined = !templates.empty();
  tbb::parallel_for(std::size_t(0), poses.size(), [&](std::size_t i) {
    if (!templates.empty()) {
      const fs::path f = subject::mri(dir, poses[i]);
      if (!fs::exists(f)) {
        log::warn("hreg: no " + f.string() + ": " + poses[i] + " by surface ICP only");
      } else {
        const Volume scan = io::read_volume(f.string());
        refine_pose(templates, scan, result[i], o.image);
        update_surface_figures(m.neutral, m.posed[i], result[i], o.registration.icp);
      }
    }
    progress.advance();
  });
  return result;
}

// One pose's bones into the summary: transforms, figures, counts and failures.
void collect_pose(const rig::Skeleton& sk, const std::string& pose,
                  const std::vector<BoneRegistration>& bones, double max_rms_mm,
                  SubjectRegisterSummary& s) {
  int tried = 0, accepted = 0;
  std::string why;
  for (const auto& r : bones) {
    tried += r.image_tried;
    accepted += r.image_tried && r.image.accepted;
    if (r.image_tried && why.empty()) why = r.image.message;
  }
  if (tried > 0 && accepted == 0)
    log::warn("hreg: " + pose + ": no bone could be refined on its scan, surface ICP only (" + why +
              "; --verbose for every bone)");
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const std::string& name = sk.bones[b].name;
    const BoneRegistration& r = bones[b];
    if (!r.present) {
      ++s.skipped;
      continue;
    }
    const IcpSummary& icp = r.summary.icp;
    const bool bad = registration_failed(r.summary, max_rms_mm);
    ++s.registered;
    s.max_rms_mm = std::max(s.max_rms_mm, icp.rms_mm);
    if (bad) {
      ++s.failed;
      s.failures.push_back(pose + "/" + name + ": RMS " + fixed(icp.rms_mm, 3) + " mm, inliers " +
                           fixed(100 * icp.inlier_fraction, 1) + "%" +
                           (icp.message.empty() ? "" : " (" + icp.message + ")"));
    }
    if (r.image_tried) {
      ++s.image_refine_tried;
      if (r.image.accepted)
        ++s.image_refined;
      else
        log::verbose("hreg: " + pose + "/" + name + ": image refinement not used: " + r.image.message);
    }
    s.transforms.poses[pose][name] = r.transform;
    s.transforms.figures[pose][name] = registration_figures(r, bad);
    log::verbose("hreg: " + pose + "/" + name + ": RMS " + fixed(icp.rms_mm, 4) + " mm, " +
                 std::to_string(icp.iterations) + " iterations, " + r.summary.hypothesis);
  }
}

// reg/: transforms.json and every pose's full meshes moved, staged and swapped in.
void write_registration(const fs::path& dir, const rig::Skeleton& sk, std::vector<TriMesh> full,
                        const rig::PoseTransforms& T, int smooth) {
  io::StagedFolder out(subject::reg_dir(dir).string());
  for (std::size_t b = 0; b < sk.bones.size(); ++b)
    if (smooth > 0 && full[b].F.rows() > 0) mesh::laplacian_smooth(full[b].V, full[b].F, smooth);
  // The poses' meshes in parallel (one folder each).
  std::vector<const decltype(T.poses)::value_type*> poses;
  for (const auto& entry : T.poses) poses.push_back(&entry);
  for (const auto* entry : poses) fs::create_directories(fs::path(out.temp()) / entry->first);
  tbb::parallel_for(std::size_t(0), poses.size(), [&](std::size_t i) {
    const auto& [pose, bones] = *poses[i];
    for (const auto& [name, motion] : bones) {
      const int b = sk.bone_index(name);
      if (full[b].F.rows() == 0) continue;
      const fs::path f = subject::bone_mesh(fs::path(out.temp()) / pose, name);
      io::write_mesh(f.string(), moved(motion, full[b].V), full[b].F);
    }
  });
  rig::save_transforms(out.file("transforms.json"), T);
  out.commit();
}

}  // namespace

SubjectMeshes read_subject_meshes(const std::string& dir, const rig::Skeleton& sk,
                                  const std::vector<std::string>& poses) {
  std::vector<fs::path> folders = {
      subject::bone_meshes(dir, subject::kNeutral, subject::Mode::Cancellous),
      subject::bone_meshes(dir, subject::kNeutral, subject::Mode::Full)};
  for (const auto& p : poses) folders.push_back(subject::bone_meshes(dir, p, subject::Mode::Cancellous));
  std::vector<std::vector<TriMesh>> meshes(folders.size());
  std::vector<std::vector<std::string>> missing(folders.size());
  tbb::parallel_for(std::size_t(0), folders.size(),
                    [&](std::size_t i) { meshes[i] = read_bones(sk, folders[i], missing[i]); });
  for (const auto& list : missing)
    for (const auto& m : list) log::warn("hreg: no " + m + "; that bone is skipped there");
  SubjectMeshes m;
  m.neutral = std::move(meshes[0]);
  m.full = std::move(meshes[1]);
  m.posed.assign(std::make_move_iterator(meshes.begin() + 2), std::make_move_iterator(meshes.end()));
  return m;
}

SubjectRegisterSummary register_subject(const std::string& subject_dir,
                                        const SubjectRegisterOptions& o) {
  const fs::path dir(subject_dir);
  if (!fs::is_directory(dir)) throw Error(subject_dir, "no such subject folder");
  subject::require(dir, subject::skeleton(dir));
  const rig::Skeleton sk = rig::load_skeleton(subject::skeleton(dir).string());
  SubjectRegisterSummary s;
  s.poses = poses_to_register(dir);

  Timer tread;
  const bool scans = neutral_scans(dir, o.use_image);
  SubjectMeshes meshes = read_subject_meshes(subject_dir, sk, s.poses);
  s.read_seconds = tread.seconds();

  Timer treg;
  const auto result = register_poses(dir, sk, s.poses, meshes, scans, o, s.image_refinement);
  s.register_seconds = treg.seconds();

  for (std::size_t b = 0; b < sk.bones.size(); ++b)
    if (meshes.full[b].F.rows() > 0) s.transforms.poses[subject::kNeutral][sk.bones[b].name] = rig::Rigid::Identity();
  for (std::size_t i = 0; i < s.poses.size(); ++i) collect_pose(sk, s.poses[i], result[i], o.max_rms_mm, s);
  if (s.failed && !o.allow_failures) return s;

  Timer tw;
  try {
    write_registration(dir, sk, std::move(meshes.full), s.transforms, o.smooth);
  } catch (const fs::filesystem_error& e) {
    throw Error(subject::reg_dir(dir).string(), std::string("cannot write: ") + e.what());
  }
  s.written = true;
  s.write_seconds = tw.seconds();
  return s;
}

}  // namespace hand::reg
