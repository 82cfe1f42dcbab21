#include "hand/rig/ik_targets.h"

#include <algorithm>
#include <cmath>

#include "hand/core/error.h"
#include "hand/io/json.h"

using nlohmann::json;

namespace hand::rig {

std::vector<IkFrame> read_ik_targets(
    const std::string& path, const std::vector<FingertipPad>& pads) {
  const json j = io::read_json(path);
  if (!j.is_object() || !j.contains("frames") || !j["frames"].is_array() || j["frames"].empty())
    throw Error(path, "needs a non-empty \"frames\" array");
  auto vec3 = [&](const json& v, const std::string& where) {
    if (!v.is_array() || v.size() != 3) throw Error(path, where + ": needs 3 numbers");
    Eigen::Vector3d x;
    for (int k = 0; k < 3; ++k) {
      if (!v[k].is_number() || !std::isfinite(v[k].get<double>())) throw Error(path, where + ": needs 3 finite numbers");
      x[k] = v[k].get<double>();
    }
    return x;
  };
  std::vector<IkFrame> frames;
  for (std::size_t f = 0; f < j["frames"].size(); ++f) {
    const json& fr = j["frames"][f];
    const std::string where = "frame " + std::to_string(f);
    if (!fr.is_object() || !fr.contains("targets") || !fr["targets"].is_array())
      throw Error(path, where + ": needs a \"targets\" array");
    double t = static_cast<double>(f);
    if (fr.contains("time")) {
      if (!fr["time"].is_number()) throw Error(path, where + ": time must be a number");
      t = fr["time"].get<double>();
    }
    std::vector<IkTarget> targets;
    for (std::size_t k = 0; k < fr["targets"].size(); ++k) {
      const json& tj = fr["targets"][k];
      const std::string w = where + ", target " + std::to_string(k);
      if (!tj.is_object() || !tj.contains("finger") || !tj["finger"].is_string() || !tj.contains("position"))
        throw Error(path, w + ": needs \"finger\" and \"position\"");
      const std::string finger = tj["finger"].get<std::string>();
      const auto pad = std::find_if(pads.begin(), pads.end(), [&](const FingertipPad& p) { return p.bone == finger; });
      if (pad == pads.end()) throw Error(path, w + ": '" + finger + "' is not a distal bone with a fingertip pad");
      targets.push_back(point_target(finger, pad->point, vec3(tj["position"], w + ", position")));
      if (tj.contains("normal")) {
        const Eigen::Vector3d n = vec3(tj["normal"], w + ", normal");
        if (n.norm() < 1e-9) throw Error(path, w + ": the normal is zero");
        targets.push_back(direction_target(finger, pad->normal, n.normalized()));
      }
    }
    frames.push_back({t, targets});
  }
  return frames;
}

}  // namespace hand::rig
