// Per-tet materials by region (the paper's section 4 values, overridable by a JSON file).
#include <cmath>

#include "hand/core/error.h"
#include "hand/io/json.h"
#include "hand/tet/hand_tets.h"

namespace hand::tet {

MaterialTable MaterialTable::paper() {
  MaterialTable t;
  t.regions["default"] = {"default", 1000.0, 12000.0, 0.495};
  t.regions["crease"] = {"crease", 1000.0, 2000.0, 0.45};
  t.regions["dorsal"] = {"dorsal", 1000.0, 6000.0, 0.495};
  return t;
}

namespace {

void check_number(const nlohmann::json& v, const std::string& path, const std::string& where) {
  if (!v.is_number()) throw Error(path, where + ": not a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw Error(path, where + ": not finite");
}

Material read_material(const nlohmann::json& j, Material m, const std::string& path, const std::string& region) {
  if (!j.is_object()) throw Error(path, "region '" + region + "': not an object");
  for (const auto& [key, v] : j.items()) {
    const std::string where = "region '" + region + "': " + key;
    if (key != "E_Pa" && key != "nu" && key != "density")
      throw Error(path, "region '" + region + "': unknown key '" + key + "' (E_Pa, nu, density)");
    check_number(v, path, where);
    const double x = v.get<double>();
    if (key == "E_Pa") {
      if (!(x > 0 && x <= 1e9)) throw Error(path, where + " = " + std::to_string(x) + " out of range (0, 1e9] Pa");
      m.youngs_pa = x;
    } else if (key == "nu") {
      if (!(x > 0 && x < 0.5)) throw Error(path, where + " = " + std::to_string(x) + " out of range (0, 0.5)");
      m.poisson = x;
    } else {
      if (!(x > 0 && x <= 1e5)) throw Error(path, where + " = " + std::to_string(x) + " out of range (0, 1e5] kg/m³");
      m.density = x;
    }
  }
  m.name = region;
  return m;
}

}  // namespace

MaterialTable load_materials(const std::string& path, const rig::Skeleton& skeleton) {
  const nlohmann::json j = io::read_json(path);
  if (!j.is_object() || j.empty()) throw Error(path, "no materials (expected {\"default\": {\"E_Pa\": ...}, ...})");
  MaterialTable t = MaterialTable::paper();
  for (const auto& [region, v] : j.items()) {
    const bool joint = region.rfind("crease:", 0) == 0;
    if (joint && skeleton.joint_index(region.substr(7)) < 0)
      throw Error(path, "region '" + region + "': the skeleton has no joint '" + region.substr(7) + "'");
    if (!joint && region != "default" && region != "palmar" && region != "dorsal" && region != "crease")
      throw Error(path, "unknown region '" + region + "' (default, palmar, dorsal, crease, crease:JOINT)");
    const std::string base = joint ? "crease" : (region == "palmar" ? "default" : region);
    const Material start = t.regions.count(region) ? t.regions.at(region) : t.regions.at(base);
    t.regions[region] = read_material(v, start, path, region);
  }
  return t;
}

}  // namespace hand::tet
