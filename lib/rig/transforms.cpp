// reg/transforms.json and truth/transforms.json: per pose, per bone, the world rigid
// transform neutral -> pose, plus optional per-bone figures (ICP errors and the like).
#include <cmath>

#include "hand/core/error.h"
#include "hand/io/json.h"
#include "hand/rig/rig.h"

using nlohmann::json;

namespace hand::rig {

namespace {

constexpr double kUnitTolerance = 1e-3;  // as for rig.json quaternions

Eigen::VectorXd numbers(const json& v, int n, const char* name, const std::string& where) {
  if (!v.is_array() || static_cast<int>(v.size()) != n)
    throw Error(where, std::string("'") + name + "' must be an array of " + std::to_string(n) +
                           " numbers");
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) {
    if (!v[i].is_number())
      throw Error(where, std::string("'") + name + "' must hold numbers, got " + v[i].dump());
    x[i] = v[i].get<double>();
    if (!std::isfinite(x[i])) throw Error(where, std::string("'") + name + "' is not finite");
  }
  return x;
}

}  // namespace

PoseTransforms load_transforms(const std::string& path) {
  const json j = io::read_json(path);
  if (!j.is_object() || !j.contains("poses") || !j["poses"].is_object())
    throw Error(path, "missing 'poses' object");
  PoseTransforms out;
  for (const auto& [pose, bones] : j["poses"].items()) {
    if (!bones.is_object())
      throw Error(path, "pose '" + pose + "' must be an object of bone transforms");
    auto& transforms = out.poses[pose];  // a pose with no bones stays listed
    for (const auto& [bone, entry] : bones.items()) {
      const std::string where = path + ": pose '" + pose + "', bone '" + bone + "'";
      if (!entry.is_object()) throw Error(where, "a transform must be a JSON object");
      if (!entry.contains("rotation")) throw Error(where, "missing 'rotation'");
      if (!entry.contains("translation")) throw Error(where, "missing 'translation'");
      Eigen::VectorXd q = numbers(entry["rotation"], 4, "rotation", where);
      const double norm = q.norm();
      if (std::abs(norm - 1.0) > kUnitTolerance)
        throw Error(where, "'rotation' is not a unit quaternion [w, x, y, z] (norm " +
                               std::to_string(norm) + ")");
      q /= norm;
      Rigid T = Rigid::Identity();
      T.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
      T.translation() = numbers(entry["translation"], 3, "translation", where);
      transforms[bone] = T;
      json extra = entry;
      extra.erase("rotation");
      extra.erase("translation");
      if (!extra.empty()) out.figures[pose][bone] = extra;
    }
  }
  return out;
}

void save_transforms(const std::string& path, const PoseTransforms& transforms) {
  json poses = json::object();
  for (const auto& [pose, bones] : transforms.poses) {
    json& jp = poses[pose] = json::object();
    for (const auto& [bone, T] : bones) {
      const Eigen::Vector3d t = T.translation();
      if (!T.matrix().allFinite())
        throw Error(path, "pose '" + pose + "', bone '" + bone + "': transform is not finite");
      Eigen::Quaterniond q(T.linear());
      q.normalize();
      if (q.w() < 0) q.coeffs() = -q.coeffs();
      json e = {{"rotation", {q.w(), q.x(), q.y(), q.z()}}, {"translation", {t.x(), t.y(), t.z()}}};
      auto pf = transforms.figures.find(pose);
      if (pf != transforms.figures.end()) {
        auto bf = pf->second.find(bone);
        if (bf != pf->second.end()) {
          if (!bf->second.is_object())
            throw Error(path, "pose '" + pose + "', bone '" + bone +
                                  "': figures must be a JSON object");
          for (const auto& [key, value] : bf->second.items())
            if (key != "rotation" && key != "translation") e[key] = value;
        }
      }
      jp[bone] = e;
    }
  }
  for (const auto& [pose, bones] : transforms.figures)
    for (const auto& [bone, value] : bones) {
      auto p = transforms.poses.find(pose);
      if (p == transforms.poses.end() || !p->second.count(bone))
        throw Error(path, "pose '" + pose + "', bone '" + bone + "': figures without a transform");
    }
  io::write_json(path, {{"poses", poses}});
}

}  // namespace hand::rig
