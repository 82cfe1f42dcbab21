// hsurf: one closed surface mesh per bone from a label map (implicit function, CGAL surface
// meshing, Laplacian smoothing, quality checks), as the paper's section 3.1 does.
//   hsurf LABELS.nii.gz --out DIR [--skeleton FILE]
//   hsurf --subject DIR --pose pNN
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "hand/cli/tool.h"
#include "hand/core/error.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/surface_distance.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/label_surface.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace hand;
using hand::cli::fixed;

namespace {

// One label map to mesh and where its meshes go.
struct Job {
  std::string input;    // label map
  std::string out_dir;  // <bone>.obj land here
  std::string key;      // name in the summary: "cancellous", "full" or "labels"
  std::string compare;  // optional folder of reference meshes <bone>.obj
  Volume labels;
  std::vector<int> ids;
  std::vector<std::string> names;
  std::vector<TriMesh> meshes;
  std::vector<seg::LabelSurfaceSummary> sums;
};

// A set of files written into a hidden folder beside `final` and moved into `final` by
// commit(), so that a failed run leaves neither a partial set of meshes nor new folders.
class StagedFolder {
 public:
  explicit StagedFolder(const fs::path& final) : final_(final) {
    fs::path p = fs::absolute(final_).lexically_normal();
    if (p.filename().empty()) p = p.parent_path();
    final_ = p;
    // The outermost folder this run creates, removed again on failure.
    for (fs::path q = p.parent_path(); !q.empty() && !fs::exists(q); q = q.parent_path())
      created_ = q;
    std::error_code ec;
    fs::create_directories(p.parent_path(), ec);
    if (ec) throw Error(p.parent_path().string(), "cannot create the folder: " + ec.message());
    temp_ = p.parent_path() / (".tmp-" + std::to_string(getpid()) + "-" + p.filename().string());
    fs::remove_all(temp_, ec);
    fs::create_directory(temp_, ec);
    if (ec) throw Error(temp_.string(), "cannot create the staging folder: " + ec.message());
  }
  ~StagedFolder() {
    std::error_code ec;
    fs::remove_all(temp_, ec);
    if (!committed_) {
      for (const auto& f : moved_) fs::remove(f, ec);
      if (made_final_) fs::remove_all(final_, ec);
      if (!created_.empty()) fs::remove_all(created_, ec);
    }
  }
  StagedFolder(const StagedFolder&) = delete;
  StagedFolder& operator=(const StagedFolder&) = delete;

  std::string file(const std::string& name) const { return (temp_ / name).string(); }

  // Whole folder when `final` is new; else file by file (other files in it stay).
  void move_into_place() {
    std::error_code ec;
    if (!fs::exists(final_)) {
      fs::rename(temp_, final_, ec);
      if (ec) throw Error(final_.string(), "cannot move the meshes into place: " + ec.message());
      made_final_ = true;
      return;
    }
    if (!fs::is_directory(final_)) throw Error(final_.string(), "exists and is not a folder");
    for (const auto& e : fs::directory_iterator(temp_)) {
      const fs::path to = final_ / e.path().filename();
      fs::rename(e.path(), to, ec);
      if (ec) throw Error(to.string(), "cannot move the mesh into place: " + ec.message());
      moved_.push_back(to);
    }
  }
  void commit() { committed_ = true; }

