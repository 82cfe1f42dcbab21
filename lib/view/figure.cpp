#include "hand/view/figure.h"

#include <set>

#include "hand/core/format.h"
#include "hand/view/colours.h"

namespace hand::view {

namespace {
// "crease, E 2 kPa"; htet's "default" is the palmar tissue.
std::string material_label(const Material& m) {
  return (m.name == "default" ? std::string("palmar (default)") : m.name) + ", E " + fixed(m.youngs_pa / 1000, 0) +
         " kPa";
}
}  // namespace

Eigen::AlignedBox3d scene_bounds(const Panel& panel) {
  Eigen::AlignedBox3d box;
  for (const auto& m : panel.meshes)
    for (Eigen::Index i = 0; i < m.mesh.V.rows(); ++i) box.extend(m.mesh.V.row(i).transpose());
  for (const auto& t : panel.tets)
    for (Eigen::Index i = 0; i < t.mesh.V.rows(); ++i) box.extend(t.mesh.V.row(i).transpose());
  for (const auto& a : panel.arrows) box.extend(a.from), box.extend(a.to);
  return box;
}

Eigen::MatrixXd scene_points(const Panel& panel, Eigen::Index max_points) {
  Eigen::Index total = 2 * static_cast<Eigen::Index>(panel.arrows.size());
  for (const auto& m : panel.meshes) total += m.mesh.V.rows();
  for (const auto& t : panel.tets) total += t.mesh.V.rows();
  const Eigen::Index step = std::max<Eigen::Index>(1, total / std::max<Eigen::Index>(1, max_points));
  std::vector<Eigen::Vector3d> pts;
  auto add = [&](const Eigen::MatrixXd& V) {
    for (Eigen::Index i = 0; i < V.rows(); i += step) pts.push_back(V.row(i).transpose());
  };
  for (const auto& m : panel.meshes) add(m.mesh.V);
  for (const auto& t : panel.tets) add(t.mesh.V);
  for (const auto& a : panel.arrows) pts.push_back(a.from), pts.push_back(a.to);
  Eigen::MatrixXd P(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return P;
}

Eigen::MatrixXd figure_points(const Figure& figure, Eigen::Index max_points) {
  std::vector<Eigen::MatrixXd> parts;
  Eigen::Index n = 0;
  const auto share = max_points / std::max<Eigen::Index>(1, static_cast<Eigen::Index>(figure.panels.size())) + 1;
  for (const auto& p : figure.panels) parts.push_back(scene_points(p, share)), n += parts.back().rows();
  Eigen::MatrixXd P(n, 3);
  n = 0;
  for (const auto& a : parts) P.middleRows(n, a.rows()) = a, n += a.rows();
  return P;
}

std::vector<LegendEntry> legend_entries(const Figure& figure) {
  std::vector<LegendEntry> out;
  std::set<std::string> seen;
  auto add = [&](const std::string& label, const Eigen::Vector3d& colour) {
    if (seen.insert(label).second) out.push_back({label, colour});
  };
  for (const auto& p : figure.panels)
    for (const auto& m : p.meshes)
      if (m.legend) add(m.name, m.colour);
  for (const auto& p : figure.panels)
    for (const auto& t : p.tets)
      if (t.legend)
        for (const auto& mat : t.mesh.materials) add(material_label(mat), material_colour(mat.name));
  for (const auto& e : figure.legend) add(e.label, e.colour);
  return out;
}

}  // namespace hand::view
