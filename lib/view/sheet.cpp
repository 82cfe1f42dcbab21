// Contact sheets: pictures scaled into the cells of one figure (OpenImageIO resizes).
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <filesystem>
#include <memory>

#include "hand/core/error.h"
#include "hand/io/image.h"
#include "hand/view/frames.h"

namespace hand::view {
namespace {

// The picture scaled (a Lanczos filter: no aliasing when shrinking) to fit w x h.
io::Image fit_picture(const io::Image& src, int w, int h) {
  const double s = std::min(static_cast<double>(w) / src.width, static_cast<double>(h) / src.height);
  const int tw = std::max(1, static_cast<int>(src.width * s)), th = std::max(1, static_cast<int>(src.height * s));
  OIIO::ImageSpec spec(src.width, src.height, src.channels, OIIO::TypeDesc::UINT8);
  OIIO::ImageBuf in(spec, const_cast<std::uint8_t*>(src.pixels.data()));
  OIIO::ImageBuf out(OIIO::ImageSpec(tw, th, src.channels, OIIO::TypeDesc::UINT8));
  if (!OIIO::ImageBufAlgo::resize(out, in)) throw Error("contact sheet: cannot resize: " + out.geterror());
  io::Image img(tw, th, src.channels);
  out.get_pixels(OIIO::ROI::All(), OIIO::TypeDesc::UINT8, img.pixels.data());
  return img;
}

}  // namespace

Figure sheet_figure(const std::vector<std::string>& pictures, int columns) {
  Figure fig;
  fig.columns = columns;
  for (const auto& path : pictures) {
    auto img = std::make_shared<const io::Image>(io::read_image(path));
    Panel p;
    p.caption = std::filesystem::path(path).stem().string();
    p.image = ImageItem{[img](int w, int h) {
      // Room for the caption above the picture.
      const int top = std::clamp(h / 14, 14, 40);
      io::Image fitted = fit_picture(*img, std::max(1, w - 8), std::max(1, h - top - 4));
      io::Image framed(fitted.width, fitted.height + top, fitted.channels, 255);
      std::copy(fitted.pixels.begin(), fitted.pixels.end(),
                framed.pixels.begin() + static_cast<std::ptrdiff_t>(top) * fitted.width * fitted.channels);
      return framed;
    }};
    fig.panels.push_back(std::move(p));
  }
  if (fig.panels.empty()) throw Error("contact sheet: no pictures");
  return fig;
}

}  // namespace hand::view
