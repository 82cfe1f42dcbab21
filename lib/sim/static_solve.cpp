#include "hand/sim/static_solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "hand/core/error.h"
#include "hand/core/format.h"
#include "hand/core/log.h"
#include "hand/sim/cholmod_solver.h"

namespace hand::sim {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void check_springs(const ElasticModel& model, const std::vector<Spring>& springs) {
  for (std::size_t s = 0; s < springs.size(); ++s) {
    const Spring& sp = springs[s];
    if (sp.vertex < 0 || sp.vertex >= model.num_vertices())
      throw Error("spring " + std::to_string(s) + ": vertex " + std::to_string(sp.vertex) +
                  " out of range (#V = " + std::to_string(model.num_vertices()) + ")");
    if (!(sp.stiffness >= 0) || !std::isfinite(sp.stiffness) || !sp.target.allFinite())
      throw Error("spring " + std::to_string(s) + ": stiffness must be >= 0 and the target finite");
  }
}

// Diagonal entries of vertices in no tet and on no spring: 1, so the system stays definite
// and their (zero) step is zero.
std::vector<int> free_floating_dofs(const ElasticModel& model, const std::vector<Spring>& springs) {
  std::vector<char> used(static_cast<std::size_t>(model.num_vertices()), 0);
  const Eigen::MatrixXi& T = model.tets();
  for (Eigen::Index i = 0; i < T.size(); ++i) used[static_cast<std::size_t>(T.data()[i])] = 1;
  for (const Spring& s : springs)
    if (s.stiffness > 0) used[static_cast<std::size_t>(s.vertex)] = 1;
  std::vector<int> dofs;
  for (int v = 0; v < model.num_vertices(); ++v)
    if (!used[static_cast<std::size_t>(v)])
      for (int k = 0; k < 3; ++k) dofs.push_back(3 * v + k);
  return dofs;
}

// W, its gradient and its Newton matrix at X.
struct Evaluation {
  double energy = 0, elastic = 0;
  Eigen::VectorXd g;
};

// A plane penalty's energy and its first and second derivatives in the depth d, per unit
// stiffness: cubic d^3 / (6 delta) up to kPenaltySmoothing, then quadratic, so that the force
// and the stiffness both start from 0 at the plane. A plain k d^2 / 2 switches its stiffness
// from 0 to k there, and Newton cycled with vertices at the edge of contact stepping in and
// out (measured: 179/181 active contacts alternating for 30 iterations at |g| 0.045 N).
constexpr double kPenaltySmoothing = 0.02;  // mm
struct PenaltyTerm {
  double e = 0, f = 0, k = 0;
};
PenaltyTerm penalty_term(double d) {
  const double h = kPenaltySmoothing;
  if (d <= 0) return {};
  if (d < h) return {d * d * d / (6 * h), d * d / (2 * h), d / h};
  return {d * d / 2 - h * d / 2 + h * h / 6, d - h / 2, 1};
}

double penalty_energy(const Eigen::MatrixXd& X, const std::vector<PlanePenalty>& penalties) {
  double e = 0;
  for (const PlanePenalty& c : penalties) e += c.stiffness * penalty_term(penetration(c, X.row(c.vertex).transpose())).e;
  return e;
}

void add_springs(const Eigen::MatrixXd& X, const std::vector<Spring>& springs,
                 const std::vector<PlanePenalty>& penalties, Evaluation& ev) {
  for (const Spring& s : springs)
    ev.g.segment<3>(3 * s.vertex) += s.stiffness * (X.row(s.vertex).transpose() - s.target);
  for (const PlanePenalty& c : penalties)
    ev.g.segment<3>(3 * c.vertex) -= c.stiffness * penalty_term(penetration(c, X.row(c.vertex).transpose())).f * c.normal;
  ev.energy = ev.elastic + spring_energy(X, springs) + penalty_energy(X, penalties);
}

// k n n^T on the vertex's 3 by 3 diagonal block (upper triangle) of an active penalty.
void add_penalty_hessian(const ElasticModel& model, const Eigen::MatrixXd& X,
                         const std::vector<PlanePenalty>& penalties, Eigen::SparseMatrix<double>& H) {
  for (const PlanePenalty& c : penalties) {
    const double k = penalty_term(penetration(c, X.row(c.vertex).transpose())).k;
    if (k <= 0) continue;
    const Eigen::Matrix3d K = k * c.stiffness * c.normal * c.normal.transpose();
    for (int a = 0; a < 3; ++a) {
      H.valuePtr()[model.diagonal_position(3 * c.vertex + a)] += K(a, a);
      for (int b = a + 1; b < 3; ++b) H.coeffRef(3 * c.vertex + a, 3 * c.vertex + b) += K(a, b);
    }
  }
}

void evaluate(const ElasticModel& model, const std::vector<Spring>& springs,
              const std::vector<PlanePenalty>& penalties, const std::vector<int>& floating,
              const StaticSolveOptions& o, const Eigen::MatrixXd& X, Evaluation& ev,
              Eigen::SparseMatrix<double>& H) {
  ev.elastic = model.energy_gradient_hessian(X, ev.g, H, o.project_hessian);
  add_springs(X, springs, penalties, ev);
  add_penalty_hessian(model, X, penalties, H);
  double* values = H.valuePtr();
  for (const Spring& s : springs)
    for (int k = 0; k < 3; ++k) values[model.diagonal_position(3 * s.vertex + k)] += s.stiffness;
  for (int d : floating) values[model.diagonal_position(d)] = 1;
}

double total_energy(const ElasticModel& model, const std::vector<Spring>& springs,
                    const std::vector<PlanePenalty>& penalties, const Eigen::MatrixXd& X) {
  return model.energy(X) + spring_energy(X, springs) + penalty_energy(X, penalties);
}

// Guards a step against contacts that no held plane sees: a vertex that was in front of a
// surface at the step's start and that a fresh search finds behind it by more than
// StaticSolveOptions::new_contact_depth (beyond what its held plane accounts for) has passed
// into that surface within one step. Without the guard the two sides of a closing flexion fold
// passed 2-3 mm into each other before the next search found them, and their penalties then
// held Newton at |g| 0.05 N. Only crossings count: a vertex the search at the start did not
// report although it was already behind the surface (the facing test of skin contact turns
// on as a fold closes) is no reason to stop a step, or no step could be taken.
class ContactGuard {
 public:
  ContactGuard(const ContactSearch& search, const std::vector<PlanePenalty>& held, const Eigen::MatrixXd& X,
               double depth)
      : search_(search), held_(held), X_(X), depth_(depth) {}
  // True when a vertex of Y crossed unseen into a surface since X.
  bool passed_through(const Eigen::MatrixXd& Y) const {
    const auto t = Clock::now();
    const bool crossed = crosses_unseen(search_, held_, X_, Y, depth_);
    seconds += since(t);
    return crossed;
  }
  mutable double seconds = 0;  ///< in passed_through()

