// hphantom --bones: the hand's bones from real meshes (such as MyoHand's), placed by a JSON
// file. Each bone's local frame, length, widths and head are measured from its mesh, its
// shape is the mesh's sampled signed distance; soft tissue and tendons follow as usual.
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "anatomy.h"
#include "hand/core/error.h"
#include "hand/core/progress.h"
#include "hand/io/json.h"
#include "hand/io/mesh_io.h"
#include "hand/mesh/signed_distance.h"
#include "hand/phantom/phantom.h"

namespace hand::phantom {

std::string myohand_bone_name(const std::string& myo) {
  if (myo == "thumbprox") return "prox1";
  if (myo == "thumbdist") return "dist1";
  for (const char* kind : {"mc", "proxph", "midph", "distph"})
    if (myo.size() > 1 && myo.substr(1) == kind) {
      const std::string k = kind;
      return (k == "mc" ? "mc" : k == "proxph" ? "prox" : k == "midph" ? "mid" : "dist") + myo.substr(0, 1);
    }
  return myo;  // carpals share their names
}

namespace {

using nlohmann::json;
constexpr double kGridMm = 0.35;   // signed-distance grid spacing (trilinear error ~h²/8R: 0.01 mm)
constexpr double kMarginMm = 1.5;  // grid margin around each mesh

Eigen::Vector3d centroid(const Eigen::MatrixXd& V) { return V.colwise().mean().transpose(); }

// Unit principal axes of the points, by ascending variance (columns).
Eigen::Matrix3d principal_axes(const Eigen::MatrixXd& V) {
  const Eigen::MatrixXd C = V.rowwise() - V.colwise().mean();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C.transpose() * C);
  return es.eigenvectors();
}

// The 4x4 `key` of entry `bone`: finite, a rotation (orthonormal, det +1) and a translation.
Eigen::Isometry3d read_rigid(const json& e, const std::string& bone, const std::string& file) {
  const std::string where = "bone '" + bone + "': to_hand_frame ";
  if (!e.contains("to_hand_frame") || !e["to_hand_frame"].is_array() || e["to_hand_frame"].size() != 4)
    throw Error(file, where + "must be a 4x4 matrix (4 rows of 4 numbers)");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    const json& row = e["to_hand_frame"][r];
    if (!row.is_array() || row.size() != 4) throw Error(file, where + "must be a 4x4 matrix (4 rows of 4 numbers)");
    for (int c = 0; c < 4; ++c) {
      if (!row[c].is_number()) throw Error(file, where + "has a non-number at row " + std::to_string(r));
      M(r, c) = row[c].get<double>();
    }
  }
  if (!M.allFinite()) throw Error(file, where + "has a non-finite entry");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    throw Error(file, where + "must have the last row 0 0 0 1");
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 || R.determinant() < 0)
    throw Error(file, where + "must be rigid (a rotation and a translation; scale goes in scale_to_mm)");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

struct Placed {
  std::string file;
  TriMesh mesh;  // in the placement's frame, mm
};

