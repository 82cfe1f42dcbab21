#include "hand/rig/retarget.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "hand/core/error.h"
#include "hand/io/json.h"

using nlohmann::json;

namespace hand::rig {

// ---------------------------------------------------------------------------------------
// Leap JSON

namespace {

Eigen::Vector3d vec3(const json& obj, const char* key, const std::string& where) {
  if (!obj.contains(key)) throw Error(where, std::string("missing '") + key + "'");
  const json& v = obj.at(key);
  if (!v.is_array() || v.size() != 3)
    throw Error(where, std::string("'") + key + "' must be an array of 3 numbers");
  Eigen::Vector3d x;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number()) throw Error(where, std::string("'") + key + "' must hold numbers");
    x[i] = v[i].get<double>();
  }
  if (!x.allFinite()) throw Error(where, std::string("'") + key + "' is not finite");
  return x;
}

Eigen::Vector3d unit3(const json& obj, const char* key, const std::string& where) {
  const Eigen::Vector3d x = vec3(obj, key, where);
  if (x.norm() < 1e-6) throw Error(where, std::string("'") + key + "' is zero");
  return x.normalized();
}

int integer(const json& obj, const char* key, const std::string& where) {
  if (!obj.contains(key) || !obj.at(key).is_number_integer())
    throw Error(where, std::string("'") + key + "' must be an integer");
  return obj.at(key).get<int>();
}

const json& array_field(const json& obj, const char* key, const std::string& where) {
  const json& v = obj.at(key);
  if (!v.is_array()) throw Error(where, std::string("'") + key + "' must be an array");
  return v;
}

LeapHand parse_hand(const json& h, const std::string& where) {
  if (!h.is_object()) throw Error(where, "must be an object");
  LeapHand hand;
  hand.id = integer(h, "id", where);
  if (h.contains("type")) {
    if (!h.at("type").is_string()) throw Error(where, "'type' must be a string");
    hand.type = h.at("type").get<std::string>();
  }
  hand.palm_position = vec3(h, "palmPosition", where);
  hand.palm_normal = unit3(h, "palmNormal", where);
  hand.direction = unit3(h, "direction", where);
  if (hand.palm_normal.cross(hand.direction).norm() < 1e-3)
    throw Error(where, "'palmNormal' is parallel to 'direction'");
  return hand;
}

void parse_pointable(const json& p, std::vector<LeapHand>& hands, const std::string& where) {
  if (!p.is_object()) throw Error(where, "must be an object");
  if (p.contains("tool") && p.at("tool").is_boolean() && p.at("tool").get<bool>()) return;
  const int id = integer(p, "handId", where);
  auto hand =
      std::find_if(hands.begin(), hands.end(), [&](const LeapHand& h) { return h.id == id; });
  if (hand == hands.end()) return;  // a pointable of no listed hand (-1: untracked)
  const int type = integer(p, "type", where);
  if (type < 0 || type > 4) throw Error(where, "'type' must be 0 (thumb) .. 4 (pinky)");
  LeapFinger& f = hand->fingers[type];
  if (f.present)
    throw Error(where, "finger type " + std::to_string(type) + " given twice for hand " +
                           std::to_string(id));
  f.mcp = vec3(p, "mcpPosition", where);
  f.pip = vec3(p, "pipPosition", where);
  f.dip = vec3(p, "dipPosition", where);
  f.tip = vec3(p, "tipPosition", where);
  f.present = true;
}

}  // namespace

LeapRecording leap_from_json(const json& j, const std::string& what) {
  if (!j.is_object() || !j.contains("frames")) throw Error(what, "missing 'frames'");
  const json& frames = array_field(j, "frames", what);
  LeapRecording rec;
  rec.source = what;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string where = what + ": frame " + std::to_string(i);
    const json& fr = frames[i];
    if (!fr.is_object()) throw Error(where, "must be an object");
    LeapFrame frame;
    if (fr.contains("timestamp")) {
      if (!fr.at("timestamp").is_number()) throw Error(where, "'timestamp' must be a number");
      frame.timestamp_us = fr.at("timestamp").get<double>();
      if (!std::isfinite(frame.timestamp_us)) throw Error(where, "'timestamp' is not finite");
      frame.has_timestamp = true;
    }
    if (fr.contains("hands")) {
      const json& hands = array_field(fr, "hands", where);
      for (std::size_t h = 0; h < hands.size(); ++h) {
        frame.hands.push_back(parse_hand(hands[h], where + ": hand " + std::to_string(h)));
        for (std::size_t k = 0; k + 1 < frame.hands.size(); ++k)
          if (frame.hands[k].id == frame.hands.back().id)
            throw Error(where, "hand id " + std::to_string(frame.hands.back().id) + " twice");
      }
    }
    if (fr.contains("pointables")) {
      const json& ps = array_field(fr, "pointables", where);
      for (std::size_t p = 0; p < ps.size(); ++p)
        parse_pointable(ps[p], frame.hands, where + ": pointable " + std::to_string(p));
    }
    rec.frames.push_back(std::move(frame));
  }
  return rec;
}

