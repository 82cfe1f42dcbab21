#include "hand/rig/ik.h"

#include <ceres/ceres.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "hand/core/error.h"

namespace hand::rig {

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
// Central-difference step of the joint angles (degrees): the motions are smooth polynomials
// of the angles, so truncation error is negligible and round-off stays near 1e-10 mm/deg.
constexpr double kStepDeg = 1e-3;

double angle_deg(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v)) * kRadToDeg;
}

// One DOF of the rig, in Skeleton::dof_names() order.
struct DofRef {
  std::string name;
  int skeleton_joint = -1, rig_joint = -1, index = 0;
  double lo = 0, hi = 0;
};

// The rig's DOFs and, per skeleton joint, the bones that move with its child.
struct Chain {
  std::vector<DofRef> dofs;
  std::vector<std::vector<int>> subtree;  // per skeleton joint
  std::map<std::string, int> dof_index;
};

Chain make_chain(const Skeleton& S, const Rig& R) {
  Chain c;
  c.subtree.resize(S.joints.size());
  for (std::size_t j = 0; j < S.joints.size(); ++j) {
    const Joint& sk = S.joints[j];
    const int rj = R.joint_index(sk.name);
    if (rj < 0) throw Error("rig has no joint '" + sk.name + "'");
    const RigJoint& r = R.joints[rj];
    if (r.dofs != static_cast<int>(sk.dofs.size()) ||
        static_cast<int>(r.dof_names.size()) != r.dofs || r.range_deg.rows() != r.dofs)
      throw Error("rig joint '" + sk.name + "' disagrees with the skeleton in its DOFs");
    for (int d = 0; d < r.dofs; ++d) {
      c.dof_index[r.dof_names[d]] = static_cast<int>(c.dofs.size());
      c.dofs.push_back({r.dof_names[d], static_cast<int>(j), rj, d, r.range_deg(d, 0),
                        r.range_deg(d, 1)});
    }
    // Bones below the child: walk up from every bone.
    for (std::size_t b = 0; b < S.bones.size(); ++b)
      for (int a = static_cast<int>(b); a >= 0; a = S.bones[a].parent)
        if (a == sk.child) {
          c.subtree[j].push_back(static_cast<int>(b));
          break;
        }
  }
  return c;
}

Eigen::VectorXd to_vector(const Chain& c, const Angles& a) {
  Eigen::VectorXd q(static_cast<Eigen::Index>(c.dofs.size()));
  for (std::size_t i = 0; i < c.dofs.size(); ++i) {
    auto it = a.find(c.dofs[i].name);
    const double v = it == a.end() ? 0.0 : it->second;
    if (!std::isfinite(v)) throw Error("angle '" + c.dofs[i].name + "' is not finite");
    q[static_cast<Eigen::Index>(i)] = std::clamp(v, c.dofs[i].lo, c.dofs[i].hi);
  }
  return q;
}

Angles to_angles(const Chain& c, const Eigen::VectorXd& q) {
  Angles a;
  for (std::size_t i = 0; i < c.dofs.size(); ++i)
    a[c.dofs[i].name] = q[static_cast<Eigen::Index>(i)];
  return a;
}

// One 3-vector residual of a target.
struct Term {
  int target = 0;
  bool direction = false;
  int bone_a = -1, bone_b = -1;  // bone_b >= 0: a pair term
  Eigen::Vector3d a, b;          // point or direction on A, on B (pairs)
  Eigen::Vector3d goal;          // world goal (single-bone terms)
  double scale = 1;              // w or w_d L
};

Eigen::Vector3d term_value(const Term& t, const std::vector<Rigid>& W) {
  if (t.direction) {
    const Eigen::Vector3d da = W[t.bone_a].linear() * t.a;
    return t.bone_b >= 0 ? Eigen::Vector3d(da + W[t.bone_b].linear() * t.b)
                         : Eigen::Vector3d(da - t.goal);
  }
  const Eigen::Vector3d pa = W[t.bone_a] * t.a;
  return t.bone_b >= 0 ? Eigen::Vector3d(pa - W[t.bone_b] * t.b) : Eigen::Vector3d(pa - t.goal);
}

