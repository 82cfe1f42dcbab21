#pragma once
// Joint-angle animations (anim/*.csv in DESIGN.md) and the operations that make and check
// them: reading and writing, clamping to the range of motion, and joint sweeps.
#include <string>
#include <vector>

#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"

namespace hand::rig {

/// Frames of joint angles. anim/*.csv: one column per DOF name (degrees), one row per frame;
/// optional leading columns "pose" or "frame" (a row label) and "time" (seconds).
/// truth/angles.csv and rig/angles.csv are animations with a "pose" column.
struct Animation {
  std::vector<std::string> labels;  ///< per frame, or empty
  std::vector<double> times;        ///< per frame, or empty
  std::vector<Angles> frames;
};

/// Reads an animation CSV. Throws hand::Error naming the file for a column that is neither a
/// DOF of the skeleton nor pose/frame/time, a duplicate column, a non-numeric or non-finite
/// angle, or no DOF column at all. DOFs without a column are 0 in every frame.
Animation read_animation(const std::string& path, const Skeleton& skeleton);
/// Writes every DOF of the skeleton (in skeleton order), with "pose" labels and "time" when
/// the animation has them. Numbers at round-trip precision.
void write_animation(const std::string& path, const Skeleton& skeleton, const Animation& anim);

/// The animation at `fps` from its first to its last time (both included when the span is a
/// whole number of frames), each DOF interpolated linearly in time; labels are dropped.
/// Throws hand::Error when the animation has no times, times that decrease, or fps <= 0.
Animation resample(const Animation& anim, double fps);

/// Clamps every angle of `angles` to its joint's range in the rig (rig.range_deg); returns
/// one line per clamped DOF ("mp2_flex 120 -> 90"). DOFs the rig does not have are left
/// alone and reported as "unknown DOF NAME" lines.
std::vector<std::string> clamp_to_range(const Rig& rig, Angles& angles);

/// The frames of a sweep of one joint over its range of motion (rig.range_deg) at `step_deg`,
/// every other DOF at 0: 1 DOF from min to max (both included); 2 DOF the full grid of both
/// DOFs' samples (first DOF slowest). For the hull of a joint's swept bones (htet).
/// Throws hand::Error for an unknown or 0-DOF joint or a step that is not positive.
std::vector<Angles> sweep_joint(const Rig& rig, const std::string& joint, double step_deg);

}  // namespace hand::rig