 private:
  fs::path final_, temp_, created_;
  std::vector<fs::path> moved_;
  bool made_final_ = false, committed_ = false;
};

constexpr std::size_t kMaxUnknownLabels = 64;

void load(Job& job, const rig::Skeleton& skeleton) {
  job.labels = io::read_volume(job.input);
  try {
    seg::check_label_map(job.labels);
    job.ids = seg::present_labels(job.labels, 2);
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

}  // namespace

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

    std::vector<Job> jobs;
    if (!subject.empty()) {
      if (!labels_path.empty() || !out_dir.empty() || !compare_dir.empty())
        return usage("give either --subject (with --pose) or LABELS --out DIR");
      if (!std::regex_match(pose, std::regex("p[0-9][0-9]")))
        return usage("subject mode needs --pose pNN (e.g. --pose p00)");
      const fs::path s(subject);
      if (!fs::is_directory(s)) throw Error(subject, "no such subject folder");
      if (skeleton_path.empty()) skeleton_path = (s / "skeleton.json").string();
      std::vector<std::pair<std::string, std::string>> maps = {{pose + "-cancellous", "cancellous"}};
      if (pose == "p00") maps.push_back({"p00-full", "full"});
      for (const auto& [stem, key] : maps) {
        const fs::path in = s / "seg" / (stem + ".nii.gz");
        if (!fs::exists(in)) {
          log::info("hsurf: no " + in.string() + ", skipped");
          continue;
        }
        Job j;
        j.input = in.string();
        j.out_dir = (s / "bones" / pose / key).string();
        j.key = key;
        if (truth) j.compare = (s / "truth" / "bones" / pose / key).string();
        jobs.push_back(std::move(j));
      }
      if (jobs.empty())
        throw Error((s / "seg").string(), "no label map of pose " + pose + " (" + pose +
                                              "-cancellous.nii.gz" +
                                              (pose == "p00" ? " or p00-full.nii.gz" : "") + ")");
    } else {
      if (labels_path.empty() || out_dir.empty())
        return usage("give LABELS --out DIR, or --subject DIR --pose pNN");
      if (truth) return usage("--truth is for subject mode; use --compare DIR");
      Job j;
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
    for (Job& j : jobs) {
      load(j, skeleton);
      total += j.ids.size();
    }
    Timer timer;
    {
      Progress progress("hsurf", total);
      for (Job& j : jobs) {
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
    for (Job& j : jobs) {
      json bones = json::array();
      for (std::size_t b = 0; b < j.ids.size(); ++b) {
        const auto& s = j.sums[b];
        json e = {{"bone", j.names[b]},        {"label", s.label},
                  {"status", seg::status_name(s.status)},
                  {"voxels", s.voxels},        {"label_volume_mm3", s.label_volume_mm3},
                  {"vertices", s.vertices},    {"triangles", s.faces},
                  {"components", s.components}, {"dropped_components", s.dropped_components},
                  {"closed", s.closed},        {"manifold", s.manifold},
                  {"oriented", s.oriented},    {"self_intersections", s.self_intersections},
                  {"area_mm2", s.area_mm2},    {"volume_mm3", s.volume_mm3},
                  {"seconds", s.seconds}};
        if (!s.message.empty()) e["message"] = s.message;
        triangles += s.faces;
        if (s.status != seg::SurfaceStatus::Ok) {
          ++failed;
          failures.push_back(j.key + "/" + j.names[b] + ": " + seg::status_name(s.status) +
                             (s.message.empty() ? "" : " (" + s.message + ")"));
        }
        if (s.dropped_components > 0)
          log::warn(j.input + ": " + j.names[b] + ": kept the largest of " +
                    std::to_string(s.components) + " components");
        if (!j.compare.empty() && j.meshes[b].F.rows() > 0) {
          const std::string ref = (fs::path(j.compare) / (j.names[b] + ".obj")).string();
          if (!fs::exists(ref)) {
            log::warn("no reference mesh " + ref);
          } else {
            const mesh::SurfaceDistance d = mesh::surface_distance(j.meshes[b], io::read_mesh(ref));
            e["distance_mean_mm"] = d.mean;
            e["distance_rms_mm"] = d.rms;
            e["hausdorff_mm"] = d.hausdorff;
            const long n = d.a_to_b.samples + d.b_to_a.samples;
            cmp_sum += d.mean * n;
            cmp_n += n;
            cmp_max = std::max(cmp_max, d.hausdorff);
            ++compared;
            std::printf("%-11s %-12s mean %.3f mm  rms %.3f mm  hausdorff %.3f mm  %6d triangles\n",
                        j.key.c_str(), j.names[b].c_str(), d.mean, d.rms, d.hausdorff, s.faces);
          }
        }
        log::verbose(log::str("hsurf: ", j.key, "/", j.names[b], ": ", seg::status_name(s.status), ", ",
                              s.faces, " triangles, ", fixed(s.seconds, 2), " s"));
        bones.push_back(e);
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

    // Write every set into its staging folder, then move them all into place.
    Timer tw;
    std::vector<std::unique_ptr<StagedFolder>> staged;
    for (Job& j : jobs) {
      staged.push_back(std::make_unique<StagedFolder>(j.out_dir));
      for (std::size_t b = 0; b < j.ids.size(); ++b) {
        if (j.meshes[b].F.rows() == 0) {
          log::warn("hsurf: " + j.key + "/" + j.names[b] + ": no mesh to write");
          continue;
        }
        io::write_mesh(staged.back()->file(j.names[b] + ".obj"), j.meshes[b]);
      }
    }
    for (auto& s : staged) s->move_into_place();
    for (auto& s : staged) s->commit();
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
