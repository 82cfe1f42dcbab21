#include "hand/phantom/phantom.h"

#include <tbb/parallel_for.h>
#include <tbb/task_group.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "anatomy.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/csv.h"
#include "hand/io/image.h"
#include "hand/io/json.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/rig/rig.h"
#include "hand/subject/subject.h"
#include "poses.h"
#include "raster.h"
#include "scene.h"
#include "seeds.h"
#include "skin.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace hand::phantom {

std::vector<std::string> builtin_pose_names() {
  std::vector<std::string> names;
  for (std::size_t p = 0; p < builtin_poses().size(); ++p) names.push_back(pose_name(static_cast<int>(p)));
  return names;
}

std::string pose_name(int p) { return subject::pose_name(p); }

namespace {

// Three orthogonal slices side by side, each through the most bone of its orientation (a
// person looks at the bones), grey, scaled to the 99.5th percentile.
io::Image mid_slices(const Volume& v, const Volume& bones) {
  std::vector<float> sorted;
  sorted.reserve(v.size() / 16 + 1);
  for (std::size_t i = 0; i < v.size(); i += 16) sorted.push_back(v.data[i]);
  std::sort(sorted.begin(), sorted.end());
  float top = sorted.empty() ? 1.f : std::max(1e-6f, sorted[static_cast<std::size_t>(0.995 * (sorted.size() - 1))]);
  const int X = v.dims.x(), Y = v.dims.y(), Z = v.dims.z(), gap = 4;
  std::vector<std::size_t> ci(X, 0), cj(Y, 0), ck(Z, 0);
  for (int k = 0; k < Z; ++k)
    for (int j = 0; j < Y; ++j)
      for (int i = 0; i < X; ++i)
        if (bones.at(i, j, k) > 0) ++ci[i], ++cj[j], ++ck[k];
  auto best = [](const std::vector<std::size_t>& c) {
    return static_cast<int>(std::max_element(c.begin(), c.end()) - c.begin());
  };
  const int si = best(ci), sj = best(cj), sk = best(ck);
  const int W = X + gap + X + gap + Y, H = std::max(Y, Z);
  io::Image img(W, H, 1, 0);
  auto grey = [&](float x) { return static_cast<std::uint8_t>(std::clamp(x / top * 255.f, 0.f, 255.f)); };
  for (int j = 0; j < Y; ++j)  // slice k: i across, j up
    for (int i = 0; i < X; ++i) img.pixel(i, H - 1 - j)[0] = grey(v.at(i, j, sk));
  for (int k = 0; k < Z; ++k)  // slice j: i across, k up
    for (int i = 0; i < X; ++i) img.pixel(X + gap + i, H - 1 - k)[0] = grey(v.at(i, sj, k));
  for (int k = 0; k < Z; ++k)  // slice i: j across, k up
    for (int j = 0; j < Y; ++j) img.pixel(2 * (X + gap) + j, H - 1 - k)[0] = grey(v.at(si, j, k));
  return img;
}

// An axis tilted from z for --oblique: the grid rotated about (1, 2, 0.5) by `deg`.
Eigen::Matrix3d oblique(double deg) {
  return Eigen::AngleAxisd(deg * M_PI / 180.0, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
}

TriMesh transformed(const TriMesh& m, const Eigen::Isometry3d& T) {
  TriMesh out = m;
  for (int i = 0; i < m.V.rows(); ++i) out.V.row(i) = (T * Eigen::Vector3d(m.V.row(i))).transpose();
  return out;
}

json rigid_json(const Eigen::Isometry3d& T) {
  Eigen::Quaterniond q(T.linear());
  if (q.w() < 0) q.coeffs() *= -1;
  return {{"rotation", {q.w(), q.x(), q.y(), q.z()}},
          {"translation", {T.translation().x(), T.translation().y(), T.translation().z()}}};
}

}  // namespace

json make_phantom(const std::string& dir, const rig::Skeleton& skeleton, const PhantomOptions& o,
                  bool replace) {
  if (!(o.voxel_mm >= 0.1 && o.voxel_mm <= 5)) throw Error("--voxel", "must be within [0.1, 5] mm");
  if (!(o.noise >= 0 && o.noise <= 1)) throw Error("--noise", "must be within [0, 1]");
  if (!(o.bias >= 0 && o.bias < 1)) throw Error("--bias", "must be within [0, 1)");
  if (!(std::abs(o.oblique_deg) <= 90)) throw Error("--oblique", "must be within [-90, 90] degrees");
  std::vector<PoseSpec> poses = builtin_poses();
  if (o.poses < 2 || o.poses > static_cast<int>(poses.size()))
    throw Error("--poses", "must be within [2, " + std::to_string(poses.size()) + "]");
  poses.resize(o.poses);
  fs::path target(dir);
  if (target.filename().empty()) target = target.parent_path();
  std::error_code ec;
  if (fs::exists(target, ec) && !replace)
    throw Error(target.string(), "already exists (use --force to replace it)");

  Timer total;
  json figures;
  json mesh_bones;
  Anatomy A = o.bones_dir.empty() ? build_anatomy(skeleton) : build_mesh_anatomy(skeleton, o.bones_dir, &mesh_bones);
  spread_fingers(A, o.spread_deg);
  figures["seconds_anatomy"] = total.seconds();
  if (!o.bones_dir.empty()) figures["mesh_bones"] = mesh_bones;
  rig::Rig truth_rig = build_truth_rig(A, o.seed);
  const int nb = static_cast<int>(A.bones.size());
  std::vector<int> labels(nb);
  for (int b = 0; b < nb; ++b) labels[b] = skeleton.bones[b].label;

  // Staging folder next to the target: moved into place only when everything is written.
  fs::path stage = target.parent_path() / (".tmp-" + std::to_string(getpid()) + "-" + target.filename().string());
  fs::remove_all(stage, ec);
  fs::create_directories(stage, ec);
  if (ec) throw Error(stage.string(), "cannot create the staging folder: " + ec.message());
  struct Cleanup {
    fs::path p;
    bool keep = false;
    ~Cleanup() {
      std::error_code e;
      if (!keep) fs::remove_all(p, e);
    }
  } cleanup{stage};

  rig::save_skeleton(subject::skeleton(stage).string(), skeleton);
  rig::save_rig(subject::truth_rig(stage).string(), truth_rig);

  // Truth bone meshes, once per bone in its neutral placement.
  Timer t;
  std::vector<TriMesh> full_mesh(nb), canc_mesh(nb);
  {
    mesh::ImplicitMeshOptions mo;
    mo.facet_size_mm = o.bone_facet_mm;
    mo.approximation_mm = std::min(0.05, 0.1 * o.bone_facet_mm);
    Progress progress("truth bone meshes", nb);
    tbb::parallel_for(0, nb, [&](int b) {
      const BoneShape& bone = A.bones[b];
      Eigen::AlignedBox3d box = bone.local_box();
      Eigen::Vector3d c = box.center();
      double r = 0.5 * box.diagonal().norm() + 1.5;
      full_mesh[b] = transformed(
          mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return bone.outer(p); }, c, r, mo),
          bone.to_world);
      canc_mesh[b] = transformed(
          mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return bone.cancellous(p); }, c, r, mo),
          bone.to_world);
      progress.advance();
    });
  }
  int bone_faces = 0;
  for (int b = 0; b < nb; ++b) bone_faces += static_cast<int>(full_mesh[b].F.rows());
  figures["truth_bone_triangles"] = bone_faces;
  figures["seconds_bone_meshes"] = t.seconds();

  // Poses: forward kinematics of the truth rig from each pose's root motion.
  const rig::PoseTransforms transforms = pose_transforms(skeleton, truth_rig, poses, o.seed);
  io::CsvTable angles;
  angles.header = {"pose"};
  for (const auto& d : skeleton.dof_names()) angles.header.push_back(d);
  std::vector<std::vector<Eigen::Isometry3d>> pose_T(poses.size());
  for (std::size_t p = 0; p < poses.size(); ++p) {
    check_pose_angles(skeleton, poses[p].angles, "built-in pose " + pose_name(static_cast<int>(p)));
    const auto& bones = transforms.poses.at(pose_name(static_cast<int>(p)));
    for (const auto& b : skeleton.bones) pose_T[p].push_back(bones.at(b.name));
    std::vector<std::string> row = {pose_name(static_cast<int>(p))};
    for (const auto& d : skeleton.dof_names()) {
      auto it = poses[p].angles.find(d);
      row.push_back(io::format_number(it == poses[p].angles.end() ? 0.0 : it->second));
    }
    angles.rows.push_back(row);
  }
  io::write_csv(subject::truth_angles(stage).string(), angles);
  rig::save_transforms(subject::truth_transforms(stage).string(), transforms);

  // The neutral skin, fine, with crease labels (the optical scan of the paper).
  t.reset();
  {
    Scene neutral(A, pose_T[0]);
    TriMesh skin = mesh_skin(neutral, o.skin_facet_mm);
    skin.face_labels = crease_labels(A, skin);
    io::write_mesh(subject::skin(stage).string(), skin.V, skin.F);
    io::write_mesh(subject::labelled_skin(stage).string(), skin);
    figures["skin_triangles"] = skin.F.rows();
    int creases = 0;
    for (int i = 0; i < skin.face_labels.size(); ++i) creases += skin.face_labels[i] != 0;
    figures["skin_crease_triangles"] = creases;
  }
  figures["seconds_skin"] = t.seconds();

  // Every pose: images, truth label maps, seeds, truth meshes and skin.
  json per_pose = json::array();
  RasterOptions ro;
  ro.noise = o.noise;
  ro.bias = o.bias;
  ro.supersample = o.supersample;
  Progress progress("poses", poses.size());
  for (std::size_t p = 0; p < poses.size(); ++p) {
    Timer tp;
    const std::string name = pose_name(static_cast<int>(p));
    Scene scene(A, pose_T[p]);
    Volume grid = pose_grid(scene, o.voxel_mm, oblique(o.oblique_deg));
    ro.seed = mix64(o.seed * 1315423911ull + p);
    PoseImages img = rasterise(scene, grid, labels, ro);
    SeedStats ss;
    Volume seeds = make_seeds(scene, img, labels, ro.seed ^ 0xabcdefull, &ss);
    // Each file is compressed or meshed on one thread: the pose's files in parallel (the
    // scan's gzip alone took about a third of a pose at 0.5 mm).
    TriMesh skin;
    tbb::task_group files;
    files.run([&] { io::write_volume(subject::mri(stage, name).string(), img.mri); });
    files.run([&] {
      io::write_volume(subject::seeds(stage, name).string(), seeds);
      io::write_volume(subject::truth_labels(stage, name, subject::Mode::Cancellous).string(), img.cancellous);
      io::write_volume(subject::truth_labels(stage, name, subject::Mode::Full).string(), img.full);
      io::write_volume(subject::truth_tissue(stage, name).string(), img.tissue);
    });
    files.run([&] {
      if (o.pictures) io::write_image(subject::mri_picture(stage, name).string(), mid_slices(img.mri, img.full));
      for (int b = 0; b < nb; ++b) {
        io::write_mesh(subject::bone_mesh(subject::truth_bone_meshes(stage, name, subject::Mode::Full), A.bones[b].name).string(),
                       transformed(full_mesh[b], pose_T[p][b]));
        io::write_mesh(subject::bone_mesh(subject::truth_bone_meshes(stage, name, subject::Mode::Cancellous), A.bones[b].name).string(),
                       transformed(canc_mesh[b], pose_T[p][b]));
      }
    });
    files.run([&] {
      skin = mesh_skin(scene, o.truth_skin_facet_mm);
      io::write_mesh(subject::truth_skin(stage, name).string(), skin.V, skin.F);
    });
    files.wait();
    per_pose.push_back({{"pose", name},
                        {"description", poses[p].description},
                        {"dims", {grid.dims.x(), grid.dims.y(), grid.dims.z()}},
                        {"supersampled_fraction", img.supersampled_fraction},
                        {"seed_fraction", ss.fraction},
                        {"bone_seed_voxels", ss.bone_voxels},
                        {"background_seed_voxels", ss.background_voxels},
                        {"bones_without_seeds", ss.bones_without_seeds},
                        {"truth_skin_triangles", skin.F.rows()},
                        {"root_motion", rigid_json(root_motion(static_cast<int>(p), o.seed))},
                        {"seconds", tp.seconds()}});
    progress.advance();
  }
  progress.finish();
  figures["poses"] = per_pose;

  json tissues = json::array();
  for (int tt = 0; tt < kTissueCount; ++tt)
    tissues.push_back({{"id", tt}, {"name", tissue_name(tt)}, {"intensity", tissue_intensity(tt)}});
  json info = {{"generator", "hphantom"},
               {"options",
                {{"voxel_mm", o.voxel_mm},
                 {"noise", o.noise},
                 {"bias", o.bias},
                 {"seed", o.seed},
                 {"oblique_deg", o.oblique_deg},
                 {"spread_deg", o.spread_deg},
                 {"poses", o.poses},
                 {"supersample", o.supersample},
                 {"bone_facet_mm", o.bone_facet_mm},
                 {"skin_facet_mm", o.skin_facet_mm},
                 {"truth_skin_facet_mm", o.truth_skin_facet_mm},
                 {"bones", o.bones_dir}}},
               {"noise_sigma", o.noise * tissue_intensity(kFat)},
               {"tissues", tissues},
               {"skin_thickness_mm", A.skin_thickness},
               {"fat_thickness_mm", A.fat_thickness},
               {"joint_gap_mm", A.joint_gap},
               {"mesh_bones", o.bones_dir.empty() ? json(nullptr) : mesh_bones},
               {"crease_labels", {{"0", "none"}, {"1", "finger-joint crease"}, {"2", "palm line"}}}};
  io::write_json(subject::truth_phantom(stage).string(), info);

  // Into place: the old folder goes only now that the new one is complete.
  if (fs::exists(target, ec)) {
    fs::remove_all(target, ec);
    if (ec) throw Error(target.string(), "cannot replace: " + ec.message());
  }
  fs::rename(stage, target, ec);
  if (ec) throw Error(target.string(), "cannot move the finished subject into place: " + ec.message());
  cleanup.keep = true;
  figures["seconds"] = total.seconds();
  return figures;
}

}  // namespace hand::phantom