Eigen::Vector3d checked(const Eigen::Vector3d& v, bool unit, const std::string& what) {
  if (!v.allFinite()) throw Error("IK target", what + " is not finite");
  if (!unit) return v;
  if (v.norm() < 1e-9) throw Error("IK target", what + " is zero");
  return v.normalized();
}

int bone_of(const Skeleton& S, const std::string& name, int target) {
  const int b = S.bone_index(name);
  if (b < 0)
    throw Error("IK target " + std::to_string(target), "unknown bone '" + name + "'");
  return b;
}

std::vector<Term> make_terms(const Skeleton& S, const std::vector<IkTarget>& targets,
                             double direction_scale) {
  std::vector<Term> terms;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    const IkTarget& t = targets[i];
    const int ti = static_cast<int>(i);
    const std::string n = "target " + std::to_string(i);
    if (!(t.weight >= 0) || !(t.direction_weight >= 0) || !std::isfinite(t.weight) ||
        !std::isfinite(t.direction_weight))
      throw Error("IK " + n, "weights must be finite and non-negative");
    const int a = bone_of(S, t.bone, ti);
    const bool pair = t.kind == IkTargetKind::kPair;
    const int b = pair ? bone_of(S, t.other_bone, ti) : -1;
    if (t.kind != IkTargetKind::kDirection && t.weight > 0) {
      Term m{ti, false, a, b, checked(t.point, false, n + " point"), Eigen::Vector3d::Zero(),
             Eigen::Vector3d::Zero(), t.weight};
      if (pair) m.b = checked(t.other_point, false, n + " other point");
      else m.goal = checked(t.goal_point, false, n + " goal point");
      terms.push_back(m);
    }
    if (t.kind != IkTargetKind::kPoint && t.direction_weight > 0) {
      Term m{ti, true, a, b, checked(t.direction, true, n + " direction"),
             Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(),
             t.direction_weight * direction_scale};
      if (pair) m.b = checked(t.other_direction, true, n + " other direction");
      else m.goal = checked(t.goal_direction, true, n + " goal direction");
      terms.push_back(m);
    }
  }
  return terms;
}

