// hreg benchmarks on a 12-pose phantom (1 mm; made once and kept under /tmp, or
// $HAND_BENCH_REG_SUBJECT): each bone's
// neutral truth cancellous mesh registered onto the same bone's truth mesh in every pose,
// whose vertices are first slid along the surface by a deterministic jitter (0.3 of the mean
// edge length), so that no vertex of the target corresponds exactly to one of the source, as
// with meshes made separately in each pose.
//   reg-12poses   register_pose (parent chain + principal-axes hypotheses), 27 bones x 11
//                 poses, poses in parallel like hreg --subject
//   icp-pairs     plain point-to-plane ICP from the truth perturbed by 5° and 2 mm, one
//                 start per pair, one thread: the case Open3D is compared on
//   reg-image     refine_pose on the scans (as hreg --subject after ICP), 27 bones x 11
//                 poses, poses in parallel, from the truth perturbed by 1.5° and 0.2 mm (what
//                 surface ICP through segmentation leaves), the truth p00 cancellous labels;
//                 reading the scans included
//   hand_bench_reg CASE           (cases: --list)
//   hand_bench_reg export DIR     icp-pairs' problems and our results, for scripts/bench_open3d.py
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "bench_util.h"
#include "hand/core/log.h"
#include "hand/core/progress.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/phantom/phantom.h"
#include "hand/reg/register_pose.h"
#include "hand/rig/rig.h"
#include "surface_jitter.h"

using namespace hand;
namespace fs = std::filesystem;

