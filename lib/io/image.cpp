#include "hand/io/image.h"

#include <OpenImageIO/imageio.h>

#include "hand/core/error.h"
#include "hand/io/output.h"

namespace hand::io {

Image::Image(int w, int h, int c, std::uint8_t fill)
    : width(w), height(h), channels(c), pixels(static_cast<std::size_t>(w) * h * c, fill) {}

void write_image(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * image.channels)
    throw Error(path, "internal: image buffer does not match its size");
  StagedFile out(path);
  auto writer = OIIO::ImageOutput::create(out.temp());
  if (!writer) throw Error(path, "no image writer for this extension: " + OIIO::geterror());
  OIIO::ImageSpec spec(image.width, image.height, image.channels, OIIO::TypeDesc::UINT8);
  if (!writer->open(out.temp(), spec) ||
      !writer->write_image(OIIO::TypeDesc::UINT8, image.pixels.data()) || !writer->close())
    throw Error(path, "cannot write image: " + writer->geterror());
  out.commit();
}

Image read_image(const std::string& path) {
  require_readable_file(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw Error(path, "not a readable image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels < 1)
    throw Error(path, "image has no pixels");
  Image image(spec.width, spec.height, std::min(spec.nchannels, 4));
  std::vector<std::uint8_t> all(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, all.data()))
    throw Error(path, "cannot read image: " + in->geterror());
  for (std::size_t p = 0; p < static_cast<std::size_t>(spec.width) * spec.height; ++p)
    for (int c = 0; c < image.channels; ++c) image.pixels[p * image.channels + c] = all[p * spec.nchannels + c];
  in->close();
  return image;
}

}  // namespace hand::io