// All target terms and the regularisation as one cost of the free DOFs. Jacobian columns by
// central differences: perturbing DOF k of joint j changes the world transforms of the bones
// below j's child by D = W_parent M_j(q + h e_k) M_j(q)^-1 W_parent^-1, so one FK per
// evaluation and two joint motions per column suffice.
class IkCost : public ceres::CostFunction {
 public:
  IkCost(const Skeleton& S, const Rig& R, const Chain& chain, const std::vector<Term>& terms,
         const std::vector<int>& free, const Eigen::VectorXd& q_fixed,
         const Eigen::VectorXd& prior, const IkOptions& o)
      : S_(S), R_(R), chain_(chain), terms_(terms), free_(free), q_(q_fixed), prior_(prior),
        o_(o) {
    set_num_residuals(static_cast<int>(3 * terms.size() + free.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(free.size()));
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::VectorXd q = q_;
    for (std::size_t k = 0; k < free_.size(); ++k) q[free_[k]] = parameters[0][k];
    const std::vector<Rigid> W = forward_kinematics(S_, R_, to_angles(chain_, q), o_.root,
                                                    o_.with_residuals);
    const int nt = static_cast<int>(terms_.size()), nf = static_cast<int>(free_.size());
    for (int t = 0; t < nt; ++t) {
      const Eigen::Vector3d r = terms_[t].scale * term_value(terms_[t], W);
      for (int c = 0; c < 3; ++c) residuals[3 * t + c] = r[c];
    }
    const double lambda = o_.regularization;
    for (int k = 0; k < nf; ++k) residuals[3 * nt + k] = lambda * (q[free_[k]] - prior_[free_[k]]);
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;

    double* J = jacobians[0];  // row-major, (3 nt + nf) by nf
    std::fill(J, J + (3 * nt + nf) * nf, 0.0);
    for (int k = 0; k < nf; ++k) {
      J[(3 * nt + k) * nf + k] = lambda;
      const DofRef& d = chain_.dofs[free_[k]];
      const RigJoint& joint = R_.joints[d.rig_joint];
      const std::vector<int>& moved = chain_.subtree[d.skeleton_joint];
      Eigen::VectorXd qj(joint.dofs);
      for (int i = 0; i < joint.dofs; ++i) qj[i] = q[chain_.dof_index.at(joint.dof_names[i])];
      const Rigid& Wp = W[S_.joints[d.skeleton_joint].parent];
      const Rigid M0inv = joint.motion(qj, o_.with_residuals).inverse();
      Rigid D[2];
      for (int s = 0; s < 2; ++s) {
        Eigen::VectorXd qs = qj;
        qs[d.index] += s == 0 ? kStepDeg : -kStepDeg;
        D[s] = Wp * joint.motion(qs, o_.with_residuals) * M0inv * Wp.inverse();
      }
      std::vector<Rigid> Wd = W;
      for (int t = 0; t < nt; ++t) {
        const Term& term = terms_[t];
        const bool a_moves = std::count(moved.begin(), moved.end(), term.bone_a) > 0;
        const bool b_moves =
            term.bone_b >= 0 && std::count(moved.begin(), moved.end(), term.bone_b) > 0;
        if (!a_moves && !b_moves) continue;
        Eigen::Vector3d r[2];
        for (int s = 0; s < 2; ++s) {
          if (a_moves) Wd[term.bone_a] = D[s] * W[term.bone_a];
          if (b_moves) Wd[term.bone_b] = D[s] * W[term.bone_b];
          r[s] = term_value(term, Wd);
        }
        Wd[term.bone_a] = W[term.bone_a];
        if (term.bone_b >= 0) Wd[term.bone_b] = W[term.bone_b];
        const Eigen::Vector3d g = term.scale * (r[0] - r[1]) / (2 * kStepDeg);
        for (int c = 0; c < 3; ++c) J[(3 * t + c) * nf + k] = g[c];
      }
    }
    return true;
  }

 private:
  const Skeleton& S_;
  const Rig& R_;
  const Chain& chain_;
  const std::vector<Term>& terms_;
  const std::vector<int>& free_;
  Eigen::VectorXd q_, prior_;
  const IkOptions& o_;
};

}  // namespace

namespace {

IkTarget make_target(IkTargetKind kind, const std::string& bone, double weight,
                     double direction_weight) {
  IkTarget t;
  t.kind = kind;
  t.bone = bone;
  t.weight = weight;
  t.direction_weight = direction_weight;
  return t;
}

}  // namespace

IkTarget point_target(const std::string& bone, const Eigen::Vector3d& point,
                      const Eigen::Vector3d& goal, double weight) {
  IkTarget t = make_target(IkTargetKind::kPoint, bone, weight, 0);
  t.point = point;
  t.goal_point = goal;
  return t;
}

IkTarget direction_target(const std::string& bone, const Eigen::Vector3d& direction,
                          const Eigen::Vector3d& goal, double weight) {
  IkTarget t = make_target(IkTargetKind::kDirection, bone, 0, weight);
  t.direction = direction;
  t.goal_direction = goal;
  return t;
}

IkTarget pair_target(const std::string& bone_a, const Eigen::Vector3d& point_a,
                     const Eigen::Vector3d& direction_a, const std::string& bone_b,
                     const Eigen::Vector3d& point_b, const Eigen::Vector3d& direction_b,
                     double weight, double direction_weight) {
  IkTarget t = make_target(IkTargetKind::kPair, bone_a, weight, direction_weight);
  t.point = point_a;
  t.direction = direction_a;
  t.other_bone = bone_b;
  t.other_point = point_b;
  t.other_direction = direction_b;
  return t;
}

