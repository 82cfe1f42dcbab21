// Unit checks of the phantom's anatomy, truth rig, poses and imaging (private headers).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "anatomy.h"
#include "hand/core/error.h"
#include "hand/io/mesh_io.h"
#include "hand/io/volume_io.h"
#include "hand/mesh/implicit_mesh.h"
#include "hand/mesh/voxelize.h"
#include "hand/phantom/phantom.h"
#include "hand/rig/rig.h"
#include "poses.h"
#include "raster.h"
#include "scene.h"
#include "skin.h"
#include "hand/mesh/mesh_stats.h"
#include "test_util.h"

using namespace hand;
using namespace hand::phantom;

namespace {
const Anatomy& anatomy() {
  static const Anatomy A = build_anatomy(rig::default_skeleton());
  return A;
}
}  // namespace

TEST(PhantomRig, ResidualsAxesAndCentresAsSpecified) {
  const Anatomy& A = anatomy();
  rig::Rig rig = build_truth_rig(A, 1);
  ASSERT_EQ(rig.joints.size(), 19u);
  for (const auto& j : rig.joints) {
    if (j.dofs == 0) continue;
    // Axes off every coordinate axis by more than 2 degrees.
    EXPECT_LT(j.axis_a.cwiseAbs().maxCoeff(), std::cos(2.0 * M_PI / 180)) << j.name;
    if (j.dofs == 2) {
      EXPECT_NEAR(j.axis_a.dot(j.axis_b), 0.0, 1e-12) << j.name;
    }
    // Centre inside the parent's head (long bones) or inside the carpal.
    const BoneShape& parent = A.bones[A.skeleton.bone_index(j.parent)];
    Eigen::Vector3d local = parent.to_world.inverse() * j.center;
    EXPECT_LT(parent.outer(local), -1.0) << j.name;
    // Residuals over the range: 0.2-0.5 mm and 1-2 degrees at their largest.
    const rig::ResidualExtent x = rig::residual_extent(j, j.range_deg);
    const double max_t = x.mm, max_r = x.deg;
    // ... and zero at the neutral pose.
    const rig::ResidualExtent at_zero = rig::residual_extent(j, Eigen::MatrixX2d::Zero(j.dofs, 2), 2);
    EXPECT_LT(at_zero.mm + at_zero.deg, 1e-12) << j.name;
    EXPECT_GE(max_t, 0.2) << j.name;
    EXPECT_LE(max_t, 0.5) << j.name;
    EXPECT_GE(max_r, 1.0) << j.name;
    EXPECT_LE(max_r, 2.0) << j.name;
  }
}

TEST(PhantomPoses, SampleEveryDofsRange) {
  rig::Skeleton s = rig::default_skeleton();
  std::vector<PoseSpec> poses = builtin_poses();
  ASSERT_EQ(poses.size(), 12u);
  EXPECT_TRUE(poses[0].angles.empty());
  for (const auto& j : s.joints)
    for (const auto& d : j.dofs) {
      std::vector<double> v;
      for (const auto& p : poses) v.push_back(p.angles.count(d.name) ? p.angles.at(d.name) : 0.0);
      std::sort(v.begin(), v.end());
      v.erase(std::unique(v.begin(), v.end()), v.end());
      EXPECT_GE(v.size(), 3u) << d.name;
      EXPECT_GE((v.back() - v.front()) / (d.max_deg - d.min_deg), 0.5) << d.name;
    }
  for (std::size_t p = 0; p < poses.size(); ++p) check_pose_angles(s, poses[p].angles, pose_name(p));
}

