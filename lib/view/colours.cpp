#include "hand/view/colours.h"

#include <cmath>
#include <map>
#include <mutex>

#include "hand/core/error.h"
#include "hand/rig/skeleton.h"
#include "hand/seg/label_files.h"

namespace hand::view {
namespace {

Eigen::Vector3d from_rgb8(const unsigned char c[3]) { return Eigen::Vector3d(c[0], c[1], c[2]) / 255.0; }

// FNV-1a: the same hue for a name on every machine and run.
unsigned hash(const std::string& s) {
  unsigned h = 2166136261u;
  for (unsigned char c : s) h = (h ^ c) * 16777619u;
  return h;
}

Eigen::Vector3d hashed_colour(const std::string& name) {
  unsigned char c[3];
  seg::label_colour(static_cast<int>(hash(name) % 9973u) + 100, c);
  return from_rgb8(c);
}

// Bone name -> label of the default skeleton; empty where share/ is not found.
const std::map<std::string, int>& default_labels() {
  static std::map<std::string, int> labels;
  static std::once_flag once;
  std::call_once(once, [] {
    try {
      for (const auto& b : rig::default_skeleton().bones) labels[b.name] = b.label;
    } catch (const Error&) {
    }
  });
  return labels;
}

}  // namespace

Eigen::Vector3d bone_colour(const std::string& name) {
  const auto& labels = default_labels();
  const auto it = labels.find(name);
  if (it == labels.end()) return hashed_colour(name);
  unsigned char c[3];
  seg::label_colour(it->second, c);
  return from_rgb8(c);
}

Eigen::Vector3d material_colour(const std::string& name) {
  if (name == "default" || name == "palmar") return Eigen::Vector3d(214, 96, 86) / 255.0;
  if (name == "dorsal") return Eigen::Vector3d(245, 196, 110) / 255.0;
  if (name == "crease" || name.rfind("crease:", 0) == 0) return Eigen::Vector3d(74, 134, 220) / 255.0;
  return hashed_colour(name);
}

Eigen::Vector3d skin_colour() { return Eigen::Vector3d(240, 200, 172) / 255.0; }

std::array<std::uint8_t, 3> to_rgb8(const Eigen::Vector3d& rgb) {
  std::array<std::uint8_t, 3> c{};
  for (int i = 0; i < 3; ++i)
    c[i] = static_cast<std::uint8_t>(std::lround(std::clamp(rgb[i], 0.0, 1.0) * 255.0));
  return c;
}

}  // namespace hand::view