namespace {

constexpr double kDeg = 180 / 3.14159265358979323846;

// $HAND_BENCH_REG_SUBJECT: an existing 12-pose phantom subject to use instead.
std::string subject() {
  phantom::PhantomOptions o;
  o.voxel_mm = 1.0;
  o.skin_facet_mm = 2.0;
  o.truth_skin_facet_mm = 3.0;
  return bench::cached_phantom("HAND_BENCH_REG_SUBJECT", o, "hand-bench-subject1-p12-skin2-tskin3");
}

struct Data {
  rig::Skeleton sk;
  std::vector<std::string> poses;               // p01..p11
  std::vector<TriMesh> neutral;                 // per bone
  std::vector<std::vector<TriMesh>> posed;      // per pose, per bone (jittered)
  rig::PoseTransforms truth;
};

Data load() {
  const std::string dir = subject();
  Data d;
  d.sk = rig::load_skeleton(dir + "/skeleton.json");
  d.truth = rig::load_transforms(dir + "/truth/transforms.json");
  auto meshes = [&](const std::string& pose, bool jitter) {
    std::vector<TriMesh> m;
    for (std::size_t b = 0; b < d.sk.bones.size(); ++b) {
      TriMesh x = io::read_mesh(dir + "/truth/bones/" + pose + "/cancellous/" + d.sk.bones[b].name + ".obj");
      m.push_back(jitter ? test::jittered(std::move(x), 0.3, static_cast<unsigned>(b * 131 + pose.back())) : x);
    }
    return m;
  };
  d.neutral = meshes("p00", false);
  for (const auto& [pose, bones] : d.truth.poses) {
    if (pose == "p00") continue;
    d.poses.push_back(pose);
    d.posed.push_back(meshes(pose, true));
  }
  return d;
}

void errors(const Eigen::Isometry3d& got, const Eigen::Isometry3d& want, const Eigen::Vector3d& c,
            double& rot_deg, double& trans_mm) {
  rot_deg = Eigen::AngleAxisd(got.linear().transpose() * want.linear()).angle() * kDeg;
  trans_mm = (got * c - want * c).norm();  // at the bone's centroid
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

std::string fmt(const char* f, double a, double b = 0, double c = 0, double e = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, e);
  return buf;
}

// The truth perturbed by `deg` about a random axis and `mm` in a random direction (per pair).
Eigen::Isometry3d perturbed(const Eigen::Isometry3d& T, const Eigen::Vector3d& c, double deg, double mm, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n;
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  Eigen::Isometry3d E = Eigen::Isometry3d::Identity();
  E.linear() = Eigen::AngleAxisd(deg / kDeg, axis).toRotationMatrix();
  const Eigen::Vector3d tc = T * c;  // rotate about the moved centroid
  E.translation() = tc - E.linear() * tc + mm * dir;
  return E * T;
}

void write_matrix(std::ofstream& f, const Eigen::Isometry3d& T) {
  f << "[";
  for (int r = 0; r < 4; ++r) {
    f << (r ? ", [" : "[");
    for (int k = 0; k < 4; ++k) f << (k ? ", " : "") << fmt("%.17g", T.matrix()(r, k));
    f << "]";
  }
  f << "]";
}

int run_pairs(const Data& d, const fs::path* export_dir) {
  std::vector<double> rot, trans, secs;
  std::ofstream index;
  if (export_dir) {
    fs::create_directories(*export_dir);
    index.open(*export_dir / "pairs.json");
    index << "[\n";
  }
  reg::IcpOptions o;
  // $HAND_BENCH_ICP_COARSE: IcpOptions::coarse_points for an A/B run (0: no coarse stage).
  if (const char* e = std::getenv("HAND_BENCH_ICP_COARSE")) o.coarse_points = std::atoi(e);
  int k = 0;
  Timer total;
  for (std::size_t p = 0; p < d.poses.size(); ++p)
    for (std::size_t b = 0; b < d.sk.bones.size(); ++b, ++k) {
      const std::string& name = d.sk.bones[b].name;
      const Eigen::Isometry3d& want = d.truth.poses.at(d.poses[p]).at(name);
      const Eigen::Vector3d c = d.neutral[b].V.colwise().mean().transpose();
      const Eigen::Isometry3d init = perturbed(want, c, 5, 2, 1000u + static_cast<unsigned>(k));
      // Timed with the target's kd-tree, as Open3D's registration_icp builds its own.
      Timer t;
      const reg::IcpTarget target(d.posed[p][b].V, d.posed[p][b].F);
      reg::IcpSummary s;
      const Eigen::Isometry3d got = reg::icp(d.neutral[b].V, target, init, o, &s);
      const double sec = t.seconds();
      double r, tr;
      errors(got, want, c, r, tr);
      rot.push_back(r);
      trans.push_back(tr);
      secs.push_back(sec);
      if (export_dir) {
        const std::string stem = fmt("pair%04.0f", k);
        std::ofstream src(*export_dir / (stem + "-source.xyz")), tgt(*export_dir / (stem + "-target.xyzn"));
        for (Eigen::Index i = 0; i < d.neutral[b].V.rows(); ++i)
          src << fmt("%.17g %.17g %.17g\n", d.neutral[b].V(i, 0), d.neutral[b].V(i, 1), d.neutral[b].V(i, 2));
        for (Eigen::Index i = 0; i < target.vertices().rows(); ++i)
          tgt << fmt("%.17g %.17g %.17g ", target.vertices()(i, 0), target.vertices()(i, 1), target.vertices()(i, 2))
              << fmt("%.17g %.17g %.17g\n", target.normals()(i, 0), target.normals()(i, 1), target.normals()(i, 2));
        index << (k ? ",\n" : "") << "{\"name\": \"" << d.poses[p] << "/" << name << "\", \"stem\": \"" << stem
              << "\", \"centroid\": [" << fmt("%.17g, %.17g, %.17g", c[0], c[1], c[2]) << "], \"init\": ";
        write_matrix(index, init);
        index << ", \"truth\": ";
        write_matrix(index, want);
        index << fmt(", \"ours\": {\"seconds\": %.9f, \"rot_deg\": %.9g, \"trans_mm\": %.9g, \"iterations\": %.0f}}",
                     sec, r, tr, s.iterations);
      }
    }
  if (export_dir) {
    index << "\n]\n";
    std::printf("exported %d pairs to %s (ICP alone: %.3f s)\n", k, export_dir->c_str(), total.seconds());
    return 0;
  }
  double sum = 0;
  for (double s : secs) sum += s;
  bench::report("icp-pairs", std::to_string(k) + " bone poses, 1 thread", sum,
                fmt("from 5 deg / 2 mm off: rotation error median %.4f, max %.4f deg; translation median %.4f mm, %.2f ms per pair",
                    median(rot), *std::max_element(rot.begin(), rot.end()), median(trans), 1000 * sum / k));
  return 0;
}

// Rotation and translation errors of every bone in every pose against the truth.
void all_errors(const Data& d, const std::vector<std::vector<reg::BoneRegistration>>& result,
                std::vector<double>& rot, std::vector<double>& trans) {
  for (std::size_t p = 0; p < d.poses.size(); ++p)
    for (std::size_t b = 0; b < d.sk.bones.size(); ++b) {
      double r, tr;
      errors(result[p][b].transform, d.truth.poses.at(d.poses[p]).at(d.sk.bones[b].name),
             d.neutral[b].V.colwise().mean().transpose(), r, tr);
      rot.push_back(r);
      trans.push_back(tr);
    }
}

int run_poses(const Data& d) {
  std::vector<std::vector<reg::BoneRegistration>> result(d.poses.size());
  Timer t;
  tbb::parallel_for(std::size_t(0), d.poses.size(), [&](std::size_t p) {
    result[p] = reg::register_pose(d.sk, d.neutral, d.posed[p]);
  });
  const double sec = t.seconds();
  std::vector<double> rot, trans;
  all_errors(d, result, rot, trans);
  bench::report("reg-12poses", std::to_string(rot.size()) + " bone poses (27 x 11)", sec,
                fmt("rotation error median %.4f, max %.3f deg; translation median %.4f mm", median(rot),
                    *std::max_element(rot.begin(), rot.end()), median(trans)));
  return 0;
}

// $HAND_BENCH_IMAGE_MAX_SIGMA, $HAND_BENCH_IMAGE_SIGNIFICANCE: the acceptance rule, for A/B runs.
reg::ImageRefineOptions image_options() {
  reg::ImageRefineOptions o;
  if (const char* e = std::getenv("HAND_BENCH_IMAGE_MAX_SIGMA")) o.max_sigma_deg = std::atof(e);
  if (const char* e = std::getenv("HAND_BENCH_IMAGE_SIGNIFICANCE")) o.significance = std::atof(e);
  return o;
}

int run_image(const Data& d) {
  const std::string dir = subject();
  std::vector<int> ids;
  for (const auto& b : d.sk.bones) ids.push_back(b.label);
  Timer t;
  const auto templates = reg::image_templates(io::read_volume(dir + "/mri/p00.nii.gz"),
                                              io::read_volume(dir + "/truth/seg/p00-cancellous.nii.gz"), ids);
  const double template_sec = t.seconds();
  std::vector<std::vector<reg::BoneRegistration>> result(d.poses.size());
  tbb::parallel_for(std::size_t(0), d.poses.size(), [&](std::size_t p) {
    auto& r = result[p];
    r.resize(d.sk.bones.size());
    for (std::size_t b = 0; b < r.size(); ++b) {
      r[b].present = true;
      r[b].summary.icp.status = reg::IcpStatus::Converged;
      r[b].transform = perturbed(d.truth.poses.at(d.poses[p]).at(d.sk.bones[b].name),
                                 d.neutral[b].V.colwise().mean().transpose(), 1.5, 0.2,
                                 5000u + static_cast<unsigned>(p * 64 + b));
    }
    reg::refine_pose(templates, io::read_volume(dir + "/mri/" + d.poses[p] + ".nii.gz"), r, image_options());
  });
  const double sec = t.seconds();
  std::vector<double> rot, trans;
  all_errors(d, result, rot, trans);
  int accepted = 0;
  for (const auto& pose : result)
    for (const auto& r : pose) accepted += r.image.accepted;
  // $HAND_BENCH_VERBOSE: the bone poses worse than 1 degree (or than its value in degrees,
  // when that is a positive number), to stderr.
  if (const char* v = std::getenv("HAND_BENCH_VERBOSE")) {
    const double worse = std::atof(v) > 0 ? std::atof(v) : 1.0;
    for (std::size_t p = 0, k = 0; p < d.poses.size(); ++p)
      for (std::size_t b = 0; b < d.sk.bones.size(); ++b, ++k)
        if (rot[k] > worse)
          std::fprintf(stderr, "%s/%s: %.2f deg, %d voxels, residual %.3f -> %.3f, sigma %.2f deg %s\n",
                       d.poses[p].c_str(), d.sk.bones[b].name.c_str(), rot[k], result[p][b].image.samples,
                       result[p][b].image.residual_initial, result[p][b].image.residual_final,
                       result[p][b].image.sigma_deg, result[p][b].image.message.c_str());
  }
  bench::report("reg-image", std::to_string(rot.size()) + " bone poses (27 x 11), 2 threads", sec,
                fmt("templates %.2f s; from 1.5 deg / 0.2 mm off: rotation error median %.4f, max %.3f deg; "
                    "translation median %.4f mm",
                    template_sec, median(rot), *std::max_element(rot.begin(), rot.end()), median(trans)) +
                    ", " + std::to_string(accepted) + " accepted");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const char* cases[] = {"reg-12poses", "icp-pairs", "reg-image"};
  if (argc < 2 || !std::strcmp(argv[1], "--list")) {
    for (const char* c : cases) std::printf("%s\n", c);
    return argc == 2 ? 0 : 1;
  }
  log::set_level(log::Level::Quiet);
  const std::string c = argv[1];
  if (c == "export" && argc == 3) {
    const fs::path dir = argv[2];
    return run_pairs(load(), &dir);
  }
  if (c == "reg-12poses") return run_poses(load());
  if (c == "icp-pairs") return run_pairs(load(), nullptr);
  if (c == "reg-image") return run_image(load());
  return 1;
}
