#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>

#include "hand/core/error.h"
#include "hand/io/json.h"
#include "hand/rig/retarget.h"
#include "hand_fixture.h"
#include "test_util.h"

using namespace hand;
using nlohmann::json;

namespace {

constexpr double kFps = 100;

// Smooth motion of every finger DOF inside the middle of its range; CMC IV and V, which no
// Leap finger observes, stay at 0.
std::vector<rig::Angles> trajectory(const rig::Rig& r, int frames) {
  std::vector<rig::Angles> out(frames);
  int k = 0;
  for (const auto& j : r.joints) {
    for (int d = 0; d < j.dofs; ++d, ++k) {
      const double lo = j.range_deg(d, 0), hi = j.range_deg(d, 1);
      const bool cmc45 = j.name == "cmc4" || j.name == "cmc5";
      for (int f = 0; f < frames; ++f)
        out[f][j.dof_names[d]] =
            cmc45 ? 0.0
                  : 0.5 * (lo + hi) +
                        0.3 * (hi - lo) * std::sin(2 * M_PI * (0.7 + 0.1 * k) * f / kFps + k);
    }
  }
  return out;
}

Eigen::Vector3d centre(const rig::Rig& r, const std::string& joint) {
  return r.joints[r.joint_index(joint)].center;
}

json vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// A Leap recording of the test hand moving through `angles`: the device frame is the
// subject's world moved by T; the thumb's "mcp" is its CMC joint (Leap's zero-length thumb
// metacarpal). The tip lies on the middle segment's line, 0.7 of it beyond the DIP.
// skip(frame, finger) drops a finger, finger -1 the whole hand.
json leap_recording(const test::TestHand& h, const std::vector<rig::Angles>& angles,
                    const std::function<bool(int, int)>& skip = {}) {
  const Eigen::Isometry3d T = Eigen::Translation3d(20, 180, -30) *
                              Eigen::AngleAxisd(1.8, Eigen::Vector3d(1, -2, 0.5).normalized());
  const rig::Rigid palm = rig::palm_frame(h.rig);
  json frames = json::array();
  for (std::size_t i = 0; i < angles.size(); ++i) {
    const auto W = rig::forward_kinematics(h.skeleton, h.rig, angles[i]);
    json fr = {{"id", i}, {"timestamp", 5000000 + static_cast<long long>(i * 1e6 / kFps)},
               {"hands", json::array()}, {"pointables", json::array()}};
    const int f_ = static_cast<int>(i);
    if (skip && skip(f_, -1)) {
      frames.push_back(fr);
      continue;
    }
    fr["hands"].push_back({{"id", 7},
                           {"type", "right"},
                           {"palmPosition", vec(T * palm.translation())},
                           {"palmNormal", vec(T.linear() * palm.linear().col(2))},
                           {"direction", vec(T.linear() * palm.linear().col(1))}});
    for (int f = 0; f < 5; ++f) {
      if (skip && skip(f_, f)) continue;
      const std::string k = std::to_string(f + 1);
      const std::vector<std::string> joints =
          f == 0 ? std::vector<std::string>{"cmc1", "mp1", "dip1"}
                 : std::vector<std::string>{"mp" + k, "pip" + k, "dip" + k};
      const std::vector<std::string> bones =
          f == 0 ? std::vector<std::string>{"mc1", "prox1", "dist1"}
                 : std::vector<std::string>{"prox" + k, "mid" + k, "dist" + k};
      Eigen::Vector3d P[4] = {centre(h.rig, joints[0]), centre(h.rig, joints[1]),
                              centre(h.rig, joints[2]), Eigen::Vector3d::Zero()};
      P[3] = P[2] + 0.7 * (P[2] - P[1]);
      auto world = [&](int s, int p) {
        return T * (W[h.skeleton.bone_index(bones[s])] * P[p]);
      };
      fr["pointables"].push_back({{"handId", 7},
                                  {"type", f},
                                  {"tool", false},
                                  {"mcpPosition", vec(world(0, 0))},
                                  {"pipPosition", vec(world(0, 1))},
                                  {"dipPosition", vec(world(1, 2))},
                                  {"tipPosition", vec(world(2, 3))}});
    }
    frames.push_back(fr);
  }
  return {{"frames", frames}};
}

double max_angle_error(const std::vector<rig::Angles>& a, const std::vector<rig::Angles>& b,
                       const std::set<int>& only = {}) {
  double e = 0;
  for (std::size_t f = 0; f < a.size(); ++f) {
    if (!only.empty() && !only.count(static_cast<int>(f))) continue;
    for (const auto& [n, v] : b[f]) e = std::max(e, std::abs(a[f].at(n) - v));
  }
  return e;
}

void expect_within_limits(const rig::Rig& r, const std::vector<rig::Angles>& frames) {
  int outside = 0;
  for (const auto& a : frames)
    for (const auto& j : r.joints)
      for (int d = 0; d < j.dofs; ++d) {
        const double q = a.at(j.dof_names[d]);
        outside += !(q >= j.range_deg(d, 0) && q <= j.range_deg(d, 1));
      }
  EXPECT_EQ(outside, 0);
}

}  // namespace