// placement.json and its meshes, in skeleton order.
std::vector<Placed> read_placement(const rig::Skeleton& S, const std::string& dir) {
  const std::string file = (std::filesystem::path(dir) / "placement.json").string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    throw Error(file, "no such file (--bones DIR must hold placement.json)");
  const json P = io::read_json(file);
  if (!P.is_object() || !P.contains("bones") || !P["bones"].is_object())
    throw Error(file, "needs an object \"bones\": {name: {file, scale_to_mm, to_hand_frame}}");
  std::vector<Placed> out(S.bones.size());
  std::vector<std::string> given(S.bones.size());
  for (const auto& [name, e] : P["bones"].items()) {
    int b = S.bone_index(name);
    if (b < 0) b = S.bone_index(myohand_bone_name(name));
    if (b < 0) throw Error(file, "bone '" + name + "' is not in the skeleton (nor a MyoHand name of one)");
    if (!given[b].empty())
      throw Error(file, "bones '" + given[b] + "' and '" + name + "' are both " + S.bones[b].name);
    given[b] = name;
    if (!e.is_object() || !e.contains("file") || !e["file"].is_string())
      throw Error(file, "bone '" + name + "' needs \"file\" (a mesh path relative to " + dir + ")");
    if (!e.contains("scale_to_mm") || !e["scale_to_mm"].is_number() ||
        !std::isfinite(e["scale_to_mm"].get<double>()) || !(e["scale_to_mm"].get<double>() > 0))
      throw Error(file, "bone '" + name + "': scale_to_mm must be a finite number > 0");
    const double scale = e["scale_to_mm"].get<double>();
    const Eigen::Isometry3d T = read_rigid(e, name, file);
    Placed& p = out[b];
    p.file = (std::filesystem::path(dir) / e["file"].get<std::string>()).string();
    if (!std::filesystem::is_regular_file(p.file, ec))
      throw Error(p.file, "no such mesh file (bone '" + name + "' in " + file + ")");
    p.mesh = io::read_mesh(p.file);
    if (p.mesh.F.rows() < 4 || p.mesh.V.rows() < 4)
      throw Error(p.file, "degenerate mesh: " + std::to_string(p.mesh.F.rows()) + " faces");
    p.mesh.V = ((scale * p.mesh.V) * T.linear().transpose()).rowwise() + T.translation().transpose();
    const Eigen::Vector3d ext = p.mesh.V.colwise().maxCoeff() - p.mesh.V.colwise().minCoeff();
    if (!ext.allFinite() || ext.minCoeff() < 1.0 || ext.maxCoeff() > 300.0)
      throw Error(p.file, "degenerate mesh: its extent " + std::to_string(ext.x()) + " x " +
                              std::to_string(ext.y()) + " x " + std::to_string(ext.z()) +
                              " mm (after scale_to_mm) is not that of a hand bone (1-300 mm)");
  }
  std::string missing;
  for (std::size_t b = 0; b < S.bones.size(); ++b)
    if (given[b].empty()) missing += (missing.empty() ? "" : ", ") + S.bones[b].name;
  if (!missing.empty()) throw Error(file, "no mesh for bones: " + missing);
  return out;
}

// A long bone's axis: through the centroids of its proximal and distal fifths along the
// principal axis, pointing away from `from` (the parent), with the base point on it.
struct LongAxis {
  Eigen::Vector3d base, dir;
};
LongAxis long_axis(const Eigen::MatrixXd& V, const Eigen::Vector3d& from) {
  const Eigen::Vector3d c = centroid(V);
  Eigen::Vector3d d = principal_axes(V).col(2);
  if (d.dot(c - from) < 0) d = -d;
  const Eigen::VectorXd t = (V.rowwise() - c.transpose()) * d;
  const double lo = t.minCoeff(), hi = t.maxCoeff(), cut = 0.2 * (hi - lo);
  Eigen::Vector3d cb = Eigen::Vector3d::Zero(), ch = Eigen::Vector3d::Zero();
  int nb = 0, nh = 0;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    if (t[i] < lo + cut) cb += V.row(i).transpose(), ++nb;
    if (t[i] > hi - cut) ch += V.row(i).transpose(), ++nh;
  }
  cb /= std::max(nb, 1);
  ch /= std::max(nh, 1);
  LongAxis a;
  a.dir = (ch - cb).normalized();
  const double base = (V * a.dir).minCoeff();
  a.base = cb + (base - cb.dot(a.dir)) * a.dir;
  return a;
}

// Least-squares sphere through points: |p|² = 2 c·p + (r² - |c|²).
bool fit_sphere(const std::vector<Eigen::Vector3d>& P, Eigen::Vector3d& c, double& r) {
  if (P.size() < 8) return false;
  Eigen::MatrixXd A(P.size(), 4);
  Eigen::VectorXd b(P.size());
  for (std::size_t i = 0; i < P.size(); ++i) {
    A.row(i) << 2 * P[i].x(), 2 * P[i].y(), 2 * P[i].z(), 1.0;
    b[i] = P[i].squaredNorm();
  }
  const Eigen::Vector4d x = (A.transpose() * A).ldlt().solve(A.transpose() * b);
  c = x.head<3>();
  const double r2 = x[3] + c.squaredNorm();
  if (!x.allFinite() || !(r2 > 0)) return false;
  r = std::sqrt(r2);
  return true;
}

