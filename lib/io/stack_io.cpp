// 2D slice stacks through OpenImageIO: a folder of .tif/.tiff/.png slices (natural order of
// names, so slice2 comes before slice10), a multi-page TIFF (one page per slice) or a single
// image (one slice).
//
// Pixel (column c, row r) of slice s becomes voxel (i, j, k) = (c, r, s); row 0 is the top
// row of the image, so j grows downwards in the picture. Geometry comes from the options.
// Integer pixels keep their stored values (a 16-bit TIFF gives 0..65535, not 0..1: OIIO is
// asked for the file's own type, since converting to float would normalise). Colour is turned
// into grey by Rec. 709 luminance (0.2126 R + 0.7152 G + 0.0722 B; exact for grey pixels);
// alpha is ignored. Integer, grey data is VoxelKind::Label, anything else Intensity.
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "hand/core/error.h"
#include "hand/io/output.h"
#include "volume_formats.h"

namespace fs = std::filesystem;

namespace hand::io::detail {
namespace {

// Compressed TIFF/PNG slices expand at most a few thousand to one (LZW about 2700:1); a
// header that claims more pixels than that is corrupt, and is rejected before allocating.
constexpr std::size_t kMaxImageRatio = 4096;

bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  auto digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && digit(a[ie])) ++ie;
      while (je < b.size() && digit(b[je])) ++je;
      std::size_t ia = i, jb = j;
      while (ia + 1 < ie && a[ia] == '0') ++ia;
      while (jb + 1 < je && b[jb] == '0') ++jb;
      if (ie - ia != je - jb) return ie - ia < je - jb;
      const int c = a.compare(ia, ie - ia, b, jb, je - jb);
      if (c != 0) return c < 0;
      i = ie;
      j = je;
    } else {
      const int ca = std::tolower(static_cast<unsigned char>(a[i]));
      const int cb = std::tolower(static_cast<unsigned char>(b[j]));
      if (ca != cb) return ca < cb;
      ++i;
      ++j;
    }
  }
  if (a.size() - i != b.size() - j) return a.size() - i < b.size() - j;
  return a < b;
}

bool is_slice_name(const fs::path& p) {
  const std::string name = p.filename().string();
  if (name.empty() || name[0] == '.') return false;  // hidden, or our own .tmp- files
  const std::string ext = extension(name);
  return ext == ".tif" || ext == ".tiff" || ext == ".png";
}

struct SliceReader {
  std::string file;
  std::unique_ptr<OIIO::ImageInput> in;
  std::size_t file_size = 0;
};

SliceReader open_image(const std::string& file) {
  require_readable_file(file);
  SliceReader r;
  r.file = file;
  std::error_code ec;
  r.file_size = static_cast<std::size_t>(fs::file_size(file, ec));
  r.in = OIIO::ImageInput::open(file);
  if (!r.in) {
    std::string msg = OIIO::geterror();
    if (msg.empty()) msg = "unknown error";
    throw Error(file, "cannot read as an image: " + trim(msg));
  }
  return r;
}

int count_subimages(SliceReader& r) {
  int n = 0;
  while (n < 100000 && r.in->seek_subimage(n, 0)) ++n;
  (void)r.in->geterror();  // the failed seek past the last page is not an error
  return n;
}

/// Reads one page as grey floats into out[0 .. w*h). Sets `integral` false for non-integer
/// types and colour pixels.
void read_page(SliceReader& r, int subimage, int width, int height, float* out, bool& integral) {
  const OIIO::ImageSpec spec = r.in->spec(subimage, 0);
  const std::string where = subimage > 0 ? " (page " + std::to_string(subimage + 1) + ")" : "";
  if (spec.depth > 1) throw Error(r.file, "is a 3D image" + where + "; expected 2D slices");
  if (spec.width != width || spec.height != height)
    throw Error(r.file, "slice" + where + " is " + std::to_string(spec.width) + " x " +
                            std::to_string(spec.height) + " pixels, but the first slice is " +
                            std::to_string(width) + " x " + std::to_string(height));
  const int nch = spec.nchannels;
  if (nch < 1) throw Error(r.file, "image" + where + " has no channels");

  OIIO::TypeDesc type = OIIO::TypeDesc::FLOAT;
  switch (spec.format.basetype) {
    case OIIO::TypeDesc::UINT8:
    case OIIO::TypeDesc::INT8:
    case OIIO::TypeDesc::UINT16:
    case OIIO::TypeDesc::INT16:
    case OIIO::TypeDesc::UINT32:
    case OIIO::TypeDesc::INT32:
      type = OIIO::TypeDesc(OIIO::TypeDesc::BASETYPE(spec.format.basetype));
      break;
    default: integral = false; break;
  }
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  std::vector<unsigned char> buf(pixels * static_cast<std::size_t>(nch) * type.size());
  if (!r.in->read_image(subimage, 0, 0, nch, type, buf.data())) {
    std::string msg = r.in->geterror();
    throw Error(r.file, "cannot read the pixels" + where + ": " +
                            (msg.empty() ? std::string("truncated or corrupt") : trim(msg)));
  }
  Sample s = Sample::F32;
  switch (type.basetype) {
    case OIIO::TypeDesc::UINT8: s = Sample::U8; break;
    case OIIO::TypeDesc::INT8: s = Sample::I8; break;
    case OIIO::TypeDesc::UINT16: s = Sample::U16; break;
    case OIIO::TypeDesc::INT16: s = Sample::I16; break;
    case OIIO::TypeDesc::UINT32: s = Sample::U32; break;
    case OIIO::TypeDesc::INT32: s = Sample::I32; break;
    default: s = Sample::F32; break;
  }
  std::vector<float> all;
  decode_samples(buf.data(), pixels * static_cast<std::size_t>(nch), s, false, all);
  buf.clear();
  buf.shrink_to_fit();
  if (nch < 3) {  // grey, or grey + alpha
    for (std::size_t p = 0; p < pixels; ++p) out[p] = all[p * static_cast<std::size_t>(nch)];
    return;
  }
  for (std::size_t p = 0; p < pixels; ++p) {
    const float* c = &all[p * static_cast<std::size_t>(nch)];
    if (c[0] == c[1] && c[1] == c[2]) {
      out[p] = c[0];
    } else {
      out[p] = 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];
      integral = false;
    }
  }
}

}  // namespace

