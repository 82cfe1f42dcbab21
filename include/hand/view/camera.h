#pragma once
// Cameras of hview's pictures: the anatomical views of a hand, fitted to what is shown, and
// camera files (--camera FILE.json).
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

#include "hand/rig/rig.h"

namespace hand::view {

/// A pinhole camera as VTK's: the eye at `position` looks at `focal_point`, `view_up` is up in
/// the picture; `view_angle_deg` is the vertical field of view. parallel_scale > 0 makes it
/// orthographic with half the picture's height that many mm.
struct Camera {
  Eigen::Vector3d position{0, 0, 1};
  Eigen::Vector3d focal_point{0, 0, 0};
  Eigen::Vector3d view_up{0, 1, 0};
  double view_angle_deg = 25;
  double parallel_scale = 0;
};

/// The hand's anatomical directions (unit, orthogonal) in the world frame.
struct HandFrame {
  Eigen::Vector3d distal = Eigen::Vector3d::UnitY();  ///< wrist -> fingertips
  Eigen::Vector3d dorsal = Eigen::Vector3d::UnitZ();  ///< palm -> back of the hand
  Eigen::Vector3d ulnar = Eigen::Vector3d::UnitX();   ///< thumb side -> little finger side
};

/// The frame of a rig's hand: distal from the MP II-V centres to the PIP II-V centres, dorsal
/// against the direction MP III flexion moves the finger, ulnar from MP II towards MP V. The
/// world axes of hphantom's subjects (x ulnar, y distal, z dorsal) when the rig lacks these
/// joints.
HandFrame hand_frame(const rig::Rig& rig);

/// Where the camera looks from. Palm and Back face the palm and the back of the hand, Radial
/// and Ulnar look at the thumb side and the little-finger side, Side is a three-quarter view
/// from the dorsal-radial side.
enum class View { Palm, Back, Side, Radial, Ulnar };

/// "palm" "back" "side" "radial" "ulnar"; false for anything else.
bool parse_view(const std::string& name, View& view);
const char* view_name(View view);

/// The camera of `view` that shows all `points` (#P by 3, mm) in a picture of width/height
/// `aspect` with `margin` (a fraction of the picture) left free on every side, their extent
/// across the view centred. Fingers point up; in a landscape picture (aspect > 1.15) of a hand
/// longer than wide they point right instead, so that the hand fills the picture.
Camera fit_camera(View view, const HandFrame& frame, const Eigen::MatrixXd& points, double aspect,
                  double view_angle_deg = 25, double margin = 0.04);

/// fit_camera for any direction `eye_direction` (from the scene towards the eye).
Camera fit_camera_along(const Eigen::Vector3d& eye_direction, const HandFrame& frame, const Eigen::MatrixXd& points,
                        double aspect, double view_angle_deg = 25, double margin = 0.04);

/// {"position": [x, y, z], "focal_point": [...], "view_up": [...], "view_angle_deg": 25,
///  "parallel_scale": 0}; the last two optional.
nlohmann::json camera_to_json(const Camera& camera);
/// Throws hand::Error naming `what` for a missing or non-finite vector, a position at the focal
/// point, a view_up along the view direction, or an angle outside (0, 180).
Camera camera_from_json(const nlohmann::json& j, const std::string& what);
Camera load_camera(const std::string& path);

}  // namespace hand::view