// Half extents in local x and z of the vertices within `half` of height y.
Eigen::Vector2d half_widths(const Eigen::MatrixXd& L, double y, double half) {
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (Eigen::Index i = 0; i < L.rows(); ++i)
    if (std::abs(L(i, 1) - y) <= half) {
      lo = lo.cwiseMin(Eigen::Vector2d(L(i, 0), L(i, 2)));
      hi = hi.cwiseMax(Eigen::Vector2d(L(i, 0), L(i, 2)));
    }
  return hi.x() < lo.x() ? Eigen::Vector2d(1, 1) : Eigen::Vector2d(0.5 * (hi - lo));
}

// A long bone's sizes from its vertices in its local frame (base at y = 0).
void measure_long_bone(const Eigen::MatrixXd& L, BoneShape& b) {
  b.length = L.col(1).maxCoeff();
  const Eigen::Vector2d mid = half_widths(L, 0.5 * b.length, std::max(1.0, 0.1 * b.length));
  b.shaft_rx = mid.x();
  b.shaft_rz = mid.y();
  const Eigen::Vector2d base = half_widths(L, 0.075 * b.length, 0.075 * b.length);
  b.base_radii = Eigen::Vector3d(base.x(), std::min(4.0, 0.15 * b.length), base.y());
  // The midline: section centroids at every mm.
  const int n = static_cast<int>(std::floor(b.length)) + 1;
  b.midline.assign(n, Eigen::Vector2d::Zero());
  std::vector<int> count(n, 0);
  for (Eigen::Index i = 0; i < L.rows(); ++i) {
    const int s = std::clamp(static_cast<int>(std::lround(L(i, 1))), 0, n - 1);
    b.midline[s] += Eigen::Vector2d(L(i, 0), L(i, 2));
    ++count[s];
  }
  for (int s = 0; s < n; ++s)
    if (count[s]) b.midline[s] /= count[s];
  for (int s = 0; s < n; ++s)  // sections without vertices: the nearest one below (or above)
    if (!count[s]) {
      int k = s;
      while (k >= 0 && !count[k]) --k;
      if (k < 0) {
        k = s;
        while (k < n && !count[k]) ++k;
      }
      if (k >= 0 && k < n) b.midline[s] = b.midline[k];
    }
  // The head: a sphere fitted to the distal cap (the articular surface of the next joint).
  const double cap = std::clamp(0.2 * b.length, 3.0, 8.0);
  std::vector<Eigen::Vector3d> P;
  for (Eigen::Index i = 0; i < L.rows(); ++i)
    if (L(i, 1) > b.length - cap) P.push_back(L.row(i).transpose());
  const Eigen::Vector2d head = half_widths(L, b.length - 0.5 * cap, 0.5 * cap);
  Eigen::Vector3d c;
  double r = 0;
  const double widest = head.maxCoeff();
  if (fit_sphere(P, c, r) && r > 0.5 * head.minCoeff() && r < 1.5 * widest && c.y() > 0.5 * b.length &&
      c.y() < b.length && std::hypot(c.x(), c.z()) < widest) {
    b.head_radius = r;
    b.mesh_head = c;
  } else {
    b.head_radius = 0.5 * (head.x() + head.y());
    const Eigen::Vector2d m = b.midline.back();
    b.mesh_head = Eigen::Vector3d(m.x(), b.length - b.head_radius, m.y());
  }
}

}  // namespace