 private:
  const ContactSearch& search_;
  const std::vector<PlanePenalty>& held_;
  const Eigen::MatrixXd& X_;
  double depth_;
};

// One Newton step's line search: the energy with the held planes, and the guards on a trial.
struct StepContext {
  const ElasticModel& model;
  const std::vector<Spring>& springs;
  const std::vector<PlanePenalty>& penalties;
  const StaticSolveOptions& o;
  const ContactGuard& guard;
  double energy(const Eigen::MatrixXd& Y) const { return total_energy(model, springs, penalties, Y); }
};

// After a full step was accepted: doubled while the energy keeps falling, no tet inverts, no
// vertex moves more than max_expanded_move and none passes unseen into a surface. Where the
// projected Hessian is far stiffer than the true one (compressed tissue in a flexion crease,
// whose StVK part has negative curvature), full Newton steps crawl: measured 45 steps in a row
// at |g| 0.003-0.006 N, each lowering the energy by 1e-4 N mm. Returns the step length taken
// (1, 2, 4, ...).
double expand_step(const StepContext& c, const Eigen::MatrixXd& X, const Eigen::MatrixXd& D, double energy,
                   StaticSolveSummary& s, Eigen::MatrixXd& X_new) {
  const double longest = D.rowwise().norm().maxCoeff();
  double a = 1;
  Eigen::MatrixXd trial;
  for (int k = 0; k < c.o.max_step_doublings && 2 * a * longest <= c.o.max_expanded_move; ++k) {
    trial = X + 2 * a * D;
    if (!(c.model.min_jacobian(trial) > 0)) break;
    const double e = c.energy(trial);
    if (!(e < energy) || c.guard.passed_through(trial)) break;
    energy = e;
    a *= 2;
    X_new.swap(trial);
    ++s.step_doublings;
  }
  return a;
}

// Backtracking from the full Newton step: halve while a tet inverts, a vertex passes unseen
// into a surface (`guarded` is then set), or the energy does not decrease enough. Returns the
// step length, 0 when none was found.
double line_search(const StepContext& c, const Eigen::MatrixXd& X, const Eigen::MatrixXd& D, double energy,
                   double slope, StaticSolveSummary& s, Eigen::MatrixXd& X_new, bool& guarded) {
  double a = 1;
  guarded = false;
  for (int k = 0; k <= c.o.max_line_search; ++k, a *= 0.5) {
    X_new = X + a * D;
    if (!(c.model.min_jacobian(X_new) > 0)) {
      ++s.inversion_halvings;
      ++s.line_search_halvings;
      continue;
    }
    const double e = c.energy(X_new);
    if (e <= energy + c.o.armijo * a * slope) {
      if (c.guard.passed_through(X_new)) {
        guarded = true;
        ++s.contact_halvings;
        ++s.line_search_halvings;
        continue;
      }
      return a < 1 || guarded ? a : expand_step(c, X, D, e, s, X_new);
    }
    ++s.line_search_halvings;
  }
  return 0;
}

// The contacts at X, and the planes of earlier iterations of this solve for vertices not in
// contact now: a one-sided plane costs nothing while its vertex is in front of it, and keeping
// it stops a vertex at the edge of contact from flipping in and out between iterations (the
// energy the line search sees would change under it). Sorted by vertex.
void find_contacts(const ContactSearch& search, const Eigen::MatrixXd& X, std::vector<PlanePenalty>& penalties) {
  std::vector<PlanePenalty> now;
  search(X, now);
  std::vector<PlanePenalty> merged;
  merged.reserve(now.size() + penalties.size());
  auto by_vertex = [](const PlanePenalty& a, const PlanePenalty& b) { return a.vertex < b.vertex; };
  std::stable_sort(now.begin(), now.end(), by_vertex);
  std::size_t j = 0;
  for (const PlanePenalty& c : now) {
    for (; j < penalties.size() && penalties[j].vertex < c.vertex; ++j) merged.push_back(penalties[j]);
    for (; j < penalties.size() && penalties[j].vertex == c.vertex; ++j) {
    }
    merged.push_back(c);
  }
  for (; j < penalties.size(); ++j) merged.push_back(penalties[j]);
  penalties.swap(merged);
}

// True when a search at X finds a vertex whose depth behind the surface differs by more than
// `slack` from its depth behind its frozen plane (none: 0): the frozen set misses a contact, or
// a vertex slid along a curved bone away from where its tangent plane was taken (0.5 mm along
// a 5 mm radius is 0.025 mm off, and two paths to one frame then froze different planes).
bool contacts_missed(const ContactSearch& search, const Eigen::MatrixXd& X,
                     const std::vector<PlanePenalty>& frozen, double slack) {
  std::vector<PlanePenalty> now;
  search(X, now);
  std::vector<double> held(static_cast<std::size_t>(X.rows()), 0.0);
  for (const PlanePenalty& c : frozen) held[static_cast<std::size_t>(c.vertex)] = penetration(c, X.row(c.vertex).transpose());
  for (const PlanePenalty& c : now)
    if (std::abs(penetration(c, X.row(c.vertex).transpose()) - held[static_cast<std::size_t>(c.vertex)]) > slack)
      return true;
  return false;
}

// Conjugate gradients on H x = b (H: the upper triangle of a symmetric positive definite
// matrix), preconditioned by the factorization chol holds (of an earlier H). True when
// |H x - b| <= tolerance |b| within max_iterations; `iterations` counts them either way.
bool preconditioned_cg(const Eigen::SparseMatrix<double>& H, const Eigen::VectorXd& b, CholmodSolver& chol,
                       double tolerance, int max_iterations, Eigen::VectorXd& x, int& iterations) {
  x.setZero(b.size());
  Eigen::VectorXd r = b, z, q;
  const double stop = tolerance * b.norm();
  chol.solve(r, z);
  Eigen::VectorXd p = z;
  double rz = r.dot(z);
  for (int k = 0; k < max_iterations; ++k) {
    q.noalias() = H.selfadjointView<Eigen::Upper>() * p;
    const double pq = p.dot(q);
    if (!(pq > 0) || !(rz > 0)) return false;
    const double alpha = rz / pq;
    x += alpha * p;
    r -= alpha * q;
    ++iterations;
    if (r.norm() <= stop) return true;
    chol.solve(r, z);
    const double rz_next = r.dot(z);
    p = z + (rz_next / rz) * p;
    rz = rz_next;
  }
  return false;
}

// The Newton step d = H^-1 b: by CG on the factorization chol already holds when that
// converges (StaticSolveOptions::reuse_factorization), else by a new factorization. False when
// H is not positive definite.
bool newton_step(const Eigen::SparseMatrix<double>& H, const Eigen::VectorXd& b, const StaticSolveOptions& o,
                 CholmodSolver& chol, StaticSolveSummary& s, Eigen::VectorXd& d) {
  auto t = Clock::now();
  const bool reused = o.reuse_factorization && chol.factorized() &&
                      preconditioned_cg(H, b, chol, o.reuse_tolerance, o.reuse_max_cg, d, s.cg_iterations);
  s.linear_solve_seconds += since(t);
  if (reused) return true;
  if (chol.analyzed_size() != H.rows()) {  // the pattern is the model's: once per solver
    t = Clock::now();
    chol.analyze(H);
    s.analyze_seconds = since(t);
  }
  t = Clock::now();
  const bool ok = chol.factorize(H);
  s.factorize_seconds += since(t);
  ++s.factorizations;
  if (!ok) return false;
  t = Clock::now();
  chol.solve(b, d);
  s.linear_solve_seconds += since(t);
  return true;
}

}  // namespace

