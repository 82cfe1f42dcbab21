// Bone constraints, nails, materials and the figures of the result (issue 13).
#include <tbb/parallel_for.h>

#include <Eigen/Dense>
#include <cmath>

#include "hand/mesh/mesh_query.h"
#include "hand/tet/tet_stats.h"
#include "face_geometry.h"
#include "steps.h"

namespace hand::tet::detail {
namespace {


using nlohmann::json;


// Distal phalanges: children of a flexing joint with no children of their own.
std::vector<int> distal_phalanges(const rig::Skeleton& S) {
  std::vector<int> out;
  for (const auto& j : S.joints)
    if (!j.dofs.empty() && S.children(j.child).empty()) out.push_back(j.child);
  return out;
}

// Skin vertices over the distal half of each distal phalanx, on its dorsal side: the nails.
std::vector<int> find_nails(const HandTets& r, const HandTetInputs& in, const InnerSurface& surface,
                            std::vector<int>& nail_bone) {
  const rig::Skeleton& S = in.skeleton;
  const mesh::MeshQuery& inner = surface.query;
  const std::vector<Eigen::Vector3d>& dorsal = surface.dorsal;
  nail_bone.assign(r.outer.V.rows(), -1);
  std::vector<int> nails;
  for (int b : distal_phalanges(S)) {
    const int ri = in.rig.joint_index(S.joints[S.joint_of_child(b)].name);
    if (ri < 0 || in.bones[b].V.rows() == 0) continue;
    const Eigen::Vector3d c = in.rig.joints[ri].center;
    Eigen::Vector3d along = in.bones[b].V.colwise().mean().transpose() - c;
    along.normalize();
    const double length = ((in.bones[b].V.rowwise() - c.transpose()) * along).maxCoeff();
    for (Eigen::Index v = 0; v < r.outer.V.rows(); ++v) {
      const Eigen::Vector3d y = r.outer.V.row(v);
      const double t = (y - c).dot(along);
      if (t < 0.5 * length || t > length + 3.0) continue;
      const mesh::ClosestPoint cp = inner.closest(y);
      if (r.inner.face_labels[cp.face] != b || cp.distance > 6.0) continue;
      if ((y - cp.point).dot(dorsal[b]) < 0.5 * cp.distance) continue;
      nail_bone[v] = b;
      nails.push_back(static_cast<int>(v));
    }
  }
  return nails;
}

}  // namespace

void attach_constraints(HandTets& r, const HandTetInputs& in, const HandTetOptions& o, const InnerSurface& surface,
                        const std::vector<char>& in_u, const std::vector<int>& old_to_new,
                        const Eigen::VectorXi& outer_kind) {
  const Eigen::Index no = r.outer.V.rows(), ni = r.inner.V.rows();
  const mesh::MeshQuery& inner = surface.query;
  Eigen::MatrixXd constrained = Eigen::MatrixXd::Zero(r.mesh.V.rows(), 1);
  // Inner-surface vertices (the complex's) and any other tet vertex within attach_mm.
  std::vector<int> surface_of(r.mesh.V.rows(), -1);
  for (Eigen::Index k = 0; k < ni; ++k)
    if (old_to_new[no + k] >= 0) surface_of[old_to_new[no + k]] = static_cast<int>(k);
  std::vector<char> skin_vertex(r.mesh.V.rows(), 0);
  for (Eigen::Index i = 0; i < no; ++i)
    if (old_to_new[i] >= 0) skin_vertex[old_to_new[i]] = 1;
  for (Eigen::Index v = 0; v < r.mesh.V.rows(); ++v) {
    if (skin_vertex[v]) continue;
    const Eigen::Vector3d x = r.mesh.V.row(v);
    const mesh::ClosestPoint cp = inner.closest(x);
    if (cp.distance > o.attach_mm) continue;
    const int k = surface_of[v];
    bool sliding = k >= 0 ? in_u[k] : false;
    for (int c = 0; c < 3 && k < 0; ++c) sliding = sliding || in_u[r.inner.F(cp.face, c)];
    if (sliding) continue;
    Constraint c;
    c.vertex = static_cast<int>(v);
    c.bone = r.inner.face_labels[cp.face];
    c.triangle = cp.face;
    c.barycentric = cp.barycentric;
    c.point = cp.point;
    r.constraints.push_back(c);
    constrained(v, 0) = 1;
  }
  // Nails: the skin's nail labels, else found over the distal phalanges.
  std::vector<int> nail_bone(no, -1), nails;
  bool labelled = false;
  for (Eigen::Index f = 0; f < outer_kind.size(); ++f)
    if (outer_kind[f] == kInputNail) {
      labelled = true;
      for (int k = 0; k < 3; ++k) {
        const int v = r.outer.F(f, k);
        if (nail_bone[v] >= 0) continue;
        nail_bone[v] = r.inner.face_labels[inner.closest(r.outer.V.row(v).transpose()).face];
        nails.push_back(v);
      }
    }
  if (!labelled) nails = find_nails(r, in, surface, nail_bone);
  for (int v : nails) {
    Constraint c;
    c.vertex = old_to_new[v];
    c.bone = nail_bone[v];
    c.point = r.outer.V.row(v);
    c.nail = true;
    r.constraints.push_back(c);
    constrained(c.vertex, 0) = 2;
  }
  for (Eigen::Index f = 0; f < r.outer.F.rows(); ++f) {
    const int b = nail_bone[r.outer.F(f, 0)];
    if (b >= 0 && nail_bone[r.outer.F(f, 1)] == b && nail_bone[r.outer.F(f, 2)] == b) r.outer.face_labels[f] = 1000 + b;
  }
  r.mesh.point_data["constrained"] = {constrained, true};
}

void assign_materials(HandTets& r, const HandTetInputs& in, const HandTetOptions& o, const InnerSurface& surface) {
  const rig::Skeleton& S = in.skeleton;
  const mesh::MeshQuery& inner = surface.query;
  std::vector<int> crease_faces;
  for (Eigen::Index f = 0; f < r.outer.F.rows(); ++f)
    if (r.outer.face_labels[f] > 0 && r.outer.face_labels[f] < 1000) crease_faces.push_back(static_cast<int>(f));
  std::unique_ptr<mesh::MeshQuery> crease;
  if (!crease_faces.empty()) {
    Eigen::MatrixXi F(crease_faces.size(), 3);
    for (std::size_t i = 0; i < crease_faces.size(); ++i) F.row(i) = r.outer.F.row(crease_faces[i]);
    crease = std::make_unique<mesh::MeshQuery>(r.outer.V, F, "crease faces");
  }
  const std::vector<Eigen::Vector3d>& dorsal = surface.dorsal;
  const auto& table = o.materials.regions;
  const std::string palmar = table.count("palmar") ? "palmar" : "default";
  const Eigen::Index nt = r.mesh.T.rows();
  std::vector<std::string> region(nt);
  tbb::parallel_for(Eigen::Index(0), nt, [&](Eigen::Index t) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 4; ++k) c += r.mesh.V.row(r.mesh.T(t, k)).transpose() / 4.0;
    if (crease) {
      const mesh::ClosestPoint cp = crease->closest(c);
      if (cp.distance < o.crease_depth_mm) {
        const std::string joint = "crease:" + S.joints[r.outer.face_labels[crease_faces[cp.face]] - 1].name;
        region[t] = table.count(joint) ? joint : "crease";
        return;
      }
    }
    const mesh::ClosestPoint bp = inner.closest(c);
    region[t] = (c - bp.point).dot(dorsal[r.inner.face_labels[bp.face]]) > 0 ? "dorsal" : palmar;
  });
  std::map<std::string, int> index;
  r.mesh.materials.clear();
  for (const auto& [name, m] : table) {
    if (name == "palmar" && palmar != "palmar") continue;
    index[name] = static_cast<int>(r.mesh.materials.size());
    r.mesh.materials.push_back(m);
  }
  Eigen::MatrixXd mat(nt, 1), E(nt, 1), nu(nt, 1), rho(nt, 1);
  json counts = json::object();
  for (Eigen::Index t = 0; t < nt; ++t) {
    const int i = index.at(region[t]);
    const Material& m = r.mesh.materials[i];
    mat(t, 0) = i;
    E(t, 0) = m.youngs_pa;
    nu(t, 0) = m.poisson;
    rho(t, 0) = m.density;
    counts[region[t]] = counts.value(region[t], 0) + 1;
  }
  r.mesh.cell_data["material"] = {mat, true};
  r.mesh.cell_data["E_Pa"] = {E, false};
  r.mesh.cell_data["nu"] = {nu, false};
  r.mesh.cell_data["density"] = {rho, false};
  r.figures["tets_per_material"] = counts;
}

