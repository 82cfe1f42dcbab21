// hreg: per-bone rigid registration across poses (PAPER.md section 2, issue 5). Each bone's
// neutral cancellous mesh is registered onto its cancellous mesh in every pose; the full
// neutral mesh moved by that transform is the bone in that pose (same connectivity).
//   hreg --subject DIR
//   hreg --source A.obj --target B.obj
#include <cstdio>
#include <string>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/io/mesh_io.h"
#include "hand/reg/register_subject.h"
#include "hand/subject/subject.h"

using nlohmann::json;
using namespace hand;
using hand::cli::fixed;

namespace {

Eigen::MatrixXd moved(const Eigen::Isometry3d& M, const Eigen::MatrixXd& V) {
  return (V * M.linear().transpose()).rowwise() + M.translation().transpose();
}

// Subject mode's figures and closing line; exit 3 when bones failed and nothing was written.
void report(cli::Tool& tool, const std::string& dir, const reg::SubjectRegisterSummary& s,
            double max_rms) {
  tool.summary().time("read", s.read_seconds);
  tool.summary().time("register", s.register_seconds);
  tool.summary().set("image_refinement", s.image_refinement);
  json per_pose = json::object();
  for (const auto& pose : s.poses) {
    json pj = json::object();
    const auto it = s.transforms.figures.find(pose);
    if (it != s.transforms.figures.end())
      for (const auto& [bone, f] : it->second) pj[bone] = f;
    per_pose[pose] = pj;
  }
  tool.summary().set("poses", per_pose);
  tool.summary().set("registered", s.registered);
  tool.summary().set("failed", s.failed);
  tool.summary().set("skipped", s.skipped);
  tool.summary().set("max_rms_mm", s.max_rms_mm);
  tool.summary().set("image_refined", s.image_refined);
  tool.summary().set("image_refine_tried", s.image_refine_tried);
  for (const auto& f : s.failures) log::error("hreg: " + f);
  if (!s.written)
    throw QualityError(std::to_string(s.failed) + " of " + std::to_string(s.registered) +
                       " bone registrations exceed --max-rms " + fixed(max_rms, 3) +
                       " mm or found no overlap; nothing written (--allow-failures writes them)");
  const std::string out = subject::reg_dir(dir).string();
  tool.summary().time("write", s.write_seconds);
  tool.summary().set("output", out);
  tool.set_result_line(
      "hreg: " + std::to_string(s.registered) + " bone registrations in " + std::to_string(s.poses.size()) +
      " poses in " + fixed(s.register_seconds, 1) + " s, max RMS " + fixed(s.max_rms_mm, 4) + " mm" +
      (s.image_refinement ? ", " + std::to_string(s.image_refined) + " of " + std::to_string(s.image_refine_tried) +
                                " refined on the scans"
                          : ", surface ICP only") +
      (s.failed ? ", " + std::to_string(s.failed) + " failed (written: --allow-failures)" : "") +
      (s.skipped ? ", " + std::to_string(s.skipped) + " missing" : "") + "; wrote " + out);
}

// Explicit mode: one mesh onto another.
int run_pair(cli::Tool& tool, const std::string& source, const std::string& target,
             const std::string& out_mesh, const reg::RegisterOptions& o, double max_rms,
             bool allow_failures) {
  const TriMesh a = io::read_mesh(source), b = io::read_mesh(target);
  reg::RegisterSummary s;
  const Eigen::Isometry3d T =
      reg::register_rigid(a.V, reg::IcpTarget(b.V, b.F), Eigen::Isometry3d::Identity(), o, &s);
  Eigen::Quaterniond q(T.linear());
  if (q.w() < 0) q.coeffs() *= -1;
  const bool failed = reg::registration_failed(s, max_rms);
  json j = reg::registration_figures(s, failed);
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

    if (subject.empty()) {
      if (source.empty() || target.empty())
        return usage("give --subject DIR, or --source A --target B");
      return run_pair(tool, source, target, out_mesh, o, max_rms, allow_failures);
    }

    // Subject mode.
    if (!source.empty() || !target.empty() || !out_mesh.empty())
      return usage("give either --subject DIR or --source A --target B");
    reg::SubjectRegisterOptions so;
    so.registration = o;
    so.image = image;
    so.use_image = !no_image;
    so.max_rms_mm = max_rms;
    so.allow_failures = allow_failures;
    so.smooth = smooth;
    const reg::SubjectRegisterSummary s = reg::register_subject(subject, so);
    report(tool, subject, s, max_rms);
    return 0;
  });
}