IkSummary inverse_kinematics(const Skeleton& skeleton, const Rig& rig,
                             const std::vector<IkTarget>& targets, const Angles& start,
                             const IkOptions& options, Angles& angles) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(options.regularization >= 0) || !(options.direction_scale_mm > 0))
    throw Error("IK options", "regularization must be >= 0 and direction_scale_mm > 0");
  const Chain chain = make_chain(skeleton, rig);
  const std::vector<Term> terms = make_terms(skeleton, targets, options.direction_scale_mm);
  Eigen::VectorXd q = to_vector(chain, start);
  const Eigen::VectorXd prior = options.prior ? to_vector(chain, *options.prior) : q;
  std::set<int> fixed;
  for (const auto& n : options.fixed) {
    auto it = chain.dof_index.find(n);
    if (it == chain.dof_index.end()) throw Error("IK options", "unknown fixed DOF '" + n + "'");
    fixed.insert(it->second);
  }
  std::vector<int> free;
  for (int i = 0; i < static_cast<int>(chain.dofs.size()); ++i)
    if (!fixed.count(i)) free.push_back(i);

  // Validates the rig against the skeleton here, not inside the solver's callbacks.
  forward_kinematics(skeleton, rig, to_angles(chain, q), options.root, options.with_residuals);

  IkSummary summary;
  if (!free.empty() && !terms.empty()) {
    std::vector<double> x(free.size());
    for (std::size_t k = 0; k < free.size(); ++k) x[k] = q[free[k]];
    ceres::Problem problem;
    problem.AddResidualBlock(new IkCost(skeleton, rig, chain, terms, free, q, prior, options),
                             nullptr, x.data());
    for (std::size_t k = 0; k < free.size(); ++k) {
      problem.SetParameterLowerBound(x.data(), static_cast<int>(k), chain.dofs[free[k]].lo);
      problem.SetParameterUpperBound(x.data(), static_cast<int>(k), chain.dofs[free[k]].hi);
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = options.max_iterations;
    so.function_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-12;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary cs;
    ceres::Solve(so, &problem, &cs);
    summary.converged = cs.termination_type == ceres::CONVERGENCE;
    summary.message = cs.message;
    summary.iterations = static_cast<int>(cs.iterations.size()) - 1;
    summary.initial_cost = cs.initial_cost;
    summary.final_cost = cs.final_cost;
    // Ceres keeps iterates feasible; the clamp only guards the last ulp.
    for (std::size_t k = 0; k < free.size(); ++k)
      q[free[k]] = std::clamp(x[k], chain.dofs[free[k]].lo, chain.dofs[free[k]].hi);
  } else {
    summary.converged = true;
    summary.message = "nothing to solve";
  }
  angles = to_angles(chain, q);

  // Figures at the solution.
  const std::vector<Rigid> W =
      forward_kinematics(skeleton, rig, angles, options.root, options.with_residuals);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  summary.targets.assign(targets.size(), IkTargetResult{nan, nan, true});
  for (const Term& t : terms) {
    IkTargetResult& r = summary.targets[t.target];
    if (t.direction) {
      const Eigen::Vector3d u = W[t.bone_a].linear() * t.a;
      const Eigen::Vector3d v = t.bone_b >= 0 ? Eigen::Vector3d(-(W[t.bone_b].linear() * t.b))
                                              : t.goal;
      r.direction_error_deg = angle_deg(u, v);
      r.reached = r.reached && r.direction_error_deg <= options.reach_tolerance_deg;
      summary.max_direction_error_deg =
          std::max(summary.max_direction_error_deg, r.direction_error_deg);
    } else {
      r.position_error_mm = term_value(t, W).norm();
      r.reached = r.reached && r.position_error_mm <= options.reach_tolerance_mm;
      summary.max_position_error_mm = std::max(summary.max_position_error_mm, r.position_error_mm);
    }
  }
  summary.all_reached = std::all_of(summary.targets.begin(), summary.targets.end(),
                                    [](const IkTargetResult& r) { return r.reached; });
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

// ---------------------------------------------------------------------------------------
// Fingertip pads

std::vector<FingertipPad> fingertip_pads(
    const Skeleton& skeleton, const Rig& rig,
    const std::map<std::string, Eigen::MatrixXd>& bone_vertices,
    const FingertipPadOptions& options) {
  if (!(options.fraction >= 0 && options.fraction <= 1) || !(options.band_mm > 0))
    throw Error("fingertip pads", "fraction must be in [0, 1] and band_mm > 0");
  std::vector<FingertipPad> pads;
  for (int f = 1; f <= 5; ++f) {
    const std::string name = "dist" + std::to_string(f);
    const int b = skeleton.bone_index(name);
    if (b < 0) continue;
    auto it = bone_vertices.find(name);
    if (it == bone_vertices.end() || it->second.rows() < 4 || it->second.cols() != 3)
      throw Error("fingertip pads", "bone '" + name + "' needs a mesh (#V by 3, 4 or more)");
    const Eigen::MatrixXd& V = it->second;
    if (!V.allFinite())
      throw Error("fingertip pads", "bone '" + name + "' has non-finite vertices");
    const int sj = skeleton.joint_of_child(b);
    const int rj = sj < 0 ? -1 : rig.joint_index(skeleton.joints[sj].name);
    if (rj < 0 || rig.joints[rj].dofs == 0)
      throw Error("fingertip pads", "bone '" + name + "' has no rig joint with DOFs");
    const RigJoint& joint = rig.joints[rj];

    const Eigen::RowVector3d mean = V.colwise().mean();
    const Eigen::MatrixXd X = V.rowwise() - mean;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(X.transpose() * X);
    Eigen::Vector3d e = eig.eigenvectors().col(2);
    if (e.dot(mean.transpose() - joint.center) < 0) e = -e;
    Eigen::Vector3d n = joint.axis_a.cross(e);
    n -= n.dot(e) * e;
    if (n.norm() < 1e-6)
      throw Error("fingertip pads", "bone '" + name + "': flexion axis parallel to the long axis");
    n.normalize();

    const Eigen::VectorXd s = X * e;
    const double lo = s.minCoeff(), hi = s.maxCoeff();
    const double target = lo + options.fraction * (hi - lo);
    double best = -std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < V.rows(); ++i)
      if (std::abs(s[i] - target) <= options.band_mm) best = std::max(best, X.row(i).dot(n));
    if (!std::isfinite(best))  // a coarse mesh: the vertices nearest the slab
      for (Eigen::Index i = 0; i < V.rows(); ++i)
        if (std::abs(s[i] - target) <= 0.1 * (hi - lo) + options.band_mm)
          best = std::max(best, X.row(i).dot(n));
    FingertipPad pad;
    pad.bone = name;
    pad.long_axis = e;
    pad.normal = n;
    pad.point = mean.transpose() + target * e + (best + options.pulp_mm) * n;
    pad.tip = mean.transpose() + hi * e;
    pad.length_mm = hi - lo;
    pads.push_back(pad);
  }
  return pads;
}

