#include "hand/sim/simulate.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/io/csv.h"
#include "hand/mesh/mesh_query.h"
#include "hand/sim/contact.h"
#include "hand/skin/lbs.h"
#include "hand/subject/subject.h"

namespace hand::sim {
namespace fs = std::filesystem;

namespace {

// The faces of inner.ply that belong to the listed bones.
Eigen::MatrixXi faces_of_bones(const TriMesh& inner, const std::set<int>& bones) {
  std::vector<int> keep;
  for (int f = 0; f < inner.F.rows(); ++f)
    if (inner.face_labels.size() && bones.count(inner.face_labels[f])) keep.push_back(f);
  Eigen::MatrixXi F(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) F.row(static_cast<Eigen::Index>(i)) = inner.F.row(keep[i]);
  return F;
}

// How far the rig at all angles 0 moves the neutral bones (its fit error there): said when
// over 0.1 mm, since the frames are driven relative to that pose (rig::neutral_kinematics).
void report_zero_pose(const SimInputs& in) {
  std::vector<Eigen::MatrixXd> points(in.skeleton.bones.size());
  std::vector<std::vector<int>> corners(in.skeleton.bones.size());
  for (Eigen::Index f = 0; f < in.inner.F.rows(); ++f) {
    const int b = in.inner.face_labels.size() ? in.inner.face_labels[f] : -1;
    if (b >= 0 && b < static_cast<int>(corners.size())) corners[static_cast<std::size_t>(b)].push_back(in.inner.F(f, 0));
  }
  for (std::size_t b = 0; b < corners.size(); ++b) {
    points[b].resize(static_cast<Eigen::Index>(corners[b].size()), 3);
    for (std::size_t i = 0; i < corners[b].size(); ++i) points[b].row(static_cast<Eigen::Index>(i)) = in.inner.V.row(corners[b][i]);
  }
  int bone = -1;
  const double d = rig::zero_pose_offset(rig::forward_kinematics(in.skeleton, in.rig, {}), points, bone);
  if (d > 0.1)
    log::info(in.rig_path + ": at all angles 0 the rig moves bone '" + in.skeleton.bones[static_cast<std::size_t>(bone)].name +
              "' up to " + fixed(d, 2) + " mm from the neutral pose (its fit error there); the frames are driven "
              "relative to that pose, so frame 0 is the rest shape");
}

// A rig of another subject puts its joint centres away from these bones.
void check_rig_matches_bones(const SimInputs& in) {
  for (const rig::RigJoint& j : in.rig.joints) {
    if (j.dofs == 0) continue;
    const std::set<int> bones = {in.skeleton.bone_index(j.parent), in.skeleton.bone_index(j.child)};
    const Eigen::MatrixXi F = faces_of_bones(in.inner, bones);
    if (F.rows() == 0) continue;
    const double d = mesh::MeshQuery(in.inner.V, F, "bones of joint " + j.name).distance(j.center);
    if (d > 15.0)
      throw Error(in.rig_path, "joint '" + j.name + "' has its centre " + fixed(d, 1) + " mm from bones '" + j.parent +
                                   "' and '" + j.child + "' of " + in.tet_dir +
                                   " (the rig and the tets are of different subjects or neutral poses)");
  }
  report_zero_pose(in);
}

double max_abs_change(const rig::Angles& a, const rig::Angles& b) {
  double m = 0;
  auto get = [](const rig::Angles& q, const std::string& k) {
    auto it = q.find(k);
    return it == q.end() ? 0.0 : it->second;
  };
  for (const auto& [k, v] : a) m = std::max(m, std::abs(v - get(b, k)));
  for (const auto& [k, v] : b) m = std::max(m, std::abs(v - get(a, k)));
  return m;
}

rig::Angles blend(const rig::Angles& a, const rig::Angles& b, double s) {
  rig::Angles out = a;
  for (auto& [k, v] : out) v *= 1 - s;
  for (const auto& [k, v] : b) out[k] += s * v;
  return out;
}

}  // namespace

SimInputs read_sim_inputs(const std::string& tet_dir, const std::string& rig_path, const std::string& skeleton_path) {
  SimInputs in;
  in.tet_dir = tet_dir;
  in.rig_path = rig_path;
  in.skeleton = rig::load_skeleton(skeleton_path);
  in.rig = rig::load_rig(rig_path, in.skeleton);
  const fs::path dir(tet_dir);
  in.mesh = io::read_tet_mesh((dir / "hand.vtu").string());
  in.inner = io::read_mesh((dir / "inner.ply").string());
  const int nb = static_cast<int>(in.skeleton.bones.size());
  for (int f = 0; f < in.inner.face_labels.size(); ++f)
    if (in.inner.face_labels[f] < 0 || in.inner.face_labels[f] >= nb)
      throw Error((dir / "inner.ply").string(), "face " + std::to_string(f) + " has bone label " +
                                                    std::to_string(in.inner.face_labels[f]) + ", the skeleton has " +
                                                    std::to_string(nb) + " bones");
  if (in.inner.face_labels.size() != in.inner.F.rows())
    throw Error((dir / "inner.ply").string(), "no bone label per face (not written by htet?)");
  in.constraints = load_constraints((dir / "constraints.json").string(), in.skeleton, static_cast<int>(in.mesh.V.rows()));
  if (in.constraints.empty()) throw Error((dir / "constraints.json").string(), "no constraints: nothing holds the tissue");
  check_rig_matches_bones(in);
  return in;
}

// ------------------------------------------------------------------ Simulator

struct Simulator::Impl {
  const SimInputs& in;
  SimOptions o;
  std::unique_ptr<ElasticModel> model;
  std::unique_ptr<BoneCollider> bones;
  std::unique_ptr<SkinCollider> skin;
  skin::SkinWeights weights;  // harmonic bone weights of the tet vertices (the predictor)
  std::unique_ptr<CholmodSolver> chol;  // kept across frames: the analysis is done once
  std::vector<std::vector<int>> neighbours;  // tet-mesh edges per vertex
  std::vector<char> held;                    // constrained vertices

