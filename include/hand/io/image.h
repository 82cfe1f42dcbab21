#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace hand::io {

/// An 8-bit picture, rows top to bottom, `channels` interleaved (1 grey, 3 RGB, 4 RGBA).
struct Image {
  int width = 0, height = 0, channels = 3;
  std::vector<std::uint8_t> pixels;
  Image() = default;
  Image(int width, int height, int channels, std::uint8_t fill = 0);
  std::uint8_t* pixel(int x, int y) { return &pixels[(static_cast<std::size_t>(y) * width + x) * channels]; }
};

/// Writes PNG (or any format OpenImageIO knows by extension) through a staged file.
void write_image(const std::string& path, const Image& image);
/// Reads any OpenImageIO format, converted to 8 bits per channel.
Image read_image(const std::string& path);

}  // namespace hand::io