TEST(Retarget, RecoversKnownAnglesFromASyntheticRecording) {
  const test::TestHand h = test::make_test_hand(false);
  const auto truth = trajectory(h.rig, 60);
  const rig::LeapRecording rec = rig::leap_from_json(leap_recording(h, truth), "synthetic");
  rig::RetargetOptions o;
  o.smoothing_sigma_s = 0;
  o.ik.with_residuals = false;
  std::vector<rig::Angles> frames;
  std::vector<double> t;
  const rig::RetargetSummary s = rig::retarget_leap(h.skeleton, h.rig, rec, o, frames, t);
  ASSERT_EQ(frames.size(), truth.size());
  const double e = max_angle_error(frames, truth);
  std::cout << "[ Retarget ] synthetic: worst angle error " << e << " deg, fit "
            << s.mean_rms_error_deg << " deg RMS, " << s.mean_ik_ms << " ms per frame\n";
  EXPECT_LT(e, 0.05);
}

TEST(Retarget, TimestampsComeFromTheFileElseFromTheFrameRate) {
  const test::TestHand h = test::make_test_hand(false);
  json j = leap_recording(h, trajectory(h.rig, 5));
  std::vector<rig::Angles> frames;
  std::vector<double> t;
  rig::retarget_leap(h.skeleton, h.rig, rig::leap_from_json(j, "a"), {}, frames, t);
  EXPECT_NEAR(t[4], 0.04, 1e-9);
  for (auto& fr : j["frames"]) fr.erase("timestamp");
  const rig::LeapRecording rec = rig::leap_from_json(j, "b.json");
  test::expect_error([&] { rig::retarget_leap(h.skeleton, h.rig, rec, {}, frames, t); },
                     {"b.json", "frame rate"});
  rig::RetargetOptions o;
  o.fps = 50;
  rig::retarget_leap(h.skeleton, h.rig, rec, o, frames, t);
  EXPECT_DOUBLE_EQ(t[4], 0.08);
}

TEST(Retarget, FramesWithoutTheHandOrAFingerAreBridged) {
  const test::TestHand h = test::make_test_hand(false);
  const auto truth = trajectory(h.rig, 40);
  // No hand in frames 0-2 and 15-19; no index finger in frames 25-29.
  auto skip = [](int f, int finger) {
    if (finger < 0) return f <= 2 || (f >= 15 && f <= 19);
    return finger == 1 && f >= 25 && f <= 29;
  };
  rig::RetargetOptions o;
  o.smoothing_sigma_s = 0;
  o.ik.with_residuals = false;
  std::vector<rig::Angles> frames;
  std::vector<double> t;
  const rig::RetargetSummary s = rig::retarget_leap(
      h.skeleton, h.rig, rig::leap_from_json(leap_recording(h, truth, skip), "gaps"), o, frames, t);
  EXPECT_EQ(s.frames_without_hand, (std::vector<int>{0, 1, 2, 15, 16, 17, 18, 19}));
  EXPECT_EQ(s.missing_fingers, 5);
  // Leading frames hold the first fitted one; a gap is the straight line across it.
  for (int f = 0; f <= 2; ++f)
    EXPECT_NEAR(frames[f].at("pip3_flex"), truth[3].at("pip3_flex"), 0.05);
  for (int f = 15; f <= 19; ++f) {
    const double u = (f - 14) / 6.0;
    for (const char* n : {"mp2_flex", "dip4_flex"})
      EXPECT_NEAR(frames[f].at(n), (1 - u) * truth[14].at(n) + u * truth[20].at(n), 0.05) << n;
  }
  // The index finger's DOFs are bridged across 25-29; the other fingers still follow the data.
  const double u = 3 / 6.0;
  EXPECT_NEAR(frames[27].at("pip2_flex"),
              (1 - u) * truth[24].at("pip2_flex") + u * truth[30].at("pip2_flex"), 0.05);
  EXPECT_NEAR(frames[27].at("pip3_flex"), truth[27].at("pip3_flex"), 0.05);
  EXPECT_TRUE(s.per_frame[27].bridged);
  EXPECT_FALSE(s.per_frame[10].bridged);
}

