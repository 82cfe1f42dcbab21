#include "hand/view/camera.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "hand/core/error.h"
#include "hand/io/json.h"

namespace hand::view {
namespace {

// The centre of a rig joint by name, when the rig has it with DOFs.
bool joint_centre(const rig::Rig& rig, const std::string& name, Eigen::Vector3d& c) {
  const int j = rig.joint_index(name);
  if (j < 0 || rig.joints[j].dofs == 0) return false;
  c = rig.joints[j].center;
  return true;
}

bool mean_centre(const rig::Rig& rig, const char* prefix, Eigen::Vector3d& mean) {
  mean.setZero();
  for (int f = 2; f <= 5; ++f) {
    Eigen::Vector3d c;
    if (!joint_centre(rig, prefix + std::to_string(f), c)) return false;
    mean += c / 4.0;
  }
  return true;
}

Eigen::Vector3d read_vector(const nlohmann::json& j, const char* key, const std::string& what) {
  if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3)
    throw Error(what, std::string("'") + key + "' must be an array of 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    if (!j[key][i].is_number()) throw Error(what, std::string("'") + key + "' must be an array of 3 numbers");
    v[i] = j[key][i].get<double>();
  }
  if (!v.allFinite()) throw Error(what, std::string("'") + key + "' is not finite");
  return v;
}

}  // namespace

HandFrame hand_frame(const rig::Rig& rig) {
  HandFrame f;
  Eigen::Vector3d mp, pip, mp2, mp5, mp3;
  if (!mean_centre(rig, "mp", mp) || !mean_centre(rig, "pip", pip) || !joint_centre(rig, "mp2", mp2) ||
      !joint_centre(rig, "mp5", mp5) || !joint_centre(rig, "mp3", mp3) || (pip - mp).norm() < 1e-6)
    return f;
  const rig::RigJoint& j = rig.joints[rig.joint_index("mp3")];
  Eigen::Vector3d p3;
  if (!joint_centre(rig, "pip3", p3)) p3 = pip;
  f.distal = (pip - mp).normalized();
  // Flexion (positive angles) moves the finger palmar: a x (p - c) for a small rotation.
  Eigen::Vector3d palmar = j.axis_a.cross(p3 - j.center);
  palmar -= palmar.dot(f.distal) * f.distal;
  if (palmar.norm() < 1e-9) return HandFrame{};
  f.dorsal = -palmar.normalized();
  f.ulnar = f.distal.cross(f.dorsal);
  if (f.ulnar.dot(mp5 - mp2) < 0) f.ulnar = -f.ulnar;
  return f;
}

bool parse_view(const std::string& name, View& view) {
  for (View v : {View::Palm, View::Back, View::Side, View::Radial, View::Ulnar})
    if (name == view_name(v)) {
      view = v;
      return true;
    }
  return false;
}

const char* view_name(View view) {
  switch (view) {
    case View::Palm: return "palm";
    case View::Back: return "back";
    case View::Side: return "side";
    case View::Radial: return "radial";
    case View::Ulnar: return "ulnar";
  }
  return "back";
}

Camera fit_camera(View view, const HandFrame& frame, const Eigen::MatrixXd& points, double aspect,
                  double view_angle_deg, double margin) {
  const Eigen::Vector3d radial = -frame.ulnar;
  Eigen::Vector3d eye = frame.dorsal;
  switch (view) {
    case View::Palm: eye = -frame.dorsal; break;
    case View::Back: eye = frame.dorsal; break;
    case View::Radial: eye = radial; break;
    case View::Ulnar: eye = frame.ulnar; break;
    case View::Side: eye = 0.5 * frame.dorsal + 0.85 * radial - 0.15 * frame.distal; break;
  }
  return fit_camera_along(eye, frame, points, aspect, view_angle_deg, margin);
}

