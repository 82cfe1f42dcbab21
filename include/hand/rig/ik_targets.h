#pragma once
// IK target files for hrig ik --targets.
#include <string>
#include <vector>

#include "hand/rig/ik.h"

namespace hand::rig {

/// One frame of targets.
struct IkFrame {
  double time = 0;  ///< seconds
  std::vector<IkTarget> targets;
};

/// Reads {"frames": [{"time": s, "targets": [{"finger": "dist2", "position": [x, y, z],
/// "normal": [x, y, z]}]}]}: per frame the pad point of each named distal bone goes to
/// `position` (world mm) and, when given, its pad normal to `normal` (a point_target and a
/// direction_target). A frame without "time" is at its index. Throws hand::Error naming the
/// file, frame and target for a missing or non-finite value, a zero normal or a finger with no
/// pad in `pads`.
std::vector<IkFrame> read_ik_targets(const std::string& path, const std::vector<FingertipPad>& pads);

}  // namespace hand::rig