Volume read_stack(const std::string& path, const VolumeReadOptions& options) {
  if (!options.stack_spacing.allFinite() || (options.stack_spacing.array() <= 0).any())
    throw Error(path, "slice stack spacing must be positive");
  if (!options.stack_origin.allFinite()) throw Error(path, "slice stack origin must be finite");

  // (file, page) of every slice, in order.
  std::vector<std::pair<std::string, int>> slices;
  std::error_code ec;
  const bool folder = fs::is_directory(path, ec);
  if (folder) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(path, ec))
      if (e.is_regular_file(ec) && is_slice_name(e.path())) files.push_back(e.path().string());
    if (ec) throw Error(path, "cannot list the folder: " + ec.message());
    if (files.empty()) throw Error(path, "no .tif, .tiff or .png slices in the folder");
    std::sort(files.begin(), files.end(), [](const std::string& a, const std::string& b) {
      return natural_less(fs::path(a).filename().string(), fs::path(b).filename().string());
    });
    for (const std::string& f : files) slices.emplace_back(f, 0);
  } else {
    slices.emplace_back(path, 0);
  }

  Volume v;
  v.spacing = options.stack_spacing;
  v.origin = options.stack_origin;
  bool integral = true;
  int width = 0, height = 0;
  std::size_t slice_pixels = 0;
  std::size_t k = 0;
  for (std::size_t f = 0; f < slices.size(); ++f) {
    SliceReader r = open_image(slices[f].first);
    const int pages = count_subimages(r);
    if (pages < 1) throw Error(r.file, "holds no image");
    if (folder && pages > 1)
      throw Error(r.file, "is a multi-page image (" + std::to_string(pages) +
                              " pages); a slice folder needs one image per file");
    const OIIO::ImageSpec first = r.in->spec(0, 0);
    if (f == 0) {
      width = first.width;
      height = first.height;
      if (width <= 0 || height <= 0 || width > (1 << 20) || height > (1 << 20))
        throw Error(r.file, "bad image size " + std::to_string(width) + " x " +
                                std::to_string(height));
      slice_pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
      const std::size_t depth = folder ? slices.size() : static_cast<std::size_t>(pages);
      if (depth > static_cast<std::size_t>(1 << 30))
        throw Error(path, "too many slices (" + std::to_string(depth) + ")");
      v.dims = Eigen::Vector3i(width, height, static_cast<int>(depth));
      checked_voxel_count(path, v.dims, "slice stack");
    }
    const std::size_t claimed = slice_pixels * static_cast<std::size_t>(pages) *
                                static_cast<std::size_t>(std::max(1, first.nchannels)) *
                                std::max<std::size_t>(1, first.format.size());
    if (claimed / kMaxImageRatio > r.file_size + (1 << 20))
      throw Error(r.file, "claims " + std::to_string(first.width) + " x " +
                              std::to_string(first.height) +
                              " pixels, far more than the file holds (corrupt header)");
    if (f == 0) v.data.assign(v.size(), 0.f);
    for (int page = 0; page < pages; ++page, ++k)
      read_page(r, page, width, height, v.data.data() + k * slice_pixels, integral);
  }
  v.kind = integral ? VoxelKind::Label : VoxelKind::Intensity;
  return v;
}

}  // namespace hand::io::detail