Camera fit_camera_along(const Eigen::Vector3d& eye_direction, const HandFrame& frame, const Eigen::MatrixXd& points,
                        double aspect, double view_angle_deg, double margin) {
  const Eigen::Vector3d eye = eye_direction.normalized();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), lo3 = Eigen::Vector3d::Zero(), hi3 = Eigen::Vector3d::Zero();
  if (points.rows() > 0) {
    lo3 = points.colwise().minCoeff().transpose(), hi3 = points.colwise().maxCoeff().transpose();
    centre = (lo3 + hi3) / 2;
  }
  const Eigen::Vector3d size = (hi3 - lo3).cwiseMax(1e-6);
  Eigen::Vector3d up = frame.distal - frame.distal.dot(eye) * eye;
  if (up.norm() < 1e-6) up = frame.dorsal - frame.dorsal.dot(eye) * eye;
  // Landscape: fingers to the right (VTK's right is up x eye, so up = eye x distal).
  const double along = size.dot(frame.distal.cwiseAbs());
  const double across = std::max(size.dot(frame.ulnar.cwiseAbs()), size.dot(frame.dorsal.cwiseAbs()));
  if (aspect > 1.15 && along > 1.2 * across && eye.cross(frame.distal).norm() > 1e-6) up = eye.cross(frame.distal);
  up.normalize();
  const Eigen::Vector3d right = up.cross(eye);
  // Centre the points' extents across the view, then back off until every point is inside the
  // frustum shrunk by the margin.
  Eigen::Vector2d lo(0, 0), hi(0, 0);
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3d d = points.row(i).transpose() - centre;
    const Eigen::Vector2d q(d.dot(right), d.dot(up));
    lo = i ? lo.cwiseMin(q) : q, hi = i ? hi.cwiseMax(q) : q;
  }
  const Eigen::Vector2d mid = (lo + hi) / 2;
  const Eigen::Vector3d focal = centre + mid.x() * right + mid.y() * up;
  const double ty = std::tan(view_angle_deg * M_PI / 360.0) * (1 - 2 * margin), tx = ty * aspect;
  double distance = points.rows() ? 1e-3 : 100.0;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const Eigen::Vector3d d = points.row(i).transpose() - focal;
    distance = std::max({distance, d.dot(eye) + std::abs(d.dot(right)) / tx, d.dot(eye) + std::abs(d.dot(up)) / ty});
  }
  Camera cam;
  cam.focal_point = focal;
  cam.position = focal + distance * eye;
  cam.view_up = up;
  cam.view_angle_deg = view_angle_deg;
  return cam;
}

nlohmann::json camera_to_json(const Camera& c) {
  auto arr = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  return {{"position", arr(c.position)}, {"focal_point", arr(c.focal_point)}, {"view_up", arr(c.view_up)},
          {"view_angle_deg", c.view_angle_deg}, {"parallel_scale", c.parallel_scale}};
}

Camera camera_from_json(const nlohmann::json& j, const std::string& what) {
  if (!j.is_object()) throw Error(what, "a camera must be a JSON object with position, focal_point and view_up");
  Camera c;
  c.position = read_vector(j, "position", what);
  c.focal_point = read_vector(j, "focal_point", what);
  c.view_up = read_vector(j, "view_up", what);
  if (j.contains("view_angle_deg")) {
    if (!j["view_angle_deg"].is_number()) throw Error(what, "'view_angle_deg' must be a number");
    c.view_angle_deg = j["view_angle_deg"].get<double>();
  }
  if (j.contains("parallel_scale")) {
    if (!j["parallel_scale"].is_number()) throw Error(what, "'parallel_scale' must be a number");
    c.parallel_scale = j["parallel_scale"].get<double>();
  }
  const Eigen::Vector3d d = c.focal_point - c.position;
  if (d.norm() < 1e-9) throw Error(what, "position and focal_point coincide");
  if (c.view_up.norm() < 1e-9 || d.normalized().cross(c.view_up.normalized()).norm() < 1e-6)
    throw Error(what, "view_up is zero or along the view direction");
  if (!(c.view_angle_deg > 0 && c.view_angle_deg < 180)) throw Error(what, "view_angle_deg must lie in (0, 180)");
  if (!(c.parallel_scale >= 0) || !std::isfinite(c.parallel_scale)) throw Error(what, "parallel_scale must be >= 0");
  return c;
}

Camera load_camera(const std::string& path) { return camera_from_json(io::read_json(path), path); }

}  // namespace hand::view