TEST(Retarget, SmoothingKeepsEveryFrameInsideTheLimits) {
  const test::TestHand h = test::make_test_hand();
  auto truth = trajectory(h.rig, 50);
  for (auto& a : truth) a["pip2_flex"] = 110;  // at the upper limit throughout
  rig::RetargetOptions o;
  o.smoothing_sigma_s = 0.05;
  std::vector<rig::Angles> frames;
  std::vector<double> t;
  rig::retarget_leap(h.skeleton, h.rig, rig::leap_from_json(leap_recording(h, truth), "x"), o,
                     frames, t);
  expect_within_limits(h.rig, frames);
}

TEST(Retarget, RealRecordingsStayInsideTheLimitsWithAReportedFitError) {
  const std::string dir = test::data_dir();
  if (dir.empty()) GTEST_SKIP() << "no shared data folder";
  const test::TestHand h = test::make_test_hand();
  for (const char* name : {"pinch.json", "HandSplay-110fps.json"}) {
    const std::string path = dir + "/leap/" + name;
    std::vector<rig::Angles> frames;
    std::vector<double> t;
    const rig::RetargetSummary s =
        rig::retarget_leap(h.skeleton, h.rig, rig::load_leap(path), {}, frames, t);
    std::cout << "[ Retarget ] " << name << ": " << s.frames << " frames over " << t.back()
              << " s, " << s.frames_without_hand.size() << " without the hand, "
              << s.missing_fingers << " fingers bridged; fit " << s.mean_ik_rms_error_deg
              << " deg RMS (IK), " << s.mean_rms_error_deg << " deg RMS smoothed, worst "
              << s.max_error_deg << " deg; " << s.mean_ik_ms << " ms per frame, "
              << s.not_converged << " not converged, " << s.at_limit << " values on a limit\n";
    ASSERT_EQ(frames.size(), static_cast<std::size_t>(s.frames));
    expect_within_limits(h.rig, frames);
    EXPECT_TRUE(std::isfinite(s.mean_rms_error_deg));
    // Leap's hand model and ours differ in proportions and axes; beyond 10 degrees RMS the
    // mapping of the palm frames or of a finger would be wrong.
    EXPECT_LT(s.mean_rms_error_deg, 10.0) << name;
  }
}

TEST(Retarget, MalformedInputThrowsNamingTheFile) {
  test::TempDir dir;
  const test::TestHand h = test::make_test_hand(false);
  const json good = leap_recording(h, trajectory(h.rig, 2));
  auto check = [&](const std::string& text, const std::vector<std::string>& words) {
    const std::string path = dir / "bad.json";
    test::write_bytes(path, text);
    std::vector<std::string> all = {path};
    all.insert(all.end(), words.begin(), words.end());
    test::expect_error([&] { rig::load_leap(path); }, all);
  };
  check("{\"frames\": [", {});
  check("{\"hands\": []}", {"frames"});
  json j = good;
  j["frames"][1]["hands"][0]["palmPosition"] = {1, 2};
  check(j.dump(), {"frame 1", "hand 0", "palmPosition"});
  j = good;
  j["frames"][0]["pointables"][2]["type"] = 7;
  check(j.dump(), {"frame 0", "pointable 2", "type"});
  j = good;
  j["frames"][0]["hands"][0]["palmNormal"] = {0, 0, 0};
  check(j.dump(), {"palmNormal", "zero"});
  j = good;
  j["frames"][1]["pointables"][0]["tipPosition"] = "here";
  check(j.dump(), {"frame 1", "tipPosition"});
  j = good;
  j["frames"][0]["pointables"][1]["type"] = 0;
  check(j.dump(), {"twice"});
}

TEST(Retarget, RecordingWithoutTheChosenHandThrows) {
  const test::TestHand h = test::make_test_hand(false);
  const auto rec = rig::leap_from_json(leap_recording(h, trajectory(h.rig, 3)), "rec.json");
  rig::RetargetOptions o;
  o.hand_type = "left";
  std::vector<rig::Angles> frames;
  std::vector<double> t;
  test::expect_error([&] { rig::retarget_leap(h.skeleton, h.rig, rec, o, frames, t); },
                     {"rec.json", "no frame has the chosen hand"});
}
