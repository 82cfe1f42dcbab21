#pragma once
// hsim's per-frame solve (issue 14): the rig places the bones, the constrained vertices are
// pulled to their bone points, and one quasi-static Newton solve with bone and skin contact
// gives the tissue's shape.
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "hand/io/mesh_io.h"
#include "hand/io/tet_io.h"
#include "hand/rig/anim.h"
#include "hand/rig/rig.h"
#include "hand/rig/skeleton.h"
#include "hand/sim/constraints.h"
#include "hand/sim/static_solve.h"

namespace hand::sim {

/// What hsim reads: htet's folder, a rig and its skeleton.
struct SimInputs {
  std::string tet_dir;
  TetMesh mesh;         ///< tet_dir/hand.vtu
  TriMesh inner;        ///< tet_dir/inner.ply, face label = bone index
  std::vector<BoneConstraint> constraints;  ///< tet_dir/constraints.json
  rig::Skeleton skeleton;
  rig::Rig rig;
  std::string rig_path;
};

/// Reads and cross-checks the inputs. Throws hand::Error naming the file for anything
/// unreadable, and for a rig that does not belong to these tets: a joint of the skeleton the
/// rig lacks, or a joint centre more than 15 mm from the surfaces of its parent and child bones
/// in inner.ply (a rig of another subject, or of another neutral frame).
SimInputs read_sim_inputs(const std::string& tet_dir, const std::string& rig_path,
                          const std::string& skeleton_path);

struct SimOptions {
  double spring = 10.0;             ///< N/mm, constrained vertex to its bone point
  /// N/mm, bone and skin contact penalties. 100: at the thumb opposition's contact frame 10 let the
  /// flexed index's tissue 0.88 mm into its proximal phalanx, 100 lets it 0.13 mm (same convergence).
  double contact_stiffness = 100.0;
  bool bone_collision = true;
  bool self_collision = true;
  double self_exclusion_mm = 8.0;   ///< skin closer than this at rest never collides
  double self_search_mm = 3.0;      ///< how far from a vertex contact is looked for
  /// Load continuation: a change of more than this in any DOF is taken in equal steps.
  double continuation_deg = 4.0;
  /// Start each solve from the last solution carried by the bones' motion (harmonic-weight
  /// blend skinning), not from the last solution itself.
  bool predict = true;
  StaticSolveOptions solve = default_solve();
  /// hsim's Newton settings: the relative test, a full Newton step of at most 1e-3 mm, |g| <=
  /// 1e-5 N (a warm-started frame that does not move is done at once), and a stationary test
  /// (W changes by 1e-9 |W| or less and no vertex moves 1e-4 mm).
  static StaticSolveOptions default_solve() {
    StaticSolveOptions s;
    s.absolute_gradient_tolerance = 1e-5;
    s.newton_step_tolerance = 1e-3;
    s.function_tolerance = 1e-9;
    s.step_tolerance = 1e-4;
    return s;
  }
};

/// One frame's row of frames.csv.
struct FrameResult {
  StaticSolveSummary solve;         ///< of the last continuation step (the frame itself)
  int continuation_steps = 1;       ///< solves taken to reach the frame
  int newton_iterations = 0;        ///< over all its steps
  bool converged = false;           ///< every step converged
  int inverted = 0;                 ///< tets with J <= 0 (the line search keeps this 0)
  double max_penetration_mm = 0;    ///< deepest tissue vertex inside a bone, after the solve
  std::string penetrated_bone;      ///< the bone it is inside (empty: none)
  int penetrating_vertex = -1;      ///< that tet vertex (-1: none)
  int self_contacts = 0;            ///< skin vertices pressed against skin at the solution
  double max_self_penetration_mm = 0;  ///< contacts and folds (below) alike
  int folded_through = 0;           ///< skin vertices more than 1 mm behind skin: folded through, not pressed
  double seconds = 0;
  double factorize_seconds = 0, assemble_seconds = 0, contact_seconds = 0;  ///< over all steps
  int factorizations = 0;           ///< Newton steps not solved by CG on an earlier factorization
  int cg_iterations = 0;
};

/// The FEM model and contact searches of one tet mesh, built once and used for every frame.
class Simulator {
 public:
  Simulator(const SimInputs& in, const SimOptions& o);
  ~Simulator();

  /// Solves the frame with joint angles `to`, starting from positions X at angles `from`
  /// (warm start): in ceil(max |to - from| / continuation_deg) steps of linearly interpolated
  /// angles, each a static solve. X is the solution on return.
  FrameResult solve(const rig::Angles& from, const rig::Angles& to, Eigen::MatrixXd& X) const;

  const ElasticModel& model() const;
  const Eigen::MatrixXd& rest() const;
  /// Bone world transforms at `angles` (root fixed at the neutral pose).
  std::vector<rig::Rigid> bones(const rig::Angles& angles) const;
  /// J = det F per tet, and strain energy density psi (N/mm² = MPa) per tet.
  void tet_fields(const Eigen::MatrixXd& X, Eigen::VectorXd& J, Eigen::VectorXd& psi) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The input and output paths of hsim and hskin, as given on the command line; empty: default.
struct SimPaths {
  std::string subject, tet, rig, skeleton, anim, out, surface;
  bool out_is_default = false;  ///< `out` was made from the subject (a folder the stage owns)
};

/// Fills the defaults. Subject mode: tet/, rig/rig.json, skeleton.json, skin/neutral.ply (or
/// .obj), an animation name looked up as anim/NAME.csv, and `out` = sim/<anim>/ (hsim) or
/// skinning/<anim>/ (hskin, `skinning`); each input required (subject::require names its
/// maker). Explicit mode: TET_DIR/../skeleton.json and TET_DIR/outer.obj.
/// @return a usage error to print (exit 1), empty when the paths are complete
/// Throws hand::Error for a missing subject folder or input.
std::string resolve_sim_paths(SimPaths& p, bool skinning);

/// An animation for hsim or hskin: read_animation's checks, plus a column for every DOF of the
/// rig and every angle within 5 degrees of the rig's range. Throws hand::Error naming the file,
/// the row (1-based data row, with its label) and the column.
rig::Animation load_checked_animation(const std::string& path, const rig::Skeleton& skeleton,
                                      const rig::Rig& rig);

/// The frames' output names: the labels of a poses CSV ("p03"), else "f0000", "f0001", ...
std::vector<std::string> frame_names(const rig::Animation& anim);

}  // namespace hand::sim