// ---------------------------------------------------------------------------------------
// Thumb opposition

namespace {

const FingertipPad& find_pad(const std::vector<FingertipPad>& pads, const std::string& bone) {
  for (const auto& p : pads)
    if (p.bone == bone) return p;
  throw Error("opposition sequence", "no fingertip pad for '" + bone + "'");
}

// Relative weight of the pad normals in the contact-first solve: 1 degree then weighs
// about 0.035 mm, so the gap closes to a small fraction of a millimetre.
constexpr double kContactFirstDirectionWeight = 0.1;

double smootherstep(double u) { return u * u * u * (10 - 15 * u + 6 * u * u); }

}  // namespace

OppositionSummary opposition_sequence(const Skeleton& skeleton, const Rig& rig,
                                      const std::vector<FingertipPad>& pads,
                                      const OppositionOptions& options,
                                      std::vector<Angles>& frames) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!(options.fps > 0) || !(options.duration_s > 0) || !std::isfinite(options.fps) ||
      !std::isfinite(options.duration_s))
    throw Error("opposition sequence", "fps and duration must be positive");
  if (options.random_starts < 0) throw Error("opposition sequence", "random_starts must be >= 0");
  if (options.fingers.empty()) throw Error("opposition sequence", "no fingers to oppose");
  const FingertipPad& thumb = find_pad(pads, "dist1");
  const Chain chain = make_chain(skeleton, rig);
  const Eigen::VectorXd rest = to_vector(chain, options.rest);

  // Flexed start: a third of the way to every DOF's upper limit, a common basin of the
  // opposed pose when the rest pose and the previous contact fall into a side minimum.
  Eigen::VectorXd flexed = rest;
  for (std::size_t i = 0; i < chain.dofs.size(); ++i)
    flexed[static_cast<Eigen::Index>(i)] =
        std::clamp(chain.dofs[i].hi / 3.0, chain.dofs[i].lo, chain.dofs[i].hi);

  OppositionSummary summary;
  std::vector<Eigen::VectorXd> keys{rest};
  Eigen::VectorXd previous = rest;
  IkOptions ik = options.ik;
  ik.prior = to_angles(chain, rest);
  for (std::size_t f = 0; f < options.fingers.size(); ++f) {
    const FingertipPad& pad = find_pad(pads, options.fingers[f]);
    IkTarget target = pair_target(
        thumb.bone, thumb.point + options.pulp_mm * thumb.normal, thumb.normal, pad.bone,
        pad.point + options.pulp_mm * pad.normal, pad.normal, 1.0, options.direction_weight);
    OppositionKeyframe key;
    key.finger = pad.bone;
    Angles best;
    bool have = false;
    std::vector<Eigen::VectorXd> starts{rest, previous, flexed};
    {
      const int tb = skeleton.bone_index(thumb.bone), fb = skeleton.bone_index(pad.bone);
      std::vector<std::size_t> moving;  // DOFs that move either pad
      for (std::size_t i = 0; i < chain.dofs.size(); ++i) {
        const std::vector<int>& sub = chain.subtree[chain.dofs[i].skeleton_joint];
        if (std::find(sub.begin(), sub.end(), tb) != sub.end() || std::find(sub.begin(), sub.end(), fb) != sub.end())
          moving.push_back(i);
      }
      std::mt19937 rng(1000u + static_cast<unsigned>(f));
      for (int q = 0; q < options.random_starts; ++q) {
        Eigen::VectorXd v = rest;
        for (std::size_t i : moving)
          v[static_cast<Eigen::Index>(i)] = std::uniform_real_distribution<double>(chain.dofs[i].lo, chain.dofs[i].hi)(rng);
        starts.push_back(v);
      }
    }
    for (const Eigen::VectorXd& s : starts) {
      Angles a;
      IkSummary r = inverse_kinematics(skeleton, rig, {target}, to_angles(chain, s), ik, a);
      if (!have || r.final_cost < key.ik.final_cost) {
        key.ik = r;
        best = a;
        have = true;
      }
    }
    // Contact before orientation: when the pads cannot both touch and face each other, the
    // weighted compromise leaves a gap; solve again with the normals weighted down so that
    // they touch, turned as far towards anti-parallel as the rig allows.
    if (key.ik.targets[0].position_error_mm > ik.reach_tolerance_mm) {
      target.direction_weight *= kContactFirstDirectionWeight;
      Angles a;
      IkSummary r = inverse_kinematics(skeleton, rig, {target}, best, ik, a);
      if (r.targets[0].position_error_mm < key.ik.targets[0].position_error_mm) {
        key.ik = r;
        best = a;
      }
    }
    key.gap_mm = key.ik.targets[0].position_error_mm;
    key.normal_angle_deg = key.ik.targets[0].direction_error_deg;
    key.reached = key.ik.all_reached;
    previous = to_vector(chain, best);
    if (options.release_between && f > 0) keys.push_back(rest);
    keys.push_back(previous);
    summary.keyframes.push_back(key);
  }
  keys.push_back(rest);

  const double dt = options.duration_s / static_cast<double>(keys.size() - 1);
  std::size_t c = 0;
  for (std::size_t k = 1; k + 1 < keys.size(); ++k)
    if (!(options.release_between && k % 2 == 0)) summary.keyframes[c++].time_s = k * dt;
  const int n = static_cast<int>(std::lround(options.fps * options.duration_s)) + 1;
  frames.clear();
  for (int i = 0; i < n; ++i) {
    const double t = std::min(i / options.fps, options.duration_s);
    const std::size_t k = std::min(static_cast<std::size_t>(t / dt), keys.size() - 2);
    const double u = std::clamp((t - k * dt) / dt, 0.0, 1.0);
    frames.push_back(to_angles(chain, keys[k] + smootherstep(u) * (keys[k + 1] - keys[k])));
  }
  summary.frames = n;
  summary.all_reached = std::all_of(summary.keyframes.begin(), summary.keyframes.end(),
                                    [](const OppositionKeyframe& k) { return k.reached; });
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

}  // namespace hand::rig