TEST(PhantomAnatomy, BonesNeverInterpenetrateInAnyPose) {
  const Anatomy& A = anatomy();
  rig::Rig rig = build_truth_rig(A, 1);
  // Surface samples of every bone: its truth mesh at a coarse facet size.
  std::vector<Eigen::MatrixXd> samples(A.bones.size());
  mesh::ImplicitMeshOptions mo;
  mo.facet_size_mm = 1.0;
  for (std::size_t b = 0; b < A.bones.size(); ++b) {
    const BoneShape& bone = A.bones[b];
    auto box = bone.local_box();
    samples[b] = mesh::mesh_implicit([&](const Eigen::Vector3d& p) { return bone.outer(p); }, box.center(),
                                     0.5 * box.diagonal().norm() + 1.5, mo)
                     .V;
  }
  std::vector<PoseSpec> poses = builtin_poses();
  for (std::size_t p = 0; p < poses.size(); ++p) {
    std::vector<rig::Rigid> T = rig::forward_kinematics(A.skeleton, rig, poses[p].angles, root_motion(p, 1));
    Scene scene(A, T);
    double closest = 1e9;
    std::string pair;
    for (std::size_t a = 0; a < A.bones.size(); ++a)
      for (std::size_t b = 0; b < A.bones.size(); ++b) {
        if (a == b || !scene.bone_box(a).intersects(scene.bone_box(b))) continue;
        for (int i = 0; i < samples[a].rows(); ++i) {
          Eigen::Vector3d w = T[a] * (A.bones[a].to_world * Eigen::Vector3d(samples[a].row(i)));
          double f = scene.bone_outer(b, w);
          if (f < closest) closest = f, pair = A.bones[a].name + "/" + A.bones[b].name;
        }
      }
    EXPECT_GT(closest, 0.3) << pose_name(p) << ": " << pair;
  }
}

TEST(PhantomImaging, TissueIntensitiesNoiseAndBias) {
  const Anatomy& A = anatomy();
  std::vector<rig::Rigid> T(A.bones.size(), rig::Rigid::Identity());
  Scene scene(A, T);
  Volume grid = pose_grid(scene, 1.0, Eigen::Matrix3d::Identity());
  std::vector<int> labels;
  for (const auto& b : A.skeleton.bones) labels.push_back(b.label);

  RasterOptions o;
  o.noise = 0.03;
  o.bias = 0.0;
  PoseImages img = rasterise(scene, grid, labels, o);
  const double sigma = 0.03 * tissue_intensity(kFat);
  // Interior voxels (all 6 neighbours of the same tissue): no partial volume.
  for (int t : {kFat, kMuscle, kCancellous, kSkin}) {
    double sum = 0, sum2 = 0;
    std::size_t n = 0;
    for (int k = 1; k + 1 < grid.dims.z(); ++k)
      for (int j = 1; j + 1 < grid.dims.y(); ++j)
        for (int i = 1; i + 1 < grid.dims.x(); ++i) {
          if (img.tissue.at(i, j, k) != t) continue;
          if (img.tissue.at(i - 1, j, k) != t || img.tissue.at(i + 1, j, k) != t ||
              img.tissue.at(i, j - 1, k) != t || img.tissue.at(i, j + 1, k) != t ||
              img.tissue.at(i, j, k - 1) != t || img.tissue.at(i, j, k + 1) != t)
            continue;
          double v = img.mri.at(i, j, k);
          sum += v;
          sum2 += v * v;
          ++n;
        }
    ASSERT_GT(n, 100u) << tissue_name(t);
    double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    EXPECT_NEAR(mean, tissue_intensity(t), 4 * sigma / std::sqrt(n) + 2.0) << tissue_name(t);
    EXPECT_NEAR(sd, sigma, 0.1 * sigma) << tissue_name(t);
  }
  // Cortical bone about as dark as tendon, cancellous close to fat (the paper's contrast).
  EXPECT_LT(std::abs(tissue_intensity(kCortical) - tissue_intensity(kTendon)), 0.05 * tissue_intensity(kFat));
  EXPECT_LT(std::abs(tissue_intensity(kCancellous) - tissue_intensity(kFat)), 0.15 * tissue_intensity(kFat));

  // Bias alone: fat varies by about ±bias, smoothly.
  o.noise = 0.0;
  o.bias = 0.2;
  PoseImages biased = rasterise(scene, grid, labels, o);
  std::vector<double> ratio;
  for (std::size_t v = 0; v < grid.size(); ++v)
    if (img.tissue.data[v] == kFat && std::abs(img.mri.data[v] - 1000.f) < 5 * sigma)
      ratio.push_back(biased.mri.data[v] / tissue_intensity(kFat));
  std::sort(ratio.begin(), ratio.end());
  ASSERT_GT(ratio.size(), 1000u);
  double lo = ratio[ratio.size() / 100], hi = ratio[ratio.size() * 99 / 100];
  EXPECT_GE(lo, 1 - 0.2 - 1e-6);
  EXPECT_LE(hi, 1 + 0.2 + 1e-6);
  EXPECT_GT(hi - lo, 0.05);  // a field over a 20 cm hand at 18-32 cm wavelengths
  EXPECT_GT(img.supersampled_fraction, 0.01);
}

