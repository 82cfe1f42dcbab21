#pragma once
// The colours of hview's pictures, the same in every picture and run.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>

namespace hand::view {

/// A bone's colour (RGB in [0, 1], each a multiple of 1/255): the colour of its label in the
/// default skeleton (seg::label_colour, as in hseg's overlays and ITK-SNAP's labels.txt), so
/// that 3D views and label overlays agree; a name the default skeleton lacks gets a hue from a
/// hash of the name.
Eigen::Vector3d bone_colour(const std::string& name);

/// A tet material's colour by region name (htet's MaterialTable): "default" and "palmar" red,
/// "dorsal" amber, "crease" and "crease:JOINT" blue; other names a hue from a hash.
Eigen::Vector3d material_colour(const std::string& name);

/// The translucent skin's colour.
Eigen::Vector3d skin_colour();

/// 0..255 per channel, rounded.
std::array<std::uint8_t, 3> to_rgb8(const Eigen::Vector3d& rgb);

}  // namespace hand::view