  // The corners of the tets that P inverts.
  std::vector<int> inverted_corners(const Eigen::MatrixXd& P) const {
    const Eigen::MatrixXi& T = model->tets();
    std::vector<int> bad;
    for (Eigen::Index t = 0; t < T.rows(); ++t) {
      Eigen::Matrix<double, 3, 4> x;
      for (int k = 0; k < 4; ++k) x.col(k) = P.row(T(t, k)).transpose();
      if (!(deformation_gradient(x, model->rest()[static_cast<std::size_t>(t)].Dm_inv).determinant() > 0))
        for (int k = 0; k < 4; ++k) bad.push_back(T(t, k));
    }
    return bad;
  }

  // Where the blend X + D inverts a few tets (a crease squeezed further), it is faded out
  // towards them: a_v = min(1, rings from them / R), R = 4, 8, 16, 32 until no tet inverts.
  // False if tets stay inverted.
  bool fade_near_inversions(const Eigen::MatrixXd& X, const Eigen::MatrixXd& D, Eigen::MatrixXd& P) const {
    std::vector<int> frontier = inverted_corners(P);
    if (frontier.empty()) return true;
    std::vector<int> ring(static_cast<std::size_t>(X.rows()), -1);
    for (int v : frontier) ring[static_cast<std::size_t>(v)] = 0;
    for (int r = 1; r <= 32 && !frontier.empty(); ++r) {  // breadth-first rings
      std::vector<int> next;
      for (int v : frontier)
        for (int u : neighbours[static_cast<std::size_t>(v)])
          if (ring[static_cast<std::size_t>(u)] < 0) {
            ring[static_cast<std::size_t>(u)] = r;
            next.push_back(u);
          }
      frontier.swap(next);
    }
    for (int R = 4; R <= 32; R *= 2) {
      for (Eigen::Index v = 0; v < X.rows(); ++v) {
        const int k = ring[static_cast<std::size_t>(v)];
        const double a = k < 0 || k >= R ? 1.0 : static_cast<double>(k) / R;
        P.row(v) = X.row(v) + a * D.row(v);
      }
      if (model->min_jacobian(P) > 0) {
        log::verbose("predictor: faded over " + std::to_string(R) + " rings around inverted tets");
        return true;
      }
    }
    return false;
  }