LeapRecording load_leap(const std::string& path) {
  return leap_from_json(io::read_json(path), path);
}

// ---------------------------------------------------------------------------------------
// Palm frames

namespace {

const RigJoint& moving_joint(const Rig& rig, const std::string& name) {
  const int j = rig.joint_index(name);
  if (j < 0 || rig.joints[j].dofs == 0)
    throw Error("retarget", "the rig needs joint '" + name + "' with DOFs (default skeleton)");
  return rig.joints[j];
}

Eigen::Matrix3d frame_axes(const Eigen::Vector3d& r, const Eigen::Vector3d& y,
                           const Eigen::Vector3d& n) {
  Eigen::Matrix3d F;
  F.col(0) = r;
  F.col(1) = y;
  F.col(2) = n;
  return F;
}

// Leap's palm frame [r, y, n] (device frame); mirrored (det -1) for a left hand.
Eigen::Matrix3d leap_axes(const LeapHand& h) {
  const Eigen::Vector3d n = h.palm_normal;
  const Eigen::Vector3d y = (h.direction - h.direction.dot(n) * n).normalized();
  const Eigen::Vector3d r = h.type == "left" ? n.cross(y) : y.cross(n);
  return frame_axes(r, y, n);
}

}  // namespace

Rigid palm_frame(const Rig& rig) {
  Eigen::Vector3d o = Eigen::Vector3d::Zero();
  for (int k = 2; k <= 5; ++k) o += moving_joint(rig, "mp" + std::to_string(k)).center / 4.0;
  const Eigen::Vector3d base =
      0.5 * (moving_joint(rig, "cmc4").center + moving_joint(rig, "cmc5").center);
  const Eigen::Vector3d a = moving_joint(rig, "mp3").axis_a.normalized();
  const Eigen::Vector3d v = o - base;
  if (a.cross(v).norm() < 1e-6 * v.norm() || v.norm() < 1e-6)
    throw Error("retarget", "palm frame: the mp3 axis is parallel to the palm's long axis");
  const Eigen::Vector3d n = a.cross(v).normalized();
  Rigid F = Rigid::Identity();
  F.linear() = frame_axes(a, n.cross(a), n);
  F.translation() = o;
  return F;
}

// ---------------------------------------------------------------------------------------
// Retargeting

namespace {

// A Leap finger on the rig: the four points (base, two joints, tip) in neutral world
// coordinates, the bones carrying the three segments, the joints that move those bones.
struct FingerModel {
  std::array<Eigen::Vector3d, 4> P;
  std::array<std::string, 3> bones;
  std::array<int, 3> bone_index;
  std::vector<int> dofs;  // columns of the angle matrix
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::array<Eigen::Vector3d, 4> leap_points(const LeapFinger& f) {
  return {f.mcp, f.pip, f.dip, f.tip};
}

bool usable(const LeapFinger& f) {
  if (!f.present) return false;
  const auto p = leap_points(f);
  for (int s = 0; s < 3; ++s)
    if ((p[s + 1] - p[s]).norm() < 1e-3) return false;
  return true;
}

double angle_deg(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v)) * 180.0 / M_PI;
}

// One segment direction to fit in one frame.
struct SegmentGoal {
  int bone;
  Eigen::Vector3d u, goal;
};

void direction_errors(const std::vector<SegmentGoal>& goals, const std::vector<Rigid>& W,
                      double& rms, double& max) {
  double ss = 0;
  max = 0;
  for (const auto& g : goals) {
    const double e = angle_deg(W[g.bone].linear() * g.u, g.goal);
    ss += e * e;
    max = std::max(max, e);
  }
  rms = goals.empty() ? 0 : std::sqrt(ss / goals.size());
}

// Fills the frames where `known` is false by linear interpolation in t; ends held.
void bridge(const std::vector<double>& t, const std::vector<bool>& known,
            Eigen::Ref<Eigen::VectorXd> q) {
  const int n = static_cast<int>(t.size());
  int last = -1;
  for (int i = 0; i <= n; ++i) {
    if (i < n && !known[i]) continue;
    for (int m = last + 1; m < i; ++m) {
      if (last < 0 && i == n) break;  // never known: leave as is
      if (last < 0) q[m] = q[i];
      else if (i == n) q[m] = q[last];
      else q[m] = q[last] + (q[i] - q[last]) * (t[m] - t[last]) / (t[i] - t[last]);
    }
    last = i;
  }
}