const char* to_string(SolveStatus s) {
  switch (s) {
    case SolveStatus::Converged: return "converged";
    case SolveStatus::MaxIterations: return "max_iterations";
    case SolveStatus::LineSearchFailed: return "line_search_failed";
    case SolveStatus::FactorizationFailed: return "factorization_failed";
    case SolveStatus::InvertedStart: return "inverted_start";
  }
  return "unknown";
}

bool crosses_unseen(const ContactSearch& search, const std::vector<PlanePenalty>& held, const Eigen::MatrixXd& X,
                    const Eigen::MatrixXd& Y, double depth) {
  if (!search || !(depth > 0)) return false;
  std::vector<PlanePenalty> now;
  search(Y, now);
  std::vector<double> pushed(static_cast<std::size_t>(Y.rows()), 0.0);
  for (const PlanePenalty& c : held) {  // what the held planes already push back
    double& h = pushed[static_cast<std::size_t>(c.vertex)];
    h = std::max(h, penetration(c, Y.row(c.vertex).transpose()));
  }
  for (const PlanePenalty& c : now)
    if (penetration(c, Y.row(c.vertex).transpose()) > pushed[static_cast<std::size_t>(c.vertex)] + depth &&
        penetration(c, X.row(c.vertex).transpose()) <= 0)
      return true;
  return false;
}

