#pragma once
// One quasi-static frame: Newton on elastic energy plus constraint springs.
#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "hand/sim/assemble.h"
#include "hand/sim/cholmod_solver.h"
#include "hand/sim/contact.h"

namespace hand::sim {

/// A zero-length spring from a vertex to a target point (issue 14: 10 N/mm to the bone point).
struct Spring {
  int vertex = 0;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  ///< mm
  double stiffness = 10.0;                           ///< N/mm
};

struct StaticSolveOptions {
  int max_iterations = 50;
  /// Stop when \f$ \|g\| \le \mathrm{tolerance} \cdot \|g_0\| \f$ (g0: the gradient at the start).
  double gradient_tolerance = 1e-6;
  /// Also stop when \f$ \|g\| \le \f$ this (N); 0: the relative test only.
  double absolute_gradient_tolerance = 0;
  /// Also stop when a Newton step changes W by at most this times |W| and moves no vertex by
  /// more than step_tolerance (mm): the solve is as still as rounding lets it be (contact
  /// planes found anew each iteration leave a floor under |g|). 0: off.
  double function_tolerance = 0;
  double step_tolerance = 1e-5;
  /// Also stop after a full Newton step that moves no vertex by more than this (mm): the
  /// quadratic model's minimum is that close. This bounds the error in position where a
  /// gradient test does not: the tissue is so soft (E 2-6 kPa) that |g| 1e-3 N left a vertex
  /// 0.03 mm from the minimum, in a mode of about 0.02 N/mm. 0: off.
  double newton_step_tolerance = 0;
  /// The Newton system H d = -g is first solved by conjugate gradients preconditioned with
  /// the last factorization (of an earlier iteration, or of the previous frame): when they
  /// reach |H d + g| <= reuse_tolerance |g| in at most reuse_max_cg iterations, no new
  /// factorization is made. Otherwise H is factorized. false: H is factorized every iteration.
  /// Measured on a 38,574-tet hand (PIP flexion in 10-degree frames, 15-18 Newton steps a
  /// frame): a factorization 0.6-0.7 s, a CG iteration about 25 ms (a product with H and two
  /// triangular solves); 2-5 factorizations a frame instead of 15-18, frames 5.8-7.2 s instead
  /// of 11-15 s. Tolerance 1e-3 took 2-3 times the CG iterations for the same Newton steps.
  bool reuse_factorization = true;
  double reuse_tolerance = 1e-2;
  int reuse_max_cg = 20;
  /// Step halvings before the line search gives up.
  int max_line_search = 40;
  /// A full step that was accepted is doubled up to this many times while the energy keeps
  /// falling and no vertex moves more than max_expanded_move (mm) in it (contacts not yet
  /// found could be passed through in a longer one). 0: plain backtracking.
  int max_step_doublings = 4;
  double max_expanded_move = 0.5;
  /// Sufficient decrease (Armijo) constant.
  double armijo = 1e-4;
  /// Each tet's Hessian projected to PSD (Newton's system stays positive definite).
  bool project_hessian = true;
  /// The contact planes stop being found anew once |g| <= this (N) or after this many
  /// iterations: re-found planes shift under a vertex at the edge of contact and make Newton
  /// cycle at |g| 1e-2 (measured: a 4-cycle for 45 iterations). Once frozen, Newton converges
  /// on fixed planes; then one search checks for vertices in contact that have no plane, and
  /// if there are any (deeper than contact_slack mm) the planes are found again, up to
  /// max_contact_rounds times. 0: never frozen.
  double contact_freeze_gradient = 0.1;
  int contact_freeze_iterations = 12;
  double contact_slack = 0.002;
  int max_contact_rounds = 3;
  /// The line search halves a step after which a fresh contact search finds a vertex that was
  /// in front of a surface at the step's start behind it by more than this (mm), beyond what
  /// its held plane accounts for: contacts are found before a surface is passed through, not
  /// after (the planes are then found again). 0: off.
  double new_contact_depth = 0.05;
};

enum class SolveStatus {
  Converged,            ///< relative (or absolute) gradient norm reached
  MaxIterations,        ///< max_iterations without convergence
  LineSearchFailed,     ///< no step with sufficient decrease and no inverted tet
  FactorizationFailed,  ///< the Newton matrix was not positive definite (unheld rigid mode)
  InvertedStart,        ///< the start positions have a tet with J <= 0
};
const char* to_string(SolveStatus s);

/// What one solve did, as Ceres' Solver::Summary (the frame row of frames.csv).
struct StaticSolveSummary {
  SolveStatus status = SolveStatus::MaxIterations;
  std::string message;
  int iterations = 0;              ///< Newton steps taken
  int line_search_halvings = 0;    ///< over all iterations
  int inversion_halvings = 0;      ///< of those, halvings for a tet with J <= 0
  int step_doublings = 0;          ///< over all iterations: full steps made longer
  int contact_halvings = 0;        ///< of the halvings, for a vertex passing unseen into a surface
  double initial_gradient_norm = 0;
  double gradient_norm = 0;        ///< N
  double energy = 0;               ///< elastic + springs (N mm)
  double elastic_energy = 0;       ///< N mm
  double min_J = 0;
  double seconds = 0;
  double assemble_seconds = 0;     ///< energy + gradient + Hessian, all iterations
  double factorize_seconds = 0;    ///< CHOLMOD numeric factorizations, all iterations
  double analyze_seconds = 0;      ///< CHOLMOD symbolic analysis (once)
  double linear_solve_seconds = 0; ///< triangular solves and CG, all iterations
  int factorizations = 0;          ///< numeric factorizations (iterations not solved by CG)
  int cg_iterations = 0;           ///< over all iterations, those that failed included
  double contact_seconds = 0;      ///< contact searches, all iterations
  int contacts = 0;                ///< active plane penalties at the solution
  int contact_rounds = 0;          ///< times the frozen planes were found again
};

/// Finds the contacts at positions X: appends one plane penalty per vertex behind a surface.
/// Called at the start of every Newton iteration; the planes stay fixed for its line search.
using ContactSearch = std::function<void(const Eigen::MatrixXd& X, std::vector<PlanePenalty>& out)>;

/// Whether moving from X to Y carries a vertex unseen into a surface: a search at Y finds it
/// behind a surface by more than `depth` (mm) beyond what its planes in `held` account for,
/// while at X it was in front of that surface's plane. Only crossings count: a vertex already
/// behind a surface at X (which the search may not have reported there) does not.
/// False without a search or for depth <= 0.
bool crosses_unseen(const ContactSearch& search, const std::vector<PlanePenalty>& held, const Eigen::MatrixXd& X,
                    const Eigen::MatrixXd& Y, double depth);

/// Total energy minimised by static_solve:
/// \f[ W(x) = \sum_t V_t \psi(F_t(x)) + \sum_s \frac{k_s}{2} \|x_{i_s} - p_s\|^2 \f]
double spring_energy(const Eigen::MatrixXd& X, const std::vector<Spring>& springs);

/// Newton's method on W(x): per iteration the Hessian with each tet's block projected to PSD
/// plus k I per spring, the Newton step d = -H^-1 g (by CG preconditioned with an earlier
/// factorization, or a new CHOLMOD supernodal factorization; analysis once per solver), and a backtracking line search that halves the step while a tet
/// has J <= 0 or \f$ W(x + a d) > W(x) + c\,a\,g^T d \f$. Stops on the relative gradient norm
/// or max_iterations.
/// @param[in]     model    rest data and pattern of the tet mesh
/// @param[in]     springs  constrained vertices, targets, stiffnesses
/// @param[in,out] X        #V by 3 start positions (warm start), the solution on return
/// Throws hand::Error for a spring naming a missing vertex or a bad stiffness; a solve that
/// does not converge is a status, not an exception.
/// @param[in]     contacts optional: penalties re-found every iteration (PlanePenalty's energy
///                          joins W; convergence is judged with them)
/// @param[in,out] solver   optional: a solver kept across calls on one model, whose symbolic
///                          analysis is then done once (0.7-0.9 s at 150-200k tets), not per call
StaticSolveSummary static_solve(const ElasticModel& model, const std::vector<Spring>& springs,
                                const StaticSolveOptions& options, Eigen::MatrixXd& X,
                                const ContactSearch& contacts = {}, CholmodSolver* solver = nullptr);

}  // namespace hand::sim
