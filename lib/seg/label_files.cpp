#include "hand/seg/label_files.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "hand/io/output.h"

namespace hand::seg {

void label_colour(int label, unsigned char rgb[3]) {
  double h = std::fmod(label * 0.618033988749895, 1.0) * 6.0, s = 0.75, v = 0.95;
  int i = static_cast<int>(h);
  double f = h - i, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r, g, b;
  switch (i % 6) {
    case 0: r = v, g = t, b = p; break;
    case 1: r = q, g = v, b = p; break;
    case 2: r = p, g = v, b = t; break;
    case 3: r = p, g = q, b = v; break;
    case 4: r = t, g = p, b = v; break;
    default: r = v, g = p, b = q; break;
  }
  rgb[0] = static_cast<unsigned char>(255 * r);
  rgb[1] = static_cast<unsigned char>(255 * g);
  rgb[2] = static_cast<unsigned char>(255 * b);
}

void write_itksnap_labels(const std::string& path, const rig::Skeleton& skeleton) {
  std::ostringstream s;
  s << "################################################\n"
       "# ITK-SnAP Label Description File (mrihand)\n"
       "# Columns: IDX -R- -G- -B- -A-- VIS MSH LABEL\n"
       "################################################\n"
       "    0     0    0    0        0  0  0    \"Clear Label\"\n"
       "    1    60   60   60        1  1  1    \"background\"\n";
  for (const auto& b : skeleton.bones) {
    unsigned char c[3];
    label_colour(b.label, c);
    char line[160];
    std::snprintf(line, sizeof line, "%5d   %3d  %3d  %3d        1  1  1    \"%s\"\n", b.label, c[0], c[1],
                  c[2], b.name.c_str());
    s << line;
  }
  io::write_text_file(path, s.str());
}

io::Image label_overlay(const Volume& mri, const Volume& labels, int label) {
  const float L = static_cast<float>(label);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::size_t n = 0;
  Eigen::Vector3i lo = labels.dims, hi = Eigen::Vector3i::Constant(-1);
  for (int k = 0; k < labels.dims.z(); ++k)
    for (int j = 0; j < labels.dims.y(); ++j)
      for (int i = 0; i < labels.dims.x(); ++i)
        if (labels.at(i, j, k) == L) {
          centre += Eigen::Vector3d(i, j, k);
          ++n;
          lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
          hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
        }
  if (n == 0) return {};
  centre /= static_cast<double>(n);
  const Eigen::Vector3i c = centre.array().round().cast<int>();
  // A window around the bone with a margin, the same size in every view.
  const int pad = 12;
  lo = (lo.array() - pad).max(0);
  hi = (hi.array() + pad).min(labels.dims.array() - 1);
  const Eigen::Vector3i d = hi - lo + Eigen::Vector3i::Ones();
  float top = 1e-6f;
  for (int k = lo.z(); k <= hi.z(); ++k)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int i = lo.x(); i <= hi.x(); ++i) top = std::max(top, mri.at(i, j, k));
  const int gap = 4, scale = 2;
  const int W = scale * (d.x() + d.x() + d.y()) + 2 * gap, H = scale * std::max(d.y(), d.z());
  io::Image img(W, H, 3, 0);
  auto paint = [&](int px, int py, int i, int j, int k) {
    float grey = std::clamp(mri.at(i, j, k) / top, 0.f, 1.f) * 255.f;
    float out[3] = {grey, grey, grey};
    int l = static_cast<int>(labels.at(i, j, k));
    if (l > 0) {
      unsigned char col[3];
      label_colour(l, col);
      float a = l == label ? 0.55f : 0.3f;
      for (int q = 0; q < 3; ++q) out[q] = (1 - a) * out[q] + a * col[q];
    }
    for (int sy = 0; sy < scale; ++sy)
      for (int sx = 0; sx < scale; ++sx) {
        std::uint8_t* p = img.pixel(px * scale + sx, H - 1 - (py * scale + sy));
        for (int q = 0; q < 3; ++q) p[q] = static_cast<std::uint8_t>(out[q]);
      }
  };
  for (int j = 0; j < d.y(); ++j)
    for (int i = 0; i < d.x(); ++i) paint(i, j, lo.x() + i, lo.y() + j, c.z());
  const int x1 = d.x() + gap / scale;
  for (int k = 0; k < d.z(); ++k)
    for (int i = 0; i < d.x(); ++i) paint(x1 + i, k, lo.x() + i, c.y(), lo.z() + k);
  const int x2 = 2 * d.x() + 2 * (gap / scale);
  for (int k = 0; k < d.z(); ++k)
    for (int j = 0; j < d.y(); ++j) paint(x2 + j, k, c.x(), lo.y() + j, lo.z() + k);
  return img;
}

}  // namespace hand::seg