TEST(PhantomAnatomy, SkinOfEveryPoseIsMeshedClosed) {
  // Regression: the spread hand (p09) once gave an empty truth skin, the refinement having
  // found no facet among too few initial points.
  const Anatomy& A = anatomy();
  rig::Rig rig = build_truth_rig(A, 1);
  std::vector<PoseSpec> poses = builtin_poses();
  for (int p : {1, 9}) {
    Scene scene(A, rig::forward_kinematics(A.skeleton, rig, poses[p].angles, root_motion(p, 1)));
    TriMesh skin = mesh_skin(scene, 1.2);
    mesh::MeshStats st = mesh::mesh_stats(skin.V, skin.F);
    EXPECT_GT(st.faces, 20000) << pose_name(p);
    EXPECT_TRUE(st.closed) << pose_name(p);
    EXPECT_EQ(st.components, 1) << pose_name(p);
  }
}

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST(PhantomDeterminism, SameSeedSameBytesAndObliqueWorldFrame) {
  test::TempDir dir;
  PhantomOptions o;
  o.voxel_mm = 2.0;
  o.poses = 2;
  o.bone_facet_mm = 1.0;
  o.skin_facet_mm = 2.0;
  o.truth_skin_facet_mm = 3.0;
  o.oblique_deg = 25;
  rig::Skeleton s = rig::default_skeleton();
  make_phantom(dir / "a", s, o);
  make_phantom(dir / "b", s, o);
  EXPECT_THROW(make_phantom(dir / "a", s, o), Error);  // exists, no replace
  o.seed = 2;
  make_phantom(dir / "c", s, o);
  std::size_t files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path() / "a")) {
    if (!e.is_regular_file()) continue;
    auto rel = std::filesystem::relative(e.path(), dir.path() / "a");
    ASSERT_EQ(slurp(e.path()), slurp(dir.path() / "b" / rel)) << rel;
    ++files;
  }
  EXPECT_GT(files, 100u);
  EXPECT_NE(slurp(dir.path() / "a/mri/p01.nii.gz"), slurp(dir.path() / "c/mri/p01.nii.gz"));

  // Oblique grid: the direction is tilted and the truth meshes still land on their labels.
  Volume labels = io::read_volume(dir / "a/truth/seg/p01-full.nii.gz");
  EXPECT_LT(labels.direction(2, 2), std::cos(10 * M_PI / 180));
  Volume vox = labels;
  std::fill(vox.data.begin(), vox.data.end(), 0.f);
  for (const auto& b : s.bones)
    mesh::voxelize(io::read_mesh(dir / ("a/truth/bones/p01/full/" + b.name + ".obj")), vox,
                   static_cast<float>(b.label));
  std::size_t agree = 0, sum = 0;
  for (std::size_t v = 0; v < labels.size(); ++v) {
    agree += labels.data[v] > 0 && labels.data[v] == vox.data[v];
    sum += (labels.data[v] > 0) + (vox.data[v] > 0);
  }
  EXPECT_GT(2.0 * agree / sum, 0.9);  // 2 mm voxels: coarse, but far from a misplaced frame
}