Anatomy build_mesh_anatomy(const rig::Skeleton& S, const std::string& dir, nlohmann::json* figures) {
  std::vector<Placed> placed = read_placement(S, dir);
  const std::string file = (std::filesystem::path(dir) / "placement.json").string();
  Anatomy A;
  A.skeleton = S;
  const int nb = static_cast<int>(S.bones.size());
  A.bones.resize(nb);
  for (int b = 0; b < nb; ++b) A.bones[b].name = S.bones[b].name;
  // Long bones are the children of joints; the others (carpals) sit in the wrist.
  std::vector<char> long_bone(nb, 0);
  for (const auto& j : S.joints) long_bone[j.child] = 1;
  auto idx = [&](const std::string& n) { return required_bone(S, n); };
  auto cen = [&](int b) { return centroid(placed[b].mesh.V); };

  // The phantom's world frame (x ulnar, y distal, z dorsal for a right hand, palm down; the
  // third metacarpal's base at the origin), whatever frame the placement uses.
  const int mc3 = idx("mc3");
  const LongAxis a3 = long_axis(placed[mc3].mesh.V, cen(S.bones[mc3].parent));
  Eigen::Vector3d x = cen(idx("mc5")) - cen(idx("mc2"));
  x = (x - x.dot(a3.dir) * a3.dir).normalized();
  Eigen::Isometry3d W = Eigen::Isometry3d::Identity();
  W.linear().row(0) = x.transpose();
  W.linear().row(1) = a3.dir.transpose();
  W.linear().row(2) = x.cross(a3.dir).transpose();
  W.translation() = -(W.linear() * a3.base);
  if ((W * cen(idx("mc1"))).x() > (W * cen(idx("mc2"))).x())
    throw Error(file, "the bones form a left hand (the thumb is on the little finger's side of the "
                      "index); hphantom builds right hands: mirror the meshes");
  for (auto& p : placed) p.mesh.V = ((p.mesh.V * W.linear().transpose()).rowwise() + W.translation().transpose()).eval();

  // The thumb's dorsal direction: its phalanges' thinnest axis, towards the nail (radial and
  // dorsal). Fingers: the hand's dorsal axis.
  std::set<int> thumb;
  for (int b = idx("mc1"); b >= 0;) {
    thumb.insert(b);
    int next = -1;
    for (int c = 0; c < nb; ++c)
      if (S.bones[c].parent == b) next = c;
    b = next;
  }
  Eigen::MatrixXd TV(placed[idx("prox1")].mesh.V.rows() + placed[idx("dist1")].mesh.V.rows(), 3);
  TV << placed[idx("prox1")].mesh.V, placed[idx("dist1")].mesh.V;
  Eigen::Vector3d thumb_up = principal_axes(TV).col(0);
  if (thumb_up.dot(Eigen::Vector3d(-0.8, 0, 0.6)) < 0) thumb_up = -thumb_up;

  json bones = json::object();
  Progress progress("bone signed distances", nb);
  for (int b = 0; b < nb; ++b) {
    BoneShape& bone = A.bones[b];
    const Eigen::MatrixXd& V = placed[b].mesh.V;
    if (long_bone[b]) {
      const int parent = S.bones[b].parent;
      const LongAxis a = long_axis(V, parent >= 0 ? cen(parent) : Eigen::Vector3d(0, -1e3, 0));
      bone.to_world = bone_frame(a.base, a.dir, thumb.count(b) ? thumb_up : Eigen::Vector3d(0, 0, 1));
    } else {
      bone.carpal = true;
      bone.to_world = Eigen::Isometry3d::Identity();
      bone.to_world.translation() = 0.5 * (V.colwise().minCoeff() + V.colwise().maxCoeff()).transpose();
    }
    TriMesh local = placed[b].mesh;
    const Eigen::Isometry3d to_local = bone.to_world.inverse();
    local.V = ((V * to_local.linear().transpose()).rowwise() + to_local.translation().transpose()).eval();
    bone.mesh_box = Eigen::AlignedBox3d(local.V.colwise().minCoeff().transpose(),
                                        local.V.colwise().maxCoeff().transpose());
    if (long_bone[b]) {
      measure_long_bone(local.V, bone);
      set_long_bone_cortex(bone);
    } else {
      bone.radii = 0.5 * bone.mesh_box.sizes();
      bone.cortex_end = 0.6;
    }
    auto grid = std::make_shared<Volume>();
    grid->spacing = Eigen::Vector3d::Constant(kGridMm);
    grid->origin = bone.mesh_box.min() - Eigen::Vector3d::Constant(kMarginMm);
    for (int a = 0; a < 3; ++a)
      grid->dims[a] = static_cast<int>(std::ceil((bone.mesh_box.sizes()[a] + 2 * kMarginMm) / kGridMm)) + 1;
    const mesh::SignedDistanceSummary sd = mesh::signed_distance_grid(local, *grid, placed[b].file);
    bone.sdf = grid;
    json f = {{"file", placed[b].file},
              {"volume_mm3", std::pow(kGridMm, 3) * static_cast<double>(sd.inside)},
              {"watertight", sd.watertight},
              {"grid", {grid->dims.x(), grid->dims.y(), grid->dims.z()}}};
    if (!sd.watertight) {
      f["boundary_edges"] = sd.boundary_edges;
      f["nonmanifold_edges"] = sd.nonmanifold_edges;
      f["misoriented_edges"] = sd.misoriented_edges;
      f["closing_mm"] = sd.closing_mm;
    }
    if (long_bone[b]) {
      f["length_mm"] = bone.length;
      f["head_radius_mm"] = bone.head_radius;
      f["shaft_half_widths_mm"] = {bone.shaft_rx, bone.shaft_rz};
    }
    bones[bone.name] = f;
    progress.advance();
  }
  progress.finish();

  // Joint gaps as placed: the smallest distance between the two bones' surfaces (sampled at
  // each one's vertices against the other's signed distance; negative: they overlap).
  json gaps = json::object();
  std::vector<double> finger_gaps;
  for (const auto& j : S.joints) {
    double gap = 1e9;
    for (auto [from, to] : {std::pair{j.child, j.parent}, std::pair{j.parent, j.child}}) {
      const Eigen::Isometry3d to_local = A.bones[to].to_world.inverse();
      const Eigen::MatrixXd& V = placed[from].mesh.V;
      for (Eigen::Index i = 0; i < V.rows(); ++i)
        gap = std::min(gap, A.bones[to].outer(to_local * Eigen::Vector3d(V.row(i).transpose())));
    }
    gaps[j.name] = gap;
    if (!A.bones[j.parent].carpal) finger_gaps.push_back(gap);
  }
  // The cartilage around the heads spans the typical gap.
  if (!finger_gaps.empty()) {
    std::nth_element(finger_gaps.begin(), finger_gaps.begin() + finger_gaps.size() / 2, finger_gaps.end());
    A.joint_gap = std::clamp(finger_gaps[finger_gaps.size() / 2], 0.5, 3.0);
  }
  add_soft_tissue(A);
  // That soft tissue is sized for the procedural bones; real ones reach farther in places
  // (an arched palm, a prominent pisiform): each bone gets a cover of fat and skin as well.
  const double cover = A.skin_thickness + 2.0;
  for (int b = 0; b < nb; ++b) {
    const BoneShape& bone = A.bones[b];
    const Eigen::Vector3d c = bone.mesh_box.center(), h = 0.5 * bone.mesh_box.sizes();
    SoftPart part;
    part.bone = b;
    if (bone.carpal) {
      part.ellipsoid = true;
      part.center = c;
      part.radii = h + Eigen::Vector3d::Constant(cover);
    } else {
      const double end = std::min(h.x(), h.z());
      part.a = Eigen::Vector3d(c.x(), bone.mesh_box.min().y() + end, c.z());
      part.b = Eigen::Vector3d(c.x(), bone.mesh_box.max().y() - end, c.z());
      part.radii = Eigen::Vector3d(h.x() + cover, 0, h.z() + cover);
    }
    A.soft.push_back(part);
  }
  if (figures) {
    (*figures)["bones_dir"] = dir;
    (*figures)["bones"] = bones;
    (*figures)["joint_gaps_mm"] = gaps;
    json M = json::array();
    for (int r = 0; r < 4; ++r) M.push_back({W(r, 0), W(r, 1), W(r, 2), W(r, 3)});
    (*figures)["world_from_placement"] = M;  // 4x4, placement frame -> phantom world
  }
  return A;
}

}  // namespace hand::phantom
