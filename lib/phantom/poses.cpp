#include "poses.h"

#include <cmath>

#include "hand/core/error.h"
#include "raster.h"

namespace hand::phantom {

std::vector<PoseSpec> builtin_poses() {
  // Together these sample every DOF's range of share/skeleton.json (degrees; flexion and
  // radial abduction positive). Angles not named are 0.
  std::vector<PoseSpec> P;
  auto fingers = [](rig::Angles& a, double mp, double pip, double dip) {
    for (int f = 2; f <= 5; ++f) {
      std::string s = std::to_string(f);
      a["mp" + s + "_flex"] = mp;
      a["pip" + s + "_flex"] = pip;
      a["dip" + s + "_flex"] = dip;
    }
  };
  P.push_back({"neutral spread hand", {}});
  {
    rig::Angles a;
    fingers(a, 85, 100, 65);
    a["cmc4_flex"] = 10;
    a["cmc5_flex"] = 18;
    a["cmc1_flex"] = 20;
    a["cmc1_abd"] = 35;
    a["mp1_flex"] = 45;
    a["dip1_flex"] = 50;
    P.push_back({"fist", a});
  }
  {
    rig::Angles a;
    fingers(a, 45, 55, 30);
    a["cmc4_flex"] = 5;
    a["cmc5_flex"] = 8;
    a["cmc1_flex"] = 15;
    a["mp1_flex"] = 20;
    a["dip1_flex"] = 20;
    P.push_back({"partial fist", a});
  }
  // Thumb reaching towards each finger in turn; the finger bends to meet it. With the fist,
  // the hook and the spread hand, CMC I's flexion and abduction (and MP I's) are varied
  // independently, not along one diagonal: samples on a line in the (flexion, abduction) plane
  // leave the two axes unidentifiable once residuals are present (the 12-pose fit on truth
  // transforms put cmc1's axes 7.3° off the truth rig; now 0.9°).
  const double opp[4][8] = {// cmc1 flex, abd, mp1 flex, abd, ip, finger mp, pip, dip
                            {35, 10, 20, 10, 25, 40, 45, 20},
                            {15, 50, 35, -5, 30, 45, 50, 25},
                            {45, 30, 45, 15, 35, 50, 55, 30},
                            {30, 60, 25, 0, 40, 55, 60, 35}};
  for (int f = 2; f <= 5; ++f) {
    const double* o = opp[f - 2];
    rig::Angles a;
    a["cmc1_flex"] = o[0];
    a["cmc1_abd"] = o[1];
    a["mp1_flex"] = o[2];
    a["mp1_abd"] = o[3];
    a["dip1_flex"] = o[4];
    std::string s = std::to_string(f);
    a["mp" + s + "_flex"] = o[5];
    a["pip" + s + "_flex"] = o[6];
    a["dip" + s + "_flex"] = o[7];
    if (f == 4) a["cmc4_flex"] = 8;
    if (f == 5) a["cmc5_flex"] = 20;
    P.push_back({"thumb opposing finger " + s, a});
  }
  {
    rig::Angles a;
    fingers(a, 80, 0, 0);
    a["mp1_flex"] = 55;
    a["mp1_abd"] = -8;
    a["cmc4_flex"] = 12;
    a["cmc5_flex"] = 22;
    P.push_back({"fingers bent at MP only", a});
  }
  {
    rig::Angles a;
    fingers(a, 0, 95, 75);
    a["dip1_flex"] = 75;
    P.push_back({"fingers bent at PIP and DIP only", a});
  }
  {
    rig::Angles a;
    fingers(a, -15, 0, 0);
    a["mp2_abd"] = 18;
    a["mp3_abd"] = 11;
    a["mp4_abd"] = -12;
    a["mp5_abd"] = -25;
    a["cmc1_flex"] = -10;
    a["cmc1_abd"] = 45;
    a["mp1_abd"] = 12;
    P.push_back({"fingers spread (abduction), slight hyperextension", a});
  }
  {
    rig::Angles a;
    fingers(a, -20, -5, -10);
    a["mp2_abd"] = -8;
    a["mp4_abd"] = 8;
    a["mp5_abd"] = 10;
    a["cmc1_flex"] = -15;
    a["cmc1_abd"] = -10;
    a["mp1_flex"] = -10;
    a["mp1_abd"] = -10;
    a["dip1_flex"] = -20;
    a["cmc4_flex"] = -5;
    a["cmc5_flex"] = -5;
    P.push_back({"fingers together (adduction), hyperextended", a});
  }
  {
    rig::Angles a;
    fingers(a, 0, 110, 80);
    a["mp2_flex"] = -10;
    a["pip2_flex"] = 0;
    a["dip2_flex"] = 0;
    a["mp3_abd"] = -10;
    a["mp4_abd"] = -10;
    a["mp5_abd"] = -15;
    a["cmc1_flex"] = 20;
    a["cmc1_abd"] = 30;
    a["mp1_flex"] = 60;
    a["mp1_abd"] = 8;
    a["dip1_flex"] = 80;
    a["cmc4_flex"] = 15;
    a["cmc5_flex"] = 25;
    P.push_back({"hook grip with the index pointing", a});
  }
  return P;
}

Eigen::Isometry3d root_motion(int pose, std::uint64_t seed) {
  // Each pose lies in its own mold: the whole hand is moved a little between scans.
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (pose == 0) return T;
  auto u = [&](int k) {
    return ((mix64(seed * 977 + pose * 131 + k) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
  };
  Eigen::Vector3d axis(u(0) - 0.5, u(1) - 0.5, u(2) - 0.5);
  double angle = (1.5 + 2.5 * u(3)) * M_PI / 180.0;
  Eigen::Vector3d shift(u(4) - 0.5, u(5) - 0.5, u(6) - 0.5);
  T.linear() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  T.translation() = shift.normalized() * (1.0 + 3.0 * u(7));
  return T;
}

rig::PoseTransforms pose_transforms(const rig::Skeleton& skeleton, const rig::Rig& rig,
                                    const std::vector<PoseSpec>& poses, std::uint64_t seed) {
  rig::PoseTransforms out;
  for (std::size_t p = 0; p < poses.size(); ++p) {
    const int pose = static_cast<int>(p);
    const std::vector<rig::Rigid> T = rig::forward_kinematics(skeleton, rig, poses[p].angles, root_motion(pose, seed));
    auto& bones = out.poses[pose_name(pose)];
    for (std::size_t b = 0; b < skeleton.bones.size(); ++b) bones[skeleton.bones[b].name] = T[b];
  }
  return out;
}

void check_pose_angles(const rig::Skeleton& skeleton, const rig::Angles& angles, const std::string& what) {
  for (const auto& [name, value] : angles) {
    bool found = false;
    for (const auto& j : skeleton.joints)
      for (const auto& d : j.dofs)
        if (d.name == name) {
          found = true;
          if (value < d.min_deg - 1e-9 || value > d.max_deg + 1e-9)
            throw Error(what, "DOF '" + name + "' = " + std::to_string(value) +
                                  "° is outside its range of motion");
        }
    if (!found) throw Error(what, "the skeleton has no DOF '" + name + "'");
  }
}

}  // namespace hand::phantom
