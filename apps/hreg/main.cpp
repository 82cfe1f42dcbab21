// hreg: per-bone rigid registration across poses (PAPER.md section 2, issue 5). Each bone's
// neutral cancellous mesh is registered onto its cancellous mesh in every pose; the full
// neutral mesh moved by that transform is the bone in that pose (same connectivity).
//   hreg --subject DIR
//   hreg --source A.obj --target B.obj
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iterator>
#include <regex>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/smooth.h"
#include "hand/reg/register_pose.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace hand;
using hand::cli::fixed;

namespace {

Eigen::MatrixXd moved(const Eigen::Isometry3d& M, const Eigen::MatrixXd& V) {
  return (V * M.linear().transpose()).rowwise() + M.translation().transpose();
}

json figures(const reg::RegisterSummary& s, bool failed) {
  return {{"rms_mm", s.icp.rms_mm},          {"inlier_fraction", s.icp.inlier_fraction},
          {"iterations", s.icp.iterations},  {"status", reg::status_name(s.icp.status)},
          {"hypothesis", s.hypothesis},      {"failed", failed}};
}

json figures(const reg::BoneRegistration& r, bool failed) {
  json j = figures(r.summary, failed);
  if (r.image_tried) {
    const reg::ImageRefineSummary& m = r.image;
    j["image"] = {{"accepted", m.accepted},         {"residual_initial", m.residual_initial},
                  {"residual_final", m.residual_final}, {"change_deg", m.change_deg},
                  {"change_mm", m.change_mm},       {"iterations", m.iterations},
                  {"samples", m.samples},           {"neighbours", m.neighbours},
                  {"sigma_deg", m.sigma_deg},       {"sigma_mm", m.sigma_mm}};
    if (!m.message.empty()) j["image"]["message"] = m.message;
  }
  return j;
}

// Reads DIR/<bone>.obj for every bone; a missing file leaves an empty mesh.
std::vector<TriMesh> read_bones(const rig::Skeleton& sk, const fs::path& dir,
                                std::vector<std::string>& missing) {
  std::vector<TriMesh> m(sk.bones.size());
  for (std::size_t b = 0; b < sk.bones.size(); ++b) {
    const fs::path f = dir / (sk.bones[b].name + ".obj");
    if (fs::exists(f))
      m[b] = io::read_mesh(f.string());
    else
      missing.push_back(f.string());
  }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("hreg", "Per-bone rigid registration of the neutral bone meshes onto every pose");
  std::string subject, source, target, out_mesh, trim = "fraction";
  reg::RegisterOptions o;
  double max_rms = 0.5;
  int smooth = 0;
  bool allow_failures = false, initial_only = false, no_image = false;
  reg::ImageRefineOptions image;
  auto& app = tool.app();
  app.add_option("--subject", subject,
                 "Subject folder: bones/p00/{cancellous,full}/ and bones/pNN/cancellous/ -> reg/");
  app.add_option("--source", source, "Explicit mode: source mesh (moved)");
  app.add_option("--target", target, "Explicit mode: target mesh");
  app.add_option("--out", out_mesh, "Explicit mode: write the moved source mesh here");
  app.add_option("--max-iterations", o.icp.max_iterations, "ICP iterations per hypothesis")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--tolerance", o.icp.tolerance, "Relative change of the trimmed RMS to stop at")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--trim", trim, "Outlier rejection: fraction, mad or none")->capture_default_str();
  app.add_option("--trim-fraction", o.icp.trim_fraction, "Share of the closest pairs kept")
      ->capture_default_str()
      ->check(CLI::Range(1e-6, 1.0));
  app.add_option("--max-distance", o.icp.max_distance_mm, "Pairs farther apart are never used, mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_flag("--initial-only", initial_only,
               "Start only from the parent chain (no principal-axes hypotheses)");
  app.add_option("--max-rms", max_rms, "A bone with a larger trimmed RMS fails, mm")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--allow-failures", allow_failures, "Write everything and exit 0 despite failures");
  app.add_flag("--no-image", no_image,
               "Subject mode: surface ICP only, no refinement on the scans (mri/pNN.nii.gz with "
               "seg/p00-cancellous.nii.gz)");
  app.add_option("--image-sigma", image.sigma_mm,
                 "Gaussian blur of the scans before the refinement, mm (< 0: one voxel)")
      ->capture_default_str()
      ->check(CLI::Range(-1e9, 10.0));
  app.add_option("--image-max-sigma", image.max_sigma_deg,
                 "A refined rotation less sure than this (degrees, one sigma) is used only when the start "
                 "lies more than --image-significance sigmas from it")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--image-significance", image.significance, "See --image-max-sigma")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--image-inner", image.inner_mm,
                 "Refinement region: voxels of the neutral cancellous label this far inside its boundary, mm")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--image-outer", image.outer_mm, "Refinement region: and this far outside, mm")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--smooth", smooth, "Laplacian smoothing levels of the full meshes written")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);

  return tool.run(argc, argv, [&]() -> int {
    auto usage = [](const std::string& m) {
      log::error(m + " (see --help)");
      return kExitUsage;
    };
    if (trim == "fraction")
      o.icp.trim = reg::IcpTrim::Fraction;
    else if (trim == "mad")
      o.icp.trim = reg::IcpTrim::Mad;
    else if (trim == "none")
      o.icp.trim = reg::IcpTrim::None;
    else
      return usage("--trim must be fraction, mad or none");
    o.principal_axes = o.centroid_aligned = !initial_only;

    // Explicit mode.
    if (subject.empty()) {
      if (source.empty() || target.empty())
        return usage("give --subject DIR, or --source A --target B");
      const TriMesh a = io::read_mesh(source), b = io::read_mesh(target);
      reg::RegisterSummary s;
      const Eigen::Isometry3d T =
          reg::register_rigid(a.V, reg::IcpTarget(b.V, b.F), Eigen::Isometry3d::Identity(), o, &s);
      Eigen::Quaterniond q(T.linear());
      if (q.w() < 0) q.coeffs() *= -1;
      const bool failed = s.icp.status == reg::IcpStatus::TooFewPairs || s.icp.rms_mm > max_rms;
      json j = figures(s, failed);
      j["rotation"] = {q.w(), q.x(), q.y(), q.z()};
      j["translation"] = {T.translation().x(), T.translation().y(), T.translation().z()};
      std::printf("%s\n", j.dump(2).c_str());
      tool.summary().set("registration", j);
      if (failed) {
        const std::string m = source + " -> " + target + ": " +
                              (s.icp.message.empty() ? "" : s.icp.message + "; ") + "RMS " +
                              fixed(s.icp.rms_mm, 3) + " mm (max " + fixed(max_rms, 3) + ")";
        if (!allow_failures) throw QualityError(m);
        log::warn(m);
      }
      if (!out_mesh.empty()) io::write_mesh(out_mesh, moved(T, a.V), a.F);
      tool.set_result_line("hreg: RMS " + fixed(s.icp.rms_mm, 4) + " mm, inliers " +
                           fixed(100 * s.icp.inlier_fraction, 1) + "%, " +
                           std::to_string(s.icp.iterations) + " iterations (" + s.hypothesis + ")");
      return 0;
    }

    // Subject mode.
    if (!source.empty() || !target.empty() || !out_mesh.empty())
      return usage("give either --subject DIR or --source A --target B");
    const fs::path dir(subject);
    if (!fs::is_directory(dir)) throw Error(subject, "no such subject folder");
    const rig::Skeleton sk = rig::load_skeleton((dir / "skeleton.json").string());
    const fs::path bones_dir = dir / "bones";
    if (!fs::is_directory(bones_dir / "p00" / "cancellous"))
      throw Error((bones_dir / "p00" / "cancellous").string(),
                  "no neutral cancellous meshes (run hsurf --subject DIR --pose p00)");
    std::vector<std::string> poses;
    for (const auto& e : fs::directory_iterator(bones_dir)) {
      const std::string n = e.path().filename().string();
      if (n != "p00" && std::regex_match(n, std::regex("p[0-9][0-9]")) &&
          fs::is_directory(e.path() / "cancellous"))
        poses.push_back(n);
    }
    std::sort(poses.begin(), poses.end());
    if (poses.empty())
      throw Error(bones_dir.string(), "no pose other than p00 with cancellous meshes (bones/pNN/cancellous/)");

    Timer tread;
    // Image refinement needs the neutral scan, its cancellous labels and each pose's scan.
    const fs::path neutral_mri = dir / "mri" / "p00.nii.gz", neutral_seg = dir / "seg" / "p00-cancellous.nii.gz";
    const bool scans = !no_image && fs::exists(neutral_mri) && fs::exists(neutral_seg);
    if (!no_image && !scans)
      log::warn("hreg: no " + (fs::exists(neutral_mri) ? neutral_seg : neutral_mri).string() +
                ": surface ICP only, no image refinement");
    // The meshes, by folder in parallel.
    std::vector<fs::path> folders = {bones_dir / "p00" / "cancellous", bones_dir / "p00" / "full"};
    for (const auto& p : poses) folders.push_back(bones_dir / p / "cancellous");
    std::vector<std::vector<TriMesh>> meshes(folders.size());
    std::vector<std::vector<std::string>> missing(folders.size());
    tbb::parallel_for(std::size_t(0), folders.size(),
                      [&](std::size_t i) { meshes[i] = read_bones(sk, folders[i], missing[i]); });
    for (const auto& list : missing)
      for (const auto& m : list) log::warn("hreg: no " + m + "; that bone is skipped there");
    const std::vector<TriMesh> neutral = std::move(meshes[0]);
    std::vector<TriMesh> full = std::move(meshes[1]);
    std::vector<std::vector<TriMesh>> posed(std::make_move_iterator(meshes.begin() + 2),
                                            std::make_move_iterator(meshes.end()));
    tool.summary().time("read", tread.seconds());

    Timer treg;
    // The refinement's templates (from the neutral scan and its labels) are built while surface
    // ICP runs on every pose; then each pose is refined on its scan.
    std::vector<reg::ImageTemplate> templates;
    tbb::task_group building;
    if (scans)
      building.run([&] {
        Volume mri, seg;
        tbb::parallel_invoke([&] { mri = io::read_volume(neutral_mri.string()); },
                             [&] { seg = io::read_volume(neutral_seg.string()); });
        if (!mri.same_grid(seg))
          throw Error(neutral_seg.string(), "not on the grid of " + neutral_mri.string());
        std::vector<int> ids;
        for (const auto& b : sk.bones) ids.push_back(b.label);
        templates = reg::image_templates(mri, seg, ids, image);
      });
    std::vector<std::vector<reg::BoneRegistration>> result(poses.size());
    {
      Progress progress("hreg", 2 * poses.size());
      try {
        tbb::parallel_for(std::size_t(0), poses.size(), [&](std::size_t i) {
          result[i] = reg::register_pose(sk, neutral, posed[i], o);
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
      tool.summary().set("image_refinement", !templates.empty());
      tbb::parallel_for(std::size_t(0), poses.size(), [&](std::size_t i) {
        if (!templates.empty()) {
          const fs::path f = dir / "mri" / (poses[i] + ".nii.gz");
          if (!fs::exists(f)) {
            log::warn("hreg: no " + f.string() + ": " + poses[i] + " by surface ICP only");
          } else {
            const Volume scan = io::read_volume(f.string());
            reg::refine_pose(templates, scan, result[i], image);
            reg::update_surface_figures(neutral, posed[i], result[i], o.icp);
          }
        }
        progress.advance();
      });
    }
    const double reg_seconds = treg.seconds();
    tool.summary().time("register", reg_seconds);

    rig::PoseTransforms out;
    int registered = 0, failed = 0, skipped = 0, refined = 0, refine_tried = 0;
    double worst = 0;
    std::vector<std::string> failures;
    json per_pose = json::object();
    for (std::size_t b = 0; b < sk.bones.size(); ++b)
      if (full[b].F.rows() > 0) out.poses["p00"][sk.bones[b].name] = rig::Rigid::Identity();
    for (std::size_t i = 0; i < poses.size(); ++i) {
      json pj = json::object();
      int pose_tried = 0, pose_refined = 0;
      std::string why;
      for (const auto& r : result[i]) {
        pose_tried += r.image_tried;
        pose_refined += r.image_tried && r.image.accepted;
        if (r.image_tried && why.empty()) why = r.image.message;
      }
      if (pose_tried > 0 && pose_refined == 0)
        log::warn("hreg: " + poses[i] + ": no bone could be refined on its scan, surface ICP only (" + why +
                  "; --verbose for every bone)");
      for (std::size_t b = 0; b < sk.bones.size(); ++b) {
        const std::string& name = sk.bones[b].name;
        const auto& r = result[i][b];
        if (!r.present) {
          ++skipped;
          continue;
        }
        const bool bad = r.summary.icp.status == reg::IcpStatus::TooFewPairs || r.summary.icp.rms_mm > max_rms;
        ++registered;
        worst = std::max(worst, r.summary.icp.rms_mm);
        if (bad) {
          ++failed;
          failures.push_back(poses[i] + "/" + name + ": RMS " + fixed(r.summary.icp.rms_mm, 3) +
                             " mm, inliers " + fixed(100 * r.summary.icp.inlier_fraction, 1) + "%" +
                             (r.summary.icp.message.empty() ? "" : " (" + r.summary.icp.message + ")"));
        }
        if (r.image_tried) {
          ++refine_tried;
          if (r.image.accepted)
            ++refined;
          else
            log::verbose("hreg: " + poses[i] + "/" + name + ": image refinement not used: " + r.image.message);
        }
        out.poses[poses[i]][name] = r.transform;
        out.figures[poses[i]][name] = figures(r, bad);
        pj[name] = figures(r, bad);
        log::verbose("hreg: " + poses[i] + "/" + name + ": RMS " + fixed(r.summary.icp.rms_mm, 4) +
                     " mm, " + std::to_string(r.summary.icp.iterations) + " iterations, " +
                     r.summary.hypothesis);
      }
      per_pose[poses[i]] = pj;
    }
    tool.summary().set("poses", per_pose);
    tool.summary().set("registered", registered);
    tool.summary().set("failed", failed);
    tool.summary().set("skipped", skipped);
    tool.summary().set("max_rms_mm", worst);
    tool.summary().set("image_refined", refined);
    tool.summary().set("image_refine_tried", refine_tried);
    for (const auto& f : failures) log::error("hreg: " + f);
    if (failed && !allow_failures)
      throw QualityError(std::to_string(failed) + " of " + std::to_string(registered) +
                         " bone registrations exceed --max-rms " + fixed(max_rms, 3) +
                         " mm or found no overlap; nothing written (--allow-failures writes them)");

    // Stage DIR/reg in a hidden folder, then swap it in.
    Timer tw;
    const fs::path final_dir = dir / "reg";
    const fs::path temp = dir / (".tmp-" + std::to_string(getpid()) + "-reg");
    std::error_code ec;
    fs::remove_all(temp, ec);
    try {
      fs::create_directories(temp);
      for (std::size_t b = 0; b < sk.bones.size(); ++b)
        if (smooth > 0 && full[b].F.rows() > 0) mesh::laplacian_smooth(full[b].V, full[b].F, smooth);
      // The poses' meshes in parallel (one folder each).
      std::vector<const decltype(out.poses)::value_type*> pose_list;
      for (const auto& entry : out.poses) pose_list.push_back(&entry);
      for (const auto* entry : pose_list) fs::create_directories(temp / entry->first);
      tbb::parallel_for(std::size_t(0), pose_list.size(), [&](std::size_t i) {
        const auto& [pose, bones] = *pose_list[i];
        for (const auto& [name, T] : bones) {
          const int b = sk.bone_index(name);
          if (full[b].F.rows() == 0) continue;
          io::write_mesh((temp / pose / (name + ".obj")).string(), moved(T, full[b].V), full[b].F);
        }
      });
      rig::save_transforms((temp / "transforms.json").string(), out);
      const fs::path old = dir / (".tmp-" + std::to_string(getpid()) + "-reg-old");
      if (fs::exists(final_dir)) fs::rename(final_dir, old);
      fs::rename(temp, final_dir);
      fs::remove_all(old, ec);
    } catch (const fs::filesystem_error& e) {
      fs::remove_all(temp, ec);
      throw Error(final_dir.string(), std::string("cannot write: ") + e.what());
    } catch (...) {
      fs::remove_all(temp, ec);
      throw;
    }
    tool.summary().time("write", tw.seconds());
    tool.summary().set("output", final_dir.string());
    tool.set_result_line("hreg: " + std::to_string(registered) + " bone registrations in " +
                         std::to_string(poses.size()) + " poses in " + fixed(reg_seconds, 1) +
                         " s, max RMS " + fixed(worst, 4) + " mm" +
                         (templates.empty() ? ", surface ICP only"
                                            : ", " + std::to_string(refined) + " of " + std::to_string(refine_tried) +
                                                  " refined on the scans") +
                         (failed ? ", " + std::to_string(failed) + " failed (written: --allow-failures)" : "") +
                         (skipped ? ", " + std::to_string(skipped) + " missing" : "") + "; wrote " +
                         final_dir.string());
    return 0;
  });
}