void summarise(HandTets& r, const rig::Skeleton& S) {
  const TetStats st = tet_stats(r.mesh.V, r.mesh.T);
  r.figures["tets"] = st.tets;
  r.figures["vertices"] = st.vertices;
  r.figures["quality"] = {{"min_dihedral_deg", st.min_dihedral_deg}, {"max_radius_edge", st.max_radius_edge},
                          {"min_radius_ratio", st.min_radius_ratio}, {"mean_radius_ratio", st.mean_radius_ratio},
                          {"inverted", st.inverted},                 {"degenerate", st.degenerate},
                          {"volume_mm3", st.volume},                 {"tets_below_5deg", st.dihedral_below_5deg},
                          {"tets_below_10deg", st.dihedral_below_10deg}};
  json per_bone = json::object(), nails = json::object();
  for (const Constraint& c : r.constraints) {
    json& j = c.nail ? nails : per_bone;
    j[S.bones[c.bone].name] = j.value(S.bones[c.bone].name, 0) + 1;
  }
  json without = json::array();
  for (std::size_t b = 0; b < S.bones.size(); ++b) {
    bool present = false;
    for (Eigen::Index f = 0; f < r.inner.F.rows() && !present; ++f) present = r.inner.face_labels[f] == int(b);
    if (present && !per_bone.contains(S.bones[b].name)) without.push_back(S.bones[b].name);
  }
  r.figures["constraints"] = {{"per_bone", per_bone}, {"nails", nails}, {"bones_without", without},
                              {"total", r.constraints.size()}};
  json area = json::object();
  for (Eigen::Index f = 0; f < r.outer.F.rows(); ++f) {
    const int l = r.outer.face_labels[f];
    if (l <= 0 || l >= 1000) continue;
    const std::string& j = S.joints[l - 1].name;
    area[j] = area.value(j, 0.0) + face_area(r.outer, f);
  }
  r.figures["crease_area_mm2"] = area;
}

}  // namespace hand::tet::detail
