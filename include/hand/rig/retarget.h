#pragma once
// Real recorded motion onto the rig: Leap Motion JSON frames (finger joint positions) fitted
// by inverse kinematics per frame, bridged where the hand or a finger was not tracked, and
// smoothed over time.
#include <Eigen/Core>
#include <array>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "hand/rig/ik.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::rig {

/// One Leap finger (Leap v2 skeletal model), positions in the device frame (mm). Leap models
/// the thumb with a zero-length metacarpal, so for the thumb (type 0) `mcp` is the anatomical
/// CMC joint, `pip` the MP joint and `dip` the IP joint; for the other fingers the names are
/// anatomical.
struct LeapFinger {
  bool present = false;
  Eigen::Vector3d mcp = Eigen::Vector3d::Zero(), pip = Eigen::Vector3d::Zero(),
                  dip = Eigen::Vector3d::Zero(), tip = Eigen::Vector3d::Zero();
};

struct LeapHand {
  int id = 0;
  std::string type;  ///< "right", "left" or "" (absent)
  Eigen::Vector3d palm_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d palm_normal = -Eigen::Vector3d::UnitY();  ///< unit, out of the palm
  Eigen::Vector3d direction = -Eigen::Vector3d::UnitZ();    ///< unit, palm towards fingers
  std::array<LeapFinger, 5> fingers;                        ///< by type: 0 thumb .. 4 pinky
};

struct LeapFrame {
  bool has_timestamp = false;
  double timestamp_us = 0;  ///< Leap timestamps are microseconds
  std::vector<LeapHand> hands;
};

struct LeapRecording {
  std::string source;  ///< file name, for messages
  std::vector<LeapFrame> frames;
};

/// {"frames": [{"timestamp": us, "hands": [{"id", "type", "palmPosition", "palmNormal",
/// "direction", ...}], "pointables": [{"handId", "type" 0..4, "mcpPosition", "pipPosition",
/// "dipPosition", "tipPosition", "tool", ...}]}]} (leapjs-playback, decoded). A frame without
/// "hands" has no hand; pointables with "tool": true, or whose handId matches no hand of the
/// frame, are skipped. Throws hand::Error "WHAT: frame N: ..." for a missing or malformed
/// field, non-finite or wrong-length vectors, a zero palm normal or direction, a finger type
/// outside 0..4 or given twice for one hand, duplicate hand ids in a frame.
LeapRecording leap_from_json(const nlohmann::json& j, const std::string& what);
/// Reads and parses a file; errors name the file.
LeapRecording load_leap(const std::string& path);

/// The subject's palm frame from the rig, neutral world: origin o = mean of the centres of
/// mp2..mp5; a = the mp3 flexion axis (radial for a right hand, since positive flexion is
/// palmar); v = o - mean(centre of cmc4, centre of cmc5) (proximal to distal across the palm);
/// palmar normal n = normalize(a x v); radial r = a; distal y = n x r. Columns [r, y, n]
/// (right-handed). Leap's palm frame is built the same way from palmNormal (n), direction (y)
/// and r = y x n (right hand; a left hand gets r = n x y, so that it is mirrored onto the
/// right-hand rig).
/// Throws hand::Error when the rig lacks mp2..mp5, cmc4, cmc5 (default skeleton names).
Rigid palm_frame(const Rig& rig);

