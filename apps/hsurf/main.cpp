// hsurf: one closed surface mesh per bone from a label map (implicit function, CGAL surface
// meshing, Laplacian smoothing, quality checks), as the paper's section 3.1 does.
//   hsurf LABELS.nii.gz --out DIR [--skeleton FILE]
//   hsurf --subject DIR --pose pNN
#include <cstdio>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/bone_surfaces.h"
#include "hand/subject/subject.h"

using nlohmann::json;
using namespace hand;
using hand::cli::fixed;

int main(int argc, char** argv) {
  cli::Tool tool("hsurf", "One closed surface mesh per bone from a label map");
  std::string labels_path, out_dir, subject, pose, skeleton_path, compare_dir;
  bool allow_failures = false, truth = false, no_correction = false, all_components = false,
       no_self_intersections = false;
  seg::LabelSurfaceOptions o;
  std::string kind = "distance";
  auto& app = tool.app();
  app.add_option("labels", labels_path, "Label map (bone label ids; .nii.gz, .mha, .nrrd, ...)");
  app.add_option("-o,--out", out_dir, "Output folder for <bone>.obj");
  app.add_option("--subject", subject,
                 "Subject folder: seg/POSE-cancellous.nii.gz -> bones/POSE/cancellous/, and for p00 "
                 "seg/p00-full.nii.gz -> bones/p00/full/");
  app.add_option("--pose", pose, "Pose in subject mode (pNN)");
  app.add_option("--skeleton", skeleton_path,
                 "Skeleton naming the labels (default: SUBJECT/skeleton.json or share/skeleton.json)");
  app.add_option("--facet", o.facet_size_mm, "Mesher facet size (surface Delaunay ball radius), mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--approximation", o.approximation_mm, "Mesher approximation bound, mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--sigma", o.sigma_mm, "Gaussian blur of the implicit function, mm (default: one voxel)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--implicit", kind, "distance (signed distance) or indicator (smoothed indicator)")
      ->capture_default_str();
  app.add_flag("--no-curvature-correction", no_correction,
               "Mesh the blurred field itself (shrinks curved parts by about sigma² H)");
  app.add_option("--smooth", o.smooth_iterations, "Laplacian smoothing iterations")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--lambda", o.smooth_lambda, "Laplacian smoothing step, (0, 1]")
      ->capture_default_str()
      ->check(CLI::Range(1e-9, 1.0));
  app.add_flag("--preserve-volume", o.preserve_volume, "Keep each mesh's volume while smoothing");
  app.add_flag("--all-components", all_components,
               "Keep every connected component (default: the largest only)");
  app.add_flag("--no-self-intersections", no_self_intersections,
               "Skip the self-intersection check");
  app.add_flag("--allow-failures", allow_failures,
               "Write every mesh and exit 0 even when some fail the quality checks");
  app.add_option("--compare", compare_dir,
                 "Folder of reference meshes <bone>.obj: report the surface distance of each bone");
  app.add_flag("--truth", truth,
               "Subject mode: compare with SUBJECT/truth/bones/POSE/{cancellous,full}/ (hphantom)");

  return tool.run(argc, argv, [&]() -> int {
    auto usage = [](const std::string& m) {
      log::error(m + " (see --help)");
      return kExitUsage;
    };
    o.curvature_correction = !no_correction;
    o.largest_component = !all_components;
    o.check_self_intersections = !no_self_intersections;
    if (kind == "indicator")
      o.kind = seg::LabelImplicitKind::SmoothedIndicator;
    else if (kind == "distance")
      o.kind = seg::LabelImplicitKind::SignedDistance;
    else
      return usage("--implicit must be indicator or distance");

    std::vector<seg::SurfaceJob> jobs;
    if (!subject.empty()) {
      if (!labels_path.empty() || !out_dir.empty() || !compare_dir.empty())
        return usage("give either --subject (with --pose) or LABELS --out DIR");
      if (!subject::is_pose(pose)) return usage("subject mode needs --pose pNN (e.g. --pose p00)");
      jobs = seg::subject_surface_jobs(subject, pose, truth);
      if (skeleton_path.empty()) {
        skeleton_path = subject::skeleton(subject).string();
        subject::require(subject, skeleton_path);
      }
    } else {
      if (labels_path.empty() || out_dir.empty())
        return usage("give LABELS --out DIR, or --subject DIR --pose pNN");
      if (truth) return usage("--truth is for subject mode; use --compare DIR");
      seg::SurfaceJob j;
      j.input = labels_path;
      j.out_dir = out_dir;
      j.key = "labels";
      j.compare = compare_dir;
      jobs.push_back(std::move(j));
    }
    const rig::Skeleton skeleton =
        skeleton_path.empty() ? rig::default_skeleton() : rig::load_skeleton(skeleton_path);

    // Read and check every input before meshing anything.
    std::size_t total = 0;
    for (seg::SurfaceJob& j : jobs) {
      seg::load_surface_job(j, skeleton);
      total += j.ids.size();
    }
    Timer timer;
    {
      Progress progress("hsurf", total);
      for (seg::SurfaceJob& j : jobs) {
        Timer t;
        j.meshes = seg::label_surfaces(j.labels, j.ids, o, &j.sums, &progress);
        tool.summary().time("mesh " + j.key, t.seconds());
      }
    }
    const double mesh_seconds = timer.seconds();

    // Figures, failures, comparison.
    int failed = 0;
    long triangles = 0;
    std::vector<std::string> failures;
    double cmp_sum = 0, cmp_max = 0;
    long cmp_n = 0;
    int compared = 0;
    for (seg::SurfaceJob& j : jobs) {
      seg::compare_surfaces(j);
      json bones = json::array();
      for (std::size_t b = 0; b < j.ids.size(); ++b) {
        const auto& s = j.sums[b];
        triangles += s.faces;
        if (s.status != seg::SurfaceStatus::Ok) {
          ++failed;
          failures.push_back(j.key + "/" + j.names[b] + ": " + seg::status_name(s.status) +
                             (s.message.empty() ? "" : " (" + s.message + ")"));
        }
        if (s.dropped_components > 0)
          log::warn(j.input + ": " + j.names[b] + ": kept the largest of " +
                    std::to_string(s.components) + " components");
        if (j.compared[b]) {
          const mesh::SurfaceDistance& d = j.distances[b];
          const long n = d.a_to_b.samples + d.b_to_a.samples;
          cmp_sum += d.mean * n;
          cmp_n += n;
          cmp_max = std::max(cmp_max, d.hausdorff);
          ++compared;
          std::printf("%-11s %-12s mean %.3f mm  rms %.3f mm  hausdorff %.3f mm  %6d triangles\n",
                      j.key.c_str(), j.names[b].c_str(), d.mean, d.rms, d.hausdorff, s.faces);
        }
        log::verbose(log::str("hsurf: ", j.key, "/", j.names[b], ": ", seg::status_name(s.status), ", ",
                              s.faces, " triangles, ", fixed(s.seconds, 2), " s"));
        bones.push_back(seg::surface_figures(j, b));
      }
      tool.summary().set(j.key, {{"input", j.input}, {"output", j.out_dir}, {"bones", bones}});
    }
    tool.summary().set("bones", total);
    tool.summary().set("failed", failed);
    tool.summary().set("triangles", triangles);
    tool.summary().set("options", {{"implicit", kind},
                                   {"sigma_mm", o.sigma_mm < 0 ? jobs[0].labels.spacing.minCoeff() : o.sigma_mm},
                                   {"curvature_correction", o.curvature_correction},
                                   {"facet_mm", o.facet_size_mm},
                                   {"approximation_mm", o.approximation_mm},
                                   {"smooth", o.smooth_iterations},
                                   {"lambda", o.smooth_lambda},
                                   {"preserve_volume", o.preserve_volume}});
    if (compared) {
      tool.summary().set("distance_mean_mm", cmp_sum / cmp_n);
      tool.summary().set("hausdorff_mm", cmp_max);
    }
    for (const auto& f : failures) log::error("hsurf: " + f);
    if (failed && !allow_failures)
      throw QualityError(std::to_string(failed) + " of " + std::to_string(total) +
                         " bone meshes failed the quality checks; nothing written "
                         "(--allow-failures writes them anyway)");

    // Every set staged, then all moved into place.
    Timer tw;
    seg::write_surface_jobs(jobs);
    tool.summary().time("write", tw.seconds());

    std::string line = log::str("hsurf: ", total, " bones, ", triangles, " triangles in ",
                                fixed(mesh_seconds, 1), " s");
    line += failed ? log::str(", ", failed, " failed the checks (written: --allow-failures)")
                   : ", all closed, manifold, oriented" +
                         std::string(o.check_self_intersections ? ", without self-intersections" : "");
    if (compared)
      line += log::str("; distance to reference: mean ", fixed(cmp_sum / cmp_n, 3), " mm, Hausdorff ",
                       fixed(cmp_max, 3), " mm");
    tool.set_result_line(line);
    return 0;
  });
}