Eigen::VectorXd gaussian_smooth(const std::vector<double>& t, const Eigen::VectorXd& q,
                                double sigma) {
  const int n = static_cast<int>(t.size());
  Eigen::VectorXd out(n);
  int lo = 0;
  for (int i = 0; i < n; ++i) {
    while (t[i] - t[lo] > 3 * sigma) ++lo;
    double sw = 0, s = 0;
    for (int j = lo; j < n && t[j] - t[i] <= 3 * sigma; ++j) {
      const double d = (t[j] - t[i]) / sigma;
      const double w = std::exp(-0.5 * d * d);
      sw += w;
      s += w * q[j];
    }
    out[i] = s / sw;
  }
  return out;
}

}  // namespace

RetargetSummary retarget_leap(const Skeleton& skeleton, const Rig& rig,
                              const LeapRecording& recording, const RetargetOptions& options,
                              std::vector<Angles>& frames, std::vector<double>& times_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string src = recording.source.empty() ? "Leap recording" : recording.source;
  const int nf = static_cast<int>(recording.frames.size());
  if (nf == 0) throw Error(src, "no frames");
  if (!(options.smoothing_sigma_s >= 0) || !(options.direction_weight >= 0) ||
      !(options.position_weight >= 0))
    throw Error("retarget options", "weights and smoothing must be non-negative");

  // Times.
  times_s.assign(nf, 0.0);
  const bool stamped = std::all_of(recording.frames.begin(), recording.frames.end(),
                                   [](const LeapFrame& f) { return f.has_timestamp; });
  if (!stamped && !(options.fps > 0))
    throw Error(src, "frames without timestamps; give a frame rate");
  for (int i = 0; i < nf; ++i) {
    times_s[i] = stamped ? 1e-6 * (recording.frames[i].timestamp_us -
                                   recording.frames[0].timestamp_us)
                         : i / options.fps;
    if (i > 0 && !(times_s[i] > times_s[i - 1]))
      throw Error(src, "frame " + std::to_string(i) + ": timestamps must increase");
  }

  // The chosen hand of every frame.
  std::vector<const LeapHand*> hands(nf, nullptr);
  for (int i = 0; i < nf; ++i)
    for (const LeapHand& h : recording.frames[i].hands)
      if ((options.hand_id < 0 || h.id == options.hand_id) &&
          (options.hand_type.empty() || h.type == options.hand_type)) {
        hands[i] = &h;
        break;
      }
  if (std::none_of(hands.begin(), hands.end(), [](const LeapHand* h) { return h != nullptr; }))
    throw Error(src, "no frame has the chosen hand");

  // The subject's fingers.
  std::vector<std::string> dof_names;
  std::vector<std::pair<double, double>> limits;
  std::map<std::string, int> dof_col;
  for (const Joint& j : skeleton.joints) {
    const int rj = rig.joint_index(j.name);
    if (rj < 0) throw Error("rig has no joint '" + j.name + "'");
    const RigJoint& r = rig.joints[rj];
    if (r.range_deg.rows() != static_cast<Eigen::Index>(r.dof_names.size()))
      throw Error("rig joint '" + j.name + "' has " + std::to_string(r.range_deg.rows()) +
                  " ranges for " + std::to_string(r.dof_names.size()) + " DOFs");
    for (std::size_t d = 0; d < r.dof_names.size(); ++d) {
      dof_col[r.dof_names[d]] = static_cast<int>(dof_names.size());
      dof_names.push_back(r.dof_names[d]);
      limits.emplace_back(r.range_deg(d, 0), r.range_deg(d, 1));
    }
  }
  std::array<FingerModel, 5> fingers;
  for (int f = 0; f < 5; ++f) {
    const std::string k = std::to_string(f + 1);
    const std::array<std::string, 3> joints =
        f == 0 ? std::array<std::string, 3>{"cmc1", "mp1", "dip1"}
               : std::array<std::string, 3>{"mp" + k, "pip" + k, "dip" + k};
    FingerModel& m = fingers[f];
    m.bones = f == 0 ? std::array<std::string, 3>{"mc1", "prox1", "dist1"}
                     : std::array<std::string, 3>{"prox" + k, "mid" + k, "dist" + k};
    for (int s = 0; s < 3; ++s) {
      const RigJoint& j = moving_joint(rig, joints[s]);
      m.P[s] = j.center;
      for (const auto& n : j.dof_names) {
        auto it = dof_col.find(n);
        if (it == dof_col.end())
          throw Error("retarget", "joint '" + joints[s] + "' is not in the skeleton");
        m.dofs.push_back(it->second);
      }
      m.bone_index[s] = skeleton.bone_index(m.bones[s]);
      if (m.bone_index[s] < 0)
        throw Error("retarget", "the skeleton has no bone '" + m.bones[s] + "'");
    }
  }
  // Per finger, medians over the frames: the Leap distal / middle ratio (for a tip the caller
  // did not give) and the subject / Leap finger length (for position targets).
  std::array<double, 5> scale;
  for (int f = 0; f < 5; ++f) {
    std::vector<double> ratio, length;
    for (int i = 0; i < nf; ++i)
      if (hands[i] && usable(hands[i]->fingers[f])) {
        const auto p = leap_points(hands[i]->fingers[f]);
        ratio.push_back((p[3] - p[2]).norm() / (p[2] - p[1]).norm());
        length.push_back((p[1] - p[0]).norm() + (p[2] - p[1]).norm() + (p[3] - p[2]).norm());
      }
    auto& P = fingers[f].P;
    auto tip = options.tips.find(fingers[f].bones[2]);
    P[3] = tip != options.tips.end()
               ? tip->second
               : Eigen::Vector3d(P[2] + (ratio.empty() ? 0.7 : median(ratio)) * (P[2] - P[1]));
    const double subject = (P[1] - P[0]).norm() + (P[2] - P[1]).norm() + (P[3] - P[2]).norm();
    scale[f] = length.empty() ? 1.0 : subject / median(length);
  }
  const Eigen::Matrix3d Fs = options.ik.root.linear() * palm_frame(rig).linear();
  const Rigid& root = options.ik.root;

  // Metacarpal joints with DOFs: their ray's MCP relative to the middle finger's.
  struct Knuckle {
    int leap_type;
    std::string bone;
    Eigen::Vector3d centre;
    double scale;
    std::vector<int> dofs;
  };
  std::vector<Knuckle> knuckles;
  const Eigen::Vector3d mp3 = moving_joint(rig, "mp3").center;
  for (int k = 2; k <= 5; ++k) {
    const int j = rig.joint_index("cmc" + std::to_string(k));
    if (k == 3 || j < 0 || rig.joints[j].dofs == 0 || options.knuckle_weight <= 0) continue;
    Knuckle kn{k - 1, rig.joints[j].child, moving_joint(rig, "mp" + std::to_string(k)).center, 1,
               {}};
    for (const auto& n : rig.joints[j].dof_names) {
      auto it = dof_col.find(n);
      if (it == dof_col.end())
        throw Error("retarget", "joint 'cmc" + std::to_string(k) + "' is not in the skeleton");
      kn.dofs.push_back(it->second);
    }
    std::vector<double> spacing;
    for (int i = 0; i < nf; ++i)
      if (hands[i] && hands[i]->fingers[2].present && hands[i]->fingers[k - 1].present)
        spacing.push_back((hands[i]->fingers[k - 1].mcp - hands[i]->fingers[2].mcp).norm());
    if (!spacing.empty() && median(spacing) > 1e-6)
      kn.scale = (kn.centre - mp3).norm() / median(spacing);
    knuckles.push_back(kn);
  }

  // Per-frame IK.
  const int nd = static_cast<int>(dof_names.size());
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(nf, nd);
  std::vector<std::vector<bool>> known(nd, std::vector<bool>(nf, false));
  std::vector<std::vector<SegmentGoal>> goals(nf);
  std::vector<bool> observed(nd, false);
  for (const auto& m : fingers)
    for (int d : m.dofs) observed[d] = true;
  for (const auto& kn : knuckles)
    for (int d : kn.dofs) observed[d] = true;
  RetargetSummary summary;
  summary.frames = nf;
  summary.per_frame.resize(nf);
  IkOptions ik = options.ik;
  Angles previous = options.start;
  int first_fitted = -1;
  for (int i = 0; i < nf && first_fitted < 0; ++i)
    if (hands[i]) first_fitted = i;
  double ik_ms = 0;
  for (int i = 0; i < nf; ++i) {
    RetargetFrame& fig = summary.per_frame[i];
    fig.time_s = times_s[i];
    const LeapHand* h = hands[i];
    std::vector<IkTarget> targets;
    if (h) {
      fig.hand = true;
      ++summary.fitted;
      const Eigen::Matrix3d M = Fs * leap_axes(*h).transpose();
      for (int f = 0; f < 5; ++f) {
        if (!usable(h->fingers[f])) {
          ++summary.missing_fingers;
          continue;
        }
        ++fig.fingers;
        const FingerModel& m = fingers[f];
        const auto p = leap_points(h->fingers[f]);
        for (int s = 0; s < 3; ++s) {
          const Eigen::Vector3d u = (m.P[s + 1] - m.P[s]).normalized();
          const Eigen::Vector3d g = (M * (p[s + 1] - p[s])).normalized();
          goals[i].push_back({m.bone_index[s], u, g});
          if (options.direction_weight > 0)
            targets.push_back(direction_target(m.bones[s], u, g, options.direction_weight));
          if (options.position_weight > 0)
            targets.push_back(point_target(m.bones[s], m.P[s + 1],
                                           root * m.P[0] + scale[f] * (M * (p[s + 1] - p[0])),
                                           options.position_weight));
        }
        for (int d : m.dofs) known[d][i] = true;
      }
      for (const Knuckle& kn : knuckles) {
        const LeapFinger& ray = h->fingers[kn.leap_type];
        const LeapFinger& middle = h->fingers[2];
        if (!ray.present || !middle.present) continue;
        targets.push_back(point_target(kn.bone, kn.centre,
                                       root * mp3 + kn.scale * (M * (ray.mcp - middle.mcp)),
                                       options.knuckle_weight));
        for (int d : kn.dofs) known[d][i] = true;
      }
      // DOFs no finger observes (CMC IV, V) follow the hand: held by the regulariser.
      for (int d = 0; d < nd; ++d)
        if (!observed[d]) known[d][i] = true;
    }
    Angles a = previous;
    if (!targets.empty()) {
      ik.prior = previous;
      IkSummary s = inverse_kinematics(skeleton, rig, targets, previous, ik, a);
      if (i == first_fitted) {
        // No previous frame: solve again regularised towards the first solution, which
        // removes the pull towards the start pose.
        ik.prior = a;
        const Angles first = a;
        const double seconds = s.seconds;
        s = inverse_kinematics(skeleton, rig, targets, first, ik, a);
        s.seconds += seconds;
      }
      fig.iterations = s.iterations;
      fig.ms = 1e3 * s.seconds;
      fig.max_position_error_mm = s.max_position_error_mm;
      ik_ms += fig.ms;
      if (!s.converged) ++summary.not_converged;
      const auto W = forward_kinematics(skeleton, rig, a, ik.root, ik.with_residuals);
      direction_errors(goals[i], W, fig.ik_rms_error_deg, fig.ik_max_error_deg);
    }
    for (int d = 0; d < nd; ++d) {
      auto it = a.find(dof_names[d]);
      Q(i, d) = it == a.end() ? 0.0 : it->second;
    }
    previous = a;
  }

  // Bridge, smooth, evaluate.
  for (int d = 0; d < nd; ++d) {
    bridge(times_s, known[d], Q.col(d));
    for (int i = 0; i < nf; ++i)
      if (!known[d][i]) summary.per_frame[i].bridged = true;
    if (options.smoothing_sigma_s > 0)
      Q.col(d) = gaussian_smooth(times_s, Q.col(d), options.smoothing_sigma_s);
    // Means of values inside the limits are inside them; this only removes round-off.
    for (int i = 0; i < nf; ++i) {
      Q(i, d) = std::clamp(Q(i, d), limits[d].first, limits[d].second);
      summary.at_limit += Q(i, d) == limits[d].first || Q(i, d) == limits[d].second;
    }
  }
  for (int i = 0; i < nf; ++i)
    if (!hands[i]) summary.frames_without_hand.push_back(i);
  frames.assign(nf, Angles{});
  double sum_rms = 0, sum_ik = 0;
  for (int i = 0; i < nf; ++i) {
    for (int d = 0; d < nd; ++d) frames[i][dof_names[d]] = Q(i, d);
    RetargetFrame& fig = summary.per_frame[i];
    if (!fig.hand) continue;
    const auto W = forward_kinematics(skeleton, rig, frames[i], ik.root, ik.with_residuals);
    direction_errors(goals[i], W, fig.rms_error_deg, fig.max_error_deg);
    sum_rms += fig.rms_error_deg;
    sum_ik += fig.ik_rms_error_deg;
    summary.max_error_deg = std::max(summary.max_error_deg, fig.max_error_deg);
  }
  summary.mean_rms_error_deg = sum_rms / summary.fitted;
  summary.mean_ik_rms_error_deg = sum_ik / summary.fitted;
  summary.mean_ik_ms = ik_ms / summary.fitted;
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace hand::rig
