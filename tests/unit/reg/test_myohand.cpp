// Real bone shapes (MyoHand, ../shared/data/myohand: adult right-hand bones from the OpenSim
// MoBL-ARMS model) where the phantom's are idealised: hreg's per-bone registration and hrig's
// fit on real anatomy. A rig is built from the bones' geometry (hrig's naive construction),
// the bones are posed by it, the posed meshes' vertices are slid along their surfaces (no
// exact correspondences, as with meshes made separately in each pose), and registration and
// fitting must recover the motion. Skipped when the data are absent.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "hand/io/json.h"
#include "hand/io/mesh_io.h"
#include "hand/phantom/phantom.h"
#include "hand/reg/register_pose.h"
#include "hand/rig/fit.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "surface_jitter.h"
#include "test_util.h"

using namespace hand;

namespace {

constexpr double kDeg = 180 / 3.14159265358979323846;

struct Hand {
  rig::Skeleton sk = rig::default_skeleton();
  std::vector<TriMesh> bones;  // skeleton order, neutral, mm
};

// The 27 bones assembled into the hand frame by placement.json.
const Hand* myohand() {
  static const Hand* hand = [] {
    const std::string dir = test::data_dir();
    if (dir.empty() || !std::filesystem::exists(dir + "/myohand/placement.json")) return static_cast<Hand*>(nullptr);
    auto* h = new Hand;
    h->bones.resize(h->sk.bones.size());
    const nlohmann::json p = io::read_json(dir + "/myohand/placement.json");
    for (const auto& [myo, b] : p["bones"].items()) {
      const int k = h->sk.bone_index(phantom::myohand_bone_name(myo));
      if (k < 0) throw Error(myo, "no such bone in the skeleton");
      TriMesh m = io::read_mesh(dir + "/myohand/" + b["file"].get<std::string>());
      Eigen::Matrix4d T;
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) T(r, c) = b["to_hand_frame"][r][c].get<double>();
      const double s = b["scale_to_mm"].get<double>();
      m.V = ((s * m.V) * T.topLeftCorner<3, 3>().transpose()).rowwise() + T.topRightCorner<3, 1>().transpose();
      h->bones[k] = std::move(m);
    }
    return static_cast<Hand*>(h);
  }();
  return hand;
}

// Angles spread over every DOF's range (fraction in [0, 1] of the way from min to max).
rig::Angles angles_at(const rig::Skeleton& sk, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.1, 0.8);
  rig::Angles q;
  for (const auto& j : sk.joints)
    for (const auto& d : j.dofs) q[d.name] = d.min_deg + u(rng) * (d.max_deg - d.min_deg);
  return q;
}

struct Posed {
  rig::Rig rig;
  rig::PoseTransforms truth;
  std::vector<std::vector<TriMesh>> meshes;  // per pose (p01..), per bone, jittered
  std::vector<std::string> poses;
};