double spring_energy(const Eigen::MatrixXd& X, const std::vector<Spring>& springs) {
  double e = 0;
  for (const Spring& s : springs)
    e += 0.5 * s.stiffness * (X.row(s.vertex).transpose() - s.target).squaredNorm();
  return e;
}

StaticSolveSummary static_solve(const ElasticModel& model, const std::vector<Spring>& springs,
                                const StaticSolveOptions& o, Eigen::MatrixXd& X,
                                const ContactSearch& contacts, CholmodSolver* solver) {
  const auto t0 = Clock::now();
  StaticSolveSummary s;
  if (X.rows() != model.num_vertices() || X.cols() != 3)
    throw Error("static solve: positions are " + std::to_string(X.rows()) + " by " +
                std::to_string(X.cols()) + ", the mesh has " +
                std::to_string(model.num_vertices()) + " vertices");
  check_springs(model, springs);
  const std::vector<int> floating = free_floating_dofs(model, springs);
  s.min_J = model.min_jacobian(X);
  auto finish = [&](SolveStatus status, std::string message) {
    s.status = status;
    s.message = std::move(message);
    s.seconds = since(t0);
    return s;
  };
  if (!(s.min_J > 0)) return finish(SolveStatus::InvertedStart, "a start tet has J <= 0");

  Evaluation ev;
  std::vector<PlanePenalty> penalties;
  Eigen::SparseMatrix<double> H;
  bool previous_still = false;
  CholmodSolver local;
  CholmodSolver& chol = solver ? *solver : local;
  Eigen::VectorXd d;
  Eigen::MatrixXd X_new;
  bool frozen = false;
  // At a converged point: true unless the frozen planes miss a contact, in which case they are
  // found again from the next iteration on (at most max_contact_rounds times).
  auto contacts_settled = [&]() {
    if (!frozen || s.contact_rounds >= o.max_contact_rounds) return true;
    const auto t = Clock::now();
    const bool missed = contacts_missed(contacts, X, penalties, o.contact_slack);
    s.contact_seconds += since(t);
    if (!missed) return true;
    frozen = false;
    ++s.contact_rounds;
    return false;
  };
  for (;; ++s.iterations) {
    auto t = Clock::now();
    if (contacts && !frozen) find_contacts(contacts, X, penalties);
    s.contacts = 0;
    for (const PlanePenalty& c : penalties) s.contacts += penetration(c, X.row(c.vertex).transpose()) > 0;
    s.contact_seconds += since(t);
    t = Clock::now();
    evaluate(model, springs, penalties, floating, o, X, ev, H);
    s.assemble_seconds += since(t);
    s.energy = ev.energy;
    s.elastic_energy = ev.elastic;
    s.gradient_norm = ev.g.norm();
    if (s.iterations == 0) s.initial_gradient_norm = s.gradient_norm;
    const double relative = s.gradient_norm / std::max(s.initial_gradient_norm, 1e-300);
    if (s.gradient_norm <= o.gradient_tolerance * s.initial_gradient_norm ||
        s.gradient_norm <= o.absolute_gradient_tolerance) {
      if (contacts_settled()) return finish(SolveStatus::Converged, "relative gradient norm " + std::to_string(relative));
    } else if (contacts && !frozen && (s.gradient_norm <= o.contact_freeze_gradient ||
                                (o.contact_freeze_iterations > 0 && s.iterations >= o.contact_freeze_iterations)))
      frozen = true;
    if (s.iterations >= o.max_iterations)
      return finish(SolveStatus::MaxIterations,
                    "no convergence in " + std::to_string(o.max_iterations) + " iterations");
    if (!newton_step(H, -ev.g, o, chol, s, d)) return finish(SolveStatus::FactorizationFailed, chol.message());
    const double slope = ev.g.dot(d);
    // X is #V by 3 column-major; d is vertex-major: its transpose-view.
    const Eigen::MatrixXd D = Eigen::Map<const Eigen::MatrixXd>(d.data(), 3, X.rows()).transpose();
    const ContactGuard guard(contacts, penalties, X, o.new_contact_depth);
    bool guarded = false;
    const double step = line_search({model, springs, penalties, o, guard}, X, D, ev.energy, slope, s, X_new, guarded);
    s.contact_seconds += guard.seconds;
    if (guarded) frozen = false;  // the planes must be found again where the step was stopped
    if (step == 0)
      return finish(SolveStatus::LineSearchFailed,
                    "no decrease along the Newton step after " +
                        std::to_string(o.max_line_search) + " halvings");
    const double moved = (X_new - X).rowwise().norm().maxCoeff();
    X.swap(X_new);
    s.min_J = model.min_jacobian(X);
    if (step >= 1 && o.newton_step_tolerance > 0 && D.rowwise().norm().maxCoeff() <= o.newton_step_tolerance &&
        contacts_settled()) {
      ++s.iterations;
      t = Clock::now();
      ev.elastic = model.energy_gradient(X, ev.g);  // the figures at the solution
      add_springs(X, springs, penalties, ev);
      s.assemble_seconds += since(t);
      s.energy = ev.energy;
      s.elastic_energy = ev.elastic;
      s.gradient_norm = ev.g.norm();
      return finish(SolveStatus::Converged, "the Newton step moved at most " + fixed(moved, 7) + " mm");
    }
    if (o.function_tolerance > 0) {
      // Stationary: this step changed W by at most function_tolerance |W| and either moved no
      // vertex by more than step_tolerance or followed another such step (a vertex at the edge
      // of contact swapping planes makes a 2-cycle at the rounding floor of |g|).
      const double e = total_energy(model, springs, penalties, X);
      const bool still = std::abs(ev.energy - e) <= o.function_tolerance * std::abs(e);
      if (still && (moved <= o.step_tolerance || previous_still)) {
        ++s.iterations;
        s.energy = e;
        return finish(SolveStatus::Converged, "stationary: the last step moved at most " + fixed(moved, 7) +
                                                  " mm and changed the energy by " + std::to_string(ev.energy - e));
      }
      previous_still = still;
    }
    log::verbose("newton " + std::to_string(s.iterations) + ": |g| " + std::to_string(s.gradient_norm) + ", E " +
                 std::to_string(ev.energy) + ", " + std::to_string(s.contacts) + " contacts, step " +
                 fixed(step, 4) + ", moved " + fixed(moved, 5) + " mm, min J " +
                 fixed(s.min_J, 3) + (guarded ? ", stopped before a contact" : "") + ", " + fixed(since(t0), 1) + " s");
  }
}

}  // namespace hand::sim
