// The skinning baseline on real htet outputs: the three-bone finger fixture's tet/ folder,
// read back as hskin will read it, weights on the tets, transferred to the input skin (not
// the remeshed outer surface the tets were built from), posed by the rig.
#include <gtest/gtest.h>

#include "hand/io/tet_io.h"
#include "hand/rig/rig.h"
#include "hand/skin/lbs.h"
#include "hand/skin/skin_weights.h"
#include "skin/tet_locator.h"
#include "test_util.h"
#include "tet/finger_fixture.h"

using namespace hand;

namespace {

struct Finger {
  tet::HandTetInputs in = test::finger_inputs(1.5);
  TetMesh mesh;
  std::vector<skin::BoneConstraint> constraints;
  skin::WeightSummary summary;
  skin::SkinWeights tet_weights, skin_weights;
  Eigen::MatrixX4d barycentric;
  Finger() {
    test::TempDir dir;
    tet::write_hand_tets(dir / "tet", tet::build_hand_tets(in, tet::HandTetOptions()), in.skeleton,
                         {});
    mesh = io::read_tet_mesh(dir / "tet/hand.vtu");
    constraints = skin::load_bone_constraints(dir / "tet/constraints.json", in.skeleton,
                                              static_cast<int>(mesh.V.rows()));
    skin::WeightOptions all;
    all.max_influences = 0;  // truncate once, on the skin
    tet_weights = skin::harmonic_bone_weights(mesh.V, mesh.T, constraints, 3, all, &summary);
    Eigen::VectorXi tet;
    test::locate_in_tets(mesh.V, mesh.T, in.skin.V, 1.0, tet, barycentric);
    skin_weights = skin::interpolate_weights(tet_weights, mesh.T, tet, barycentric);
  }
};

const Finger& finger() {
  static const Finger f;
  return f;
}

}  // namespace

TEST(SkinFinger, HtetsConstraintsGiveWeightsOnEveryVertex) {
  const Finger& f = finger();
  // htet's point field: 1 attached to a bone, 2 a nail vertex.
  const Eigen::VectorXd constrained = f.mesh.point_data.at("constrained").values.col(0);
  EXPECT_EQ(static_cast<Eigen::Index>(f.constraints.size()), (constrained.array() > 0).count());
  for (const auto& c : f.constraints)
    EXPECT_EQ(constrained[c.vertex], c.nail ? 2.0 : 1.0) << c.vertex;
  EXPECT_EQ(f.summary.bones_solved, 3);
  EXPECT_EQ(f.summary.unreached, 0);
  EXPECT_LT(f.summary.max_sum_error, 1e-9);
  for (Eigen::Index i = 0; i < f.tet_weights.W.rows(); ++i)
    EXPECT_NEAR(f.tet_weights.W.row(i).sum(), 1.0, 1e-12) << i;
}

TEST(SkinFinger, SkinOverTheMiddleOfEachBoneFollowsIt) {
  // Measured: min w_meta 0.961 over y in (-25, -10), min w_prox 0.992 over y in (20, 35); the
  // bounds allow 1.5 x the measured shortfall from 1.
  const Finger& f = finger();
  const int meta = f.in.skeleton.bone_index("meta"), prox = f.in.skeleton.bone_index("prox");
  for (Eigen::Index i = 0; i < f.in.skin.V.rows(); ++i) {
    const double y = f.in.skin.V(i, 1);
    if (y > -25 && y < -10) {
      EXPECT_GT(f.skin_weights.W.coeff(i, meta), 1 - 1.5 * 0.039) << i;
    }
    if (y > 20 && y < 35) {
      EXPECT_GT(f.skin_weights.W.coeff(i, prox), 1 - 1.5 * 0.0084) << i;
    }
  }
}

TEST(SkinFinger, FlexedMpMovesTheTipSkinWithTheProximalPhalanx) {
  // MP flexed 60 degrees moves the skin beyond y = 35 by up to 55 mm; measured 0.0076 mm
  // from the proximal phalanx's rigid motion at worst, 1.5 x that allowed.
  const Finger& f = finger();
  const int prox = f.in.skeleton.bone_index("prox");
  const std::vector<rig::Rigid> M =
      rig::forward_kinematics(f.in.skeleton, f.in.rig, {{"mp_flex", 60.0}});
  const Eigen::MatrixXd X = skin::lbs(f.in.skin.V, f.skin_weights, M);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    if (f.in.skin.V(i, 1) <= 35) continue;
    const Eigen::Vector3d x = f.in.skin.V.row(i).transpose();
    EXPECT_LT((X.row(i).transpose() - M[prox] * x).norm(), 1.5 * 0.0076) << i;
  }
}
