#pragma once
// How far a fitted rig's joints lie from a reference rig's (hphantom's truth/rig.json, or the
// same fit on the exact transforms).
#include <string>
#include <vector>

#include "hand/rig/rig.h"

namespace hand::rig {

struct JointDifference {
  std::string joint;
  double axis_deg = 0;   ///< angle between the axes (2 DOF: the larger of the two)
  double centre_mm = 0;  ///< see compare_rigs
};

struct RigDifference {
  std::vector<JointDifference> joints;  ///< in the reference's joint order
  double max_axis_deg = 0, max_centre_mm = 0;
};

/// Axis and centre differences of `fit` against `reference`, for every joint with DOFs that
/// both have with the same DOF count. 1 DOF: the centre's distance from the reference axis
/// line \f$ |d - (d \cdot a) a| \f$, d = c_fit - c_ref (the centre along the axis is a
/// convention, not a measurement); 2 DOF: \f$ |d| \f$.
RigDifference compare_rigs(const Rig& fit, const Rig& reference);

}  // namespace hand::rig