// A geometric rig (hrig's naive construction on the neutral bones), 11 random poses of it
// with a small whole-hand motion each, and every posed bone resampled along its surface.
const Posed& posed() {
  static const Posed P = [] {
    const Hand& h = *myohand();
    Posed P;
    std::vector<Eigen::MatrixXd> V;
    for (const auto& b : h.bones) V.push_back(b.V);
    const rig::BoneGeometry g = rig::bone_geometry(V);
    rig::PoseTransforms still;
    for (const char* pose : {"p00", "p01", "p02", "p03"})
      for (const auto& b : h.sk.bones) still.poses[pose][b.name] = rig::Rigid::Identity();
    P.rig = rig::naive_rig(h.sk, still, g);
    std::mt19937 rng(7);
    for (const auto& b : h.sk.bones) P.truth.poses["p00"][b.name] = rig::Rigid::Identity();
    for (int p = 1; p <= 11; ++p) {
      const std::string pose = std::string(p < 10 ? "p0" : "p") + std::to_string(p);
      rig::Rigid root = rig::Rigid::Identity();
      root.linear() = rig::axis_rotation(Eigen::Vector3d(0.3, 1, 0.2).normalized(), 2.0 + p % 3);
      root.translation() = Eigen::Vector3d(1.5, -2, 1) * (p % 4) * 0.5;
      const auto W = rig::forward_kinematics(h.sk, P.rig, angles_at(h.sk, rng), root);
      std::vector<TriMesh> m;
      for (std::size_t b = 0; b < h.sk.bones.size(); ++b) {
        P.truth.poses[pose][h.sk.bones[b].name] = W[b];
        TriMesh x = h.bones[b];
        x.V = (x.V * W[b].linear().transpose()).rowwise() + W[b].translation().transpose();
        m.push_back(test::jittered(std::move(x), 0.3, static_cast<unsigned>(p * 101 + b)));
      }
      P.meshes.push_back(std::move(m));
      P.poses.push_back(pose);
    }
    return P;
  }();
  return P;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

TEST(MyoHand, TheBonesAssembleIntoAHand) {
  const Hand* h = myohand();
  if (!h) GTEST_SKIP() << "no ../shared/data/myohand";
  for (std::size_t b = 0; b < h->bones.size(); ++b) EXPECT_GT(h->bones[b].F.rows(), 1000) << h->sk.bones[b].name;
  // Adult sizes: the third metacarpal is 55-75 mm long (its largest extent).
  const TriMesh& mc3 = h->bones[h->sk.bone_index("mc3")];
  const double len = (mc3.V.colwise().maxCoeff() - mc3.V.colwise().minCoeff()).maxCoeff();
  EXPECT_GT(len, 55);
  EXPECT_LT(len, 75);
}

// Real bones are asymmetric enough for ICP to pin every rotation, from the parent chain out to
// a fist-like spread of poses, with no exact correspondences.
TEST(MyoHand, RegistrationRecoversEveryBonesMotion) {
  if (!myohand()) GTEST_SKIP() << "no ../shared/data/myohand";
  const Hand& h = *myohand();
  const Posed& P = posed();
  std::vector<double> rot, trans;
  for (std::size_t p = 0; p < P.poses.size(); ++p) {
    const auto r = reg::register_pose(h.sk, h.bones, P.meshes[p]);
    for (std::size_t b = 0; b < h.sk.bones.size(); ++b) {
      const rig::Rigid& want = P.truth.poses.at(P.poses[p]).at(h.sk.bones[b].name);
      rot.push_back(Eigen::AngleAxisd(r[b].transform.linear().transpose() * want.linear()).angle() * kDeg);
      const Eigen::Vector3d c = h.bones[b].V.colwise().mean().transpose();
      trans.push_back((r[b].transform * c - want * c).norm());
    }
  }
  const double worst = *std::max_element(rot.begin(), rot.end());
  std::printf("MyoHand registration: rotation median %.4f, max %.4f deg; translation median %.4f mm\n",
              median(rot), worst, median(trans));
  EXPECT_LT(median(rot), 0.05);
  EXPECT_LT(worst, 0.5);
  EXPECT_LT(median(trans), 0.01);
}

// hrig fit on the registered motion of real bones recovers the rig that made it.
TEST(MyoHand, RigFitOnRegisteredMotionRecoversTheRig) {
  if (!myohand()) GTEST_SKIP() << "no ../shared/data/myohand";
  const Hand& h = *myohand();
  const Posed& P = posed();
  rig::PoseTransforms measured;
  for (const auto& b : h.sk.bones) measured.poses["p00"][b.name] = rig::Rigid::Identity();
  for (std::size_t p = 0; p < P.poses.size(); ++p) {
    const auto r = reg::register_pose(h.sk, h.bones, P.meshes[p]);
    for (std::size_t b = 0; b < h.sk.bones.size(); ++b) measured.poses[P.poses[p]][h.sk.bones[b].name] = r[b].transform;
  }
  std::vector<Eigen::MatrixXd> V;
  for (const auto& b : h.bones) V.push_back(b.V);
  const rig::Rig fit = rig::fit_rig(h.sk, measured, rig::bone_geometry(V));
  double worst_axis = 0, worst_centre = 0;
  for (const auto& j : P.rig.joints) {
    if (j.dofs == 0) continue;
    const rig::RigJoint& f = fit.joints[fit.joint_index(j.name)];
    auto angle = [](const Eigen::Vector3d& u, const Eigen::Vector3d& v) { return std::atan2(u.cross(v).norm(), u.dot(v)) * kDeg; };
    worst_axis = std::max(worst_axis, angle(f.axis_a, j.axis_a));
    if (j.dofs == 2) worst_axis = std::max(worst_axis, angle(f.axis_b, j.axis_b));
    const Eigen::Vector3d d = f.center - j.center;
    worst_centre = std::max(worst_centre, j.dofs == 1 ? (d - d.dot(j.axis_a) * j.axis_a).norm() : d.norm());
  }
  std::printf("MyoHand rig fit: worst axis %.4f deg, worst centre %.4f mm\n", worst_axis, worst_centre);
  // The targets through the whole pipeline: axes within 1°, centres within 0.3 mm.
  EXPECT_LT(worst_axis, 1.0);
  EXPECT_LT(worst_centre, 0.3);
}