  // The start of a solve: X at bones B_from carried to bones B_to by blending the bones'
  // relative motions with the harmonic weights (linear blend skinning of the last solution),
  // so that every constrained vertex starts on its target and the tissue between follows.
  // As much of it as inverts no tet.
  void predict(const std::vector<rig::Rigid>& B_from, const std::vector<rig::Rigid>& B_to, Eigen::MatrixXd& X) const {
    std::vector<Eigen::Isometry3d> M(B_to.size());
    for (std::size_t b = 0; b < B_to.size(); ++b) M[b] = B_to[b] * B_from[b].inverse();
    Eigen::MatrixXd P = skin::lbs(X, weights, M);
    if (fade_near_inversions(X, P - X, P)) {
      X.swap(P);
      return;
    }
    // Still tangled: the largest part of the blend that inverts no tet; Newton does the rest.
    const Eigen::MatrixXd D = skin::lbs(X, weights, M) - X;
    for (double a = 0.5; a > 1e-3; a *= 0.5) {
      P = X + a * D;
      if (model->min_jacobian(P) > 0) {
        log::verbose("predictor: " + fixed(a, 4) + " of the blend (the whole of it inverts tets)");
        X.swap(P);
        return;
      }
    }
  }
};

Simulator::Simulator(const SimInputs& in, const SimOptions& o) : impl_(new Impl{in, o, nullptr, nullptr, nullptr, {}, std::make_unique<CholmodSolver>(), {}, {}}) {
  try {
    impl_->model = std::make_unique<ElasticModel>(in.mesh);
  } catch (const Error& e) {
    throw Error((fs::path(in.tet_dir) / "hand.vtu").string(), e.what());
  }
  const std::size_t nv = static_cast<std::size_t>(in.mesh.V.rows());
  std::vector<char> free(nv, 1), on_bone(nv, 0);
  for (const BoneConstraint& c : in.constraints) {
    free[static_cast<std::size_t>(c.vertex)] = 0;
    if (!c.nail) on_bone[static_cast<std::size_t>(c.vertex)] = 1;
  }
  if (o.bone_collision) {
    impl_->bones = std::make_unique<BoneCollider>(in.inner, static_cast<int>(in.skeleton.bones.size()), free, in.mesh.V);
    if (const int n = impl_->bones->inside_at_rest())
      log::info(std::to_string(n) + " free tissue vertices lie inside a bone at rest (where bones touch or coarse "
                "meshes overlap): never in contact with that bone");
  }
  impl_->held.assign(nv, 0);
  for (const BoneConstraint& c : in.constraints) impl_->held[static_cast<std::size_t>(c.vertex)] = 1;
  impl_->neighbours.resize(nv);
  for (Eigen::Index t = 0; t < in.mesh.T.rows(); ++t)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        if (a != b) impl_->neighbours[static_cast<std::size_t>(in.mesh.T(t, a))].push_back(in.mesh.T(t, b));
  for (auto& n : impl_->neighbours) {
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
  }
  skin::WeightOptions wo;
  wo.max_influences = 0;
  impl_->weights = skin::harmonic_bone_weights(in.mesh.V, in.mesh.T, in.constraints,
                                               static_cast<int>(in.skeleton.bones.size()), wo);
  if (o.self_collision)
    impl_->skin = std::make_unique<SkinCollider>(in.mesh.V, skin_faces(in.mesh.T, on_bone), o.self_exclusion_mm,
                                                 o.self_search_mm);
}

Simulator::~Simulator() = default;
const ElasticModel& Simulator::model() const { return *impl_->model; }
const Eigen::MatrixXd& Simulator::rest() const { return impl_->in.mesh.V; }

std::vector<rig::Rigid> Simulator::bones(const rig::Angles& angles) const {
  return rig::neutral_kinematics(impl_->in.skeleton, impl_->in.rig, angles);
}

void Simulator::tet_fields(const Eigen::MatrixXd& X, Eigen::VectorXd& J, Eigen::VectorXd& psi) const {
  const Eigen::MatrixXi& T = impl_->model->tets();
  const auto& rest = impl_->model->rest();
  J.resize(T.rows());
  psi.resize(T.rows());
  tbb::parallel_for(Eigen::Index(0), T.rows(), [&](Eigen::Index t) {
    Eigen::Matrix<double, 3, 4> x;
    for (int k = 0; k < 4; ++k) x.col(k) = X.row(T(t, k)).transpose();
    const TetRest& r = rest[static_cast<std::size_t>(t)];
    J[t] = deformation_gradient(x, r.Dm_inv).determinant();
    psi[t] = tet_energy(x, r) / r.volume;
  });
}

FrameResult Simulator::solve(const rig::Angles& from, const rig::Angles& to, Eigen::MatrixXd& X) const {
  const auto t0 = std::chrono::steady_clock::now();
  const Impl& m = *impl_;
  FrameResult r;
  r.continuation_steps = std::max(1, static_cast<int>(std::ceil(max_abs_change(from, to) / m.o.continuation_deg - 1e-9)));
  r.converged = true;
  std::vector<rig::Rigid> B;
  const ContactSearch contacts = [&](const Eigen::MatrixXd& Y, std::vector<PlanePenalty>& out) {
    if (m.bones) m.bones->detect(Y, B, m.o.contact_stiffness, out);
    if (m.skin) m.skin->detect(Y, m.o.contact_stiffness, out);
  };
  B = bones(from);
  for (int s = 1; s <= r.continuation_steps; ++s) {
    const std::vector<rig::Rigid> B_from = B;
    B = bones(blend(from, to, static_cast<double>(s) / r.continuation_steps));
    if (m.o.predict) m.predict(B_from, B, X);
    const std::vector<Spring> springs = bone_springs(m.in.constraints, B, m.o.spring);
    r.solve = static_solve(*m.model, springs, m.o.solve, X, contacts, m.chol.get());
    r.newton_iterations += r.solve.iterations;
    r.factorize_seconds += r.solve.factorize_seconds;
    r.assemble_seconds += r.solve.assemble_seconds;
    r.contact_seconds += r.solve.contact_seconds;
    r.factorizations += r.solve.factorizations;
    r.cg_iterations += r.solve.cg_iterations;
    r.converged = r.converged && r.solve.status == SolveStatus::Converged;
  }
  if (!(r.solve.min_J > 0)) {  // the line search keeps every J > 0: counted only if not
    Eigen::VectorXd J, psi;
    tet_fields(X, J, psi);
    r.inverted = static_cast<int>((J.array() <= 0).count());
  }
  std::vector<PlanePenalty> found;
  if (m.bones) {
    const ContactReport c = m.bones->detect(X, B, m.o.contact_stiffness, found);
    r.max_penetration_mm = c.max_depth_mm;
    r.penetrating_vertex = c.deepest_vertex;
    if (c.deepest_surface >= 0) r.penetrated_bone = m.in.skeleton.bones[static_cast<std::size_t>(c.deepest_surface)].name;
  }
  if (m.skin) {
    const ContactReport c = m.skin->detect(X, m.o.contact_stiffness, found);
    r.self_contacts = c.contacts;
    r.max_self_penetration_mm = std::max(c.max_depth_mm, c.max_passed_mm);
    r.folded_through = c.passed;
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// ------------------------------------------------------------------ paths

std::string resolve_sim_paths(SimPaths& p, bool skinning) {
  if (p.subject.empty() == p.tet.empty()) return "give --subject DIR, or --tet TET_DIR with --rig and --out (see --help)";
  if (p.subject.empty()) {
    if (p.rig.empty() || p.out.empty()) return "explicit mode needs --tet, --rig and --out (see --help)";
    if (p.skeleton.empty()) p.skeleton = (fs::path(p.tet).parent_path() / "skeleton.json").string();
    if (p.surface.empty()) p.surface = (fs::path(p.tet) / "outer.obj").string();
    return "";
  }
  const subject::Path dir(p.subject);
  if (!fs::is_directory(dir)) throw Error(p.subject, "no such subject folder");
  if (!fs::exists(p.anim) && fs::exists(subject::animation(dir, p.anim))) p.anim = subject::animation(dir, p.anim).string();
  p.tet = subject::tet_dir(dir).string();
  if (p.rig.empty()) p.rig = subject::rig(dir).string();
  if (p.skeleton.empty()) p.skeleton = subject::skeleton(dir).string();
  if (p.surface.empty()) {
    const subject::Path ply = subject::labelled_skin(dir);
    p.surface = (fs::exists(ply) ? ply : subject::skin(dir)).string();
  }
  if (p.out.empty()) {
    const std::string name = fs::path(p.anim).stem().string();
    p.out = (skinning ? subject::skinning_dir(dir, name) : subject::sim_dir(dir, name)).string();
    p.out_is_default = true;
  }
  for (const std::string& f :
       {subject::tet_mesh(dir).string(), subject::tet_constraints(dir).string(), p.rig, p.skeleton, p.surface})
    subject::require(dir, f);
  return "";
}

// ------------------------------------------------------------------ animations

rig::Animation load_checked_animation(const std::string& path, const rig::Skeleton& skeleton, const rig::Rig& rig) {
  rig::Animation anim = rig::read_animation(path, skeleton);
  const io::CsvTable table = io::read_csv(path);
  const std::set<std::string> columns(table.header.begin(), table.header.end());
  for (const rig::RigJoint& j : rig.joints)
    for (const std::string& d : j.dof_names)
      if (!columns.count(d)) throw Error(path, "no column for DOF '" + d + "' of joint '" + j.name + "'");
  for (std::size_t f = 0; f < anim.frames.size(); ++f)
    for (const rig::RigJoint& j : rig.joints)
      for (int k = 0; k < j.dofs; ++k) {
        const std::string& d = j.dof_names[static_cast<std::size_t>(k)];
        const double q = anim.frames[f].at(d), lo = j.range_deg(k, 0), hi = j.range_deg(k, 1);
        if (q < lo - 5 || q > hi + 5)
          throw Error(path, "row " + std::to_string(f + 1) +
                                (anim.labels.empty() ? "" : " (" + anim.labels[f] + ")") + ", column " + d + ": " +
                                fixed(q, 1) + " deg is more than 5 deg outside the rig's range [" + fixed(lo, 1) +
                                ", " + fixed(hi, 1) + "]");
      }
  if (anim.frames.empty()) throw Error(path, "no frames");
  return anim;
}

std::vector<std::string> frame_names(const rig::Animation& anim) {
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (std::size_t f = 0; f < anim.frames.size(); ++f) {
    std::string name;
    if (!anim.labels.empty() && !anim.labels[f].empty() &&
        anim.labels[f].find_first_of("/\\") == std::string::npos && anim.labels[f][0] != '.')
      name = anim.labels[f];
    if (name.empty() || !seen.insert(name).second) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "f%04zu", f);
      name = buf;
    }
    names.push_back(name);
  }
  return names;
}

}  // namespace hand::sim