struct RetargetOptions {
  int hand_id = -1;       ///< Leap hand id to follow; -1: the first hand of each frame
  std::string hand_type;  ///< "right" or "left" to use only such hands; "": any
  double fps = 0;         ///< frame rate when the file has no timestamps (then required)
  /// Each finger segment (thumb: metacarpal, proximal, distal; fingers: proximal, middle,
  /// distal) as a kDirection target: the segment's neutral direction on its bone (from joint
  /// centre to joint centre, the last to the tip) turns to the Leap segment direction mapped
  /// by F_subject F_leap^T (palm frames above). Scale-free.
  double direction_weight = 1;
  /// Optional kPoint targets: each joint after a finger's base at
  ///   P0 + s_f F_subject F_leap^T (p_leap - p0_leap),
  /// P0 the base's neutral centre, s_f = subject / Leap finger length (median over frames).
  /// 0: directions only (they do not depend on how the palm origins correspond).
  double position_weight = 0;
  /// CMC IV and V (and any metacarpal joint with DOFs): the segment directions cannot tell
  /// them from MP flexion (nearly parallel axes), so the MCP of each such ray is a kPoint
  /// target (on its metacarpal) at C_mp3 + s_k F_subject F_leap^T (mcp_k - mcp_3), relative
  /// to the middle finger's MCP (CMC III is fixed), s_k = |C_mpk - C_mp3| / Leap's (median).
  double knuckle_weight = 1;
  /// Neutral tip points of the distal bones (FingertipPad::tip); a distal bone without one
  /// gets its tip at the DIP centre plus the middle segment times the Leap distal / middle
  /// length ratio (median over frames). Used by position targets only: the distal direction
  /// is the middle segment's when no tip is given.
  std::map<std::string, Eigen::Vector3d> tips;
  /// Gaussian smoothing of every angle over time (sigma, seconds; 0: none). The weighted
  /// means stay inside the joint limits.
  double smoothing_sigma_s = 0.02;
  Angles start;  ///< first-frame start and regulariser (missing: 0)
  IkOptions ik;  ///< each frame starts at and is regularised towards the previous frame
};

struct RetargetFrame {
  double time_s = 0;
  bool hand = false;             ///< the chosen hand was in the frame
  int fingers = 0;               ///< fingers present and fitted
  bool bridged = false;          ///< some DOF of this frame comes from interpolation
  double ik_rms_error_deg = 0;   ///< RMS angle of the segment directions after the IK
  double ik_max_error_deg = 0;   ///< largest one
  double rms_error_deg = 0;      ///< the same for the output (bridged, smoothed) angles
  double max_error_deg = 0;
  double max_position_error_mm = 0;  ///< position targets after the IK (0 without)
  int iterations = 0;
  double ms = 0;                 ///< IK time
};

struct RetargetSummary {
  int frames = 0;
  int fitted = 0;                       ///< frames with the chosen hand
  std::vector<int> frames_without_hand; ///< bridged by interpolation (ends held)
  int missing_fingers = 0;              ///< frame-finger pairs bridged (hand present)
  int at_limit = 0;                     ///< output values on a joint limit (frame-DOF pairs)
  int not_converged = 0;                ///< IK solves that hit the iteration limit
  double mean_rms_error_deg = 0;        ///< output angles, over frames with a hand
  double max_error_deg = 0;             ///< output angles, over frames with a hand
  double mean_ik_rms_error_deg = 0;     ///< raw IK, over frames with a hand
  double mean_ik_ms = 0;
  std::vector<RetargetFrame> per_frame;
  double seconds = 0;
};

/// Per frame: the chosen hand's palm frame and finger segments, mapped into the subject's
/// palm frame, fitted by inverse_kinematics (warm-started and regularised towards the previous
/// frame). Then, per DOF, frames where its finger (or the whole hand) was missing are filled
/// by linear interpolation in time between the nearest fitted frames (leading and trailing
/// ones held), and every DOF is smoothed with a Gaussian of sigma smoothing_sigma_s:
///   q~(t_i) = sum_j w_ij q(t_j) / sum_j w_ij,  w_ij = exp(-(t_i - t_j)^2 / (2 sigma^2))
/// over |t_i - t_j| <= 3 sigma.
/// @param[out] frames  one Angles per recorded frame, every DOF inside its limits
/// @param[out] times_s per frame: timestamp minus the first one (s), or i / fps
/// Throws hand::Error for an empty recording, no frame with the chosen hand, missing
/// timestamps without fps, timestamps that do not increase, or a rig without the default
/// skeleton's finger joints (cmc1, mp1-5, pip2-5, dip1-5).
RetargetSummary retarget_leap(const Skeleton& skeleton, const Rig& rig,
                              const LeapRecording& recording, const RetargetOptions& options,
                              std::vector<Angles>& frames, std::vector<double>& times_s);

}  // namespace hand::rig