TEST(PhantomAnatomy, EveryBoneShapePinsItsRotation) {
  // Point-to-plane ICP on a bone's cancellous surface: a small rotation ω (about the surface
  // centroid) with the best translation moves the surface along its normals by an RMS of
  // lever·|ω|, lever² the smallest eigenvalue of the rotational Schur complement of
  // H = Σ a_f [c_f × n_f; n_f][c_f × n_f; n_f]^T over the faces, divided by the area. A
  // half turn about a principal axis must not map the surface onto itself either.
  const Anatomy& A = anatomy();
  mesh::ImplicitMeshOptions mo;
  mo.facet_size_mm = 0.7;
  double worst_lever = 1e9, worst_flip = 1e9;
  std::string worst_lever_bone, worst_flip_bone;
  for (const BoneShape& bone : A.bones) {
    auto f = [&](const Eigen::Vector3d& p) { return bone.cancellous(p); };
    auto box = bone.local_box();
    TriMesh m = mesh::mesh_implicit(f, box.center(), 0.5 * box.diagonal().norm() + 1.5, mo);
    const int nf = static_cast<int>(m.F.rows());
    Eigen::MatrixXd C(nf, 3), N(nf, 3);
    Eigen::VectorXd a(nf);
    for (int i = 0; i < nf; ++i) {
      Eigen::Vector3d p0 = m.V.row(m.F(i, 0)), p1 = m.V.row(m.F(i, 1)), p2 = m.V.row(m.F(i, 2));
      Eigen::Vector3d n = (p1 - p0).cross(p2 - p0);
      a[i] = 0.5 * n.norm();
      N.row(i) = n.normalized();
      C.row(i) = (p0 + p1 + p2) / 3;
    }
    const double area = a.sum();
    Eigen::Vector3d c0 = (C.transpose() * a) / area;
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int i = 0; i < nf; ++i) {
      Eigen::Vector3d r = C.row(i).transpose() - c0, n = N.row(i).transpose();
      Eigen::Matrix<double, 6, 1> J;
      J << r.cross(n), n;
      H += a[i] * J * J.transpose();
      cov += a[i] * r * r.transpose();
    }
    Eigen::Matrix3d S = H.topLeftCorner<3, 3>() -
                        H.topRightCorner<3, 3>() * H.bottomRightCorner<3, 3>().inverse() *
                            H.bottomLeftCorner<3, 3>();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
    const double lever = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / area);
    Eigen::Vector3d weak = es.eigenvectors().col(0);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pa(cov);
    double flip = 1e9;
    for (int k = 0; k < 3; ++k) {
      Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI, pa.eigenvectors().col(k)).toRotationMatrix();
      double s2 = 0;
      for (int i = 0; i < nf; ++i) {
        double v = f(c0 + R * (C.row(i).transpose() - c0));
        s2 += a[i] * v * v;
      }
      flip = std::min(flip, std::sqrt(s2 / area));
    }
    std::printf("%-10s area %6.0f mm², lever %.2f mm (weakest about local %+.2f %+.2f %+.2f), "
                "half-turn residual %.2f mm\n",
                bone.name.c_str(), area, lever, weak.x(), weak.y(), weak.z(), flip);
    if (lever < worst_lever) worst_lever = lever, worst_lever_bone = bone.name;
    if (flip < worst_flip) worst_flip = flip, worst_flip_bone = bone.name;
  }
  std::printf("weakest lever %.2f mm (%s), smallest half-turn residual %.2f mm (%s)\n", worst_lever,
              worst_lever_bone.c_str(), worst_flip, worst_flip_bone.c_str());
  // Measured: 0.34 mm (pisiform), 0.09 mm (capitate); the symmetric bones before gave 0.06 mm
  // (spheres: the meshing noise) and 0.03 mm (every bone: a half turn mapped it onto itself).
  EXPECT_GE(worst_lever, 0.3);
  EXPECT_GE(worst_flip, 0.07);
}
