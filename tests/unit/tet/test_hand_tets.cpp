#include <gtest/gtest.h>

#include <cmath>

#include "finger_fixture.h"
#include "hand/core/error.h"
#include "hand/io/tet_io.h"
#include "hand/mesh/mesh_query.h"
#include "hand/mesh/surface_distance.h"
#include "hand/tet/tet_stats.h"
#include "test_util.h"

using namespace hand;

namespace {

const tet::HandTets& finger() {
  static const tet::HandTets r = tet::build_hand_tets(test::finger_inputs(), tet::HandTetOptions());
  return r;
}

// Whether some tet contains p (barycentric coordinates all >= 0).
bool covered(const TetMesh& m, const Eigen::Vector3d& p) {
  for (Eigen::Index t = 0; t < m.T.rows(); ++t) {
    const Eigen::Vector3d a = m.V.row(m.T(t, 0)), b = m.V.row(m.T(t, 1)), c = m.V.row(m.T(t, 2)),
                          d = m.V.row(m.T(t, 3));
    Eigen::Matrix3d M;
    M << b - a, c - a, d - a;
    const Eigen::Vector3d l = M.partialPivLu().solve(p - a);
    if (l.minCoeff() >= -1e-9 && l.sum() <= 1 + 1e-9) return true;
  }
  return false;
}

}  // namespace

TEST(HandTets, FingerMeshIsValidAndKeepsItsSurfaces) {
  const tet::HandTets& r = finger();
  const tet::TetStats s = tet::tet_stats(r.mesh.V, r.mesh.T);
  EXPECT_GT(s.tets, 5000);
  EXPECT_EQ(s.inverted, 0);
  EXPECT_EQ(s.degenerate, 0);
  EXPECT_GT(s.min_dihedral_deg, 5.5);  // measured 8.35 deg
  EXPECT_TRUE(r.figures["tetgen"]["boundary_is_input"].get<bool>());
  // Volume: skin capsule less the bones, less the removed joint tets (a little).
  const double skin = M_PI * 81 * 85 + 4.0 / 3 * M_PI * 729;
  const double bones = 4.0 / 3 * M_PI * 27 + M_PI * 16 * 29 + 4.0 / 3 * M_PI * 64 + M_PI * 3.5 * 3.5 * 32.5 +
                       4.0 / 3 * M_PI * 3.5 * 3.5 * 3.5;
  // Measured -1.25%: the removed joint tets and the inscribed polyhedra.
  EXPECT_NEAR(s.volume, skin - bones, 0.019 * (skin - bones));
}

TEST(HandTets, RemeshedSkinIsFineOnTheCreaseAndCoarseElsewhere) {
  const tet::HandTets& r = finger();
  const auto& o = r.figures["outer"];
  EXPECT_NEAR(o["mean_edge_crease_mm"].get<double>(), 0.5, 0.05);  // measured 0.506
  // The coarse side includes the transition bands (measured 2.09 mm).
  EXPECT_NEAR(o["mean_edge_other_mm"].get<double>(), 2.1, 0.3);
  EXPECT_LT(o["distance_to_input_mean_mm"].get<double>(), 0.03);  // measured 0.018 mm
  EXPECT_GT(o["min_angle_deg"].get<double>(), 6.5);  // measured 10.2 deg
  // The automatic crease lies across the flexion (+z) side at the joint centre (y = -1).
  double area = 0, y = 0;
  for (Eigen::Index f = 0; f < r.outer.F.rows(); ++f) {
    if (r.outer.face_labels[f] == 0 || r.outer.face_labels[f] >= 1000) continue;  // not nails
    const Eigen::Vector3d c = (r.outer.V.row(r.outer.F(f, 0)) + r.outer.V.row(r.outer.F(f, 1)) +
                               r.outer.V.row(r.outer.F(f, 2))) / 3.0;
    EXPECT_GT(c.z(), 0.0);
    area += 1;
    y += c.y();
  }
  ASSERT_GT(area, 20);
  EXPECT_NEAR(y / area, -1.0, 0.5);
}

TEST(HandTets, NoTetIsLeftInTheJointGap) {
  const tet::HandTets& r = finger();
  const auto& mp = r.figures["joint_tets"]["mp"];
  EXPECT_GT(mp["removed"].get<int>(), 0);
  EXPECT_GT(mp["gap_samples"].get<int>(), 5);
  EXPECT_EQ(mp["gap_samples_in_tets"].get<int>(), 0);
  // Points in the 1 mm gap between the meta head (y = 3) and the prox base (y = 4).
  // Off the axis the capsules' ends diverge and the facing surfaces (normals within 45 degrees of
  // opposite) end: there the hull, as in the paper, leaves the rim of the gap.
  for (double x : {-0.7, 0.0, 0.7})
    for (double z : {-0.7, 0.0, 0.7}) EXPECT_FALSE(covered(r.mesh, Eigen::Vector3d(x, 3.5, z))) << x << " " << z;
}

TEST(HandTets, ConstrainedVerticesStayOutOfTheSweptRegion) {
  const tet::HandTets& r = finger();
  const auto in = test::finger_inputs();
  std::map<int, int> per_bone;
  std::vector<Eigen::Vector3d> meta;
  for (const auto& c : r.constraints) {
    ++per_bone[c.bone];
    if (!c.nail && c.bone == 1) meta.push_back(r.mesh.V.row(c.vertex));
  }
  EXPECT_GT(per_bone[0], 10);
  EXPECT_GT(per_bone[1], 10);
  EXPECT_GT(per_bone[2], 10);
  // Brute force, every degree of the range: no attached meta vertex comes within 2.5 mm of prox.
  Eigen::MatrixXd P(meta.size(), 3);
  for (std::size_t i = 0; i < meta.size(); ++i) P.row(i) = meta[i];
  double closest = 1e9;
  for (int q = -10; q <= 90; ++q) {
    const rig::Rigid M = in.rig.joints[1].motion(Eigen::VectorXd::Constant(1, q)).inverse();
    Eigen::MatrixXd Q = (P * M.linear().transpose()).rowwise() + M.translation().transpose();
    Eigen::VectorXd D;
    mesh::point_mesh_distances(in.bones[2].V, in.bones[2].F, Q, D);
    closest = std::min(closest, D.minCoeff());
  }
  EXPECT_GE(closest, 2.5 - 1e-6);
  // And the head does slide: part of it is free.
  EXPECT_GT(r.figures["sweep"]["mp"]["parent_faces_in_region"].get<int>(), 10);
}

TEST(HandTets, FlexionReleaseFreesTheBoneSurfaceOnTheClosingSideOfTheJoint) {
  // The finger's mp flexes towards +z about x through (0, -1, 0). Attached vertices within
  // 6 mm of it: count them by side, with and without the release.
  const auto in = test::finger_inputs();
  tet::HandTetOptions o;
  o.flexion_release_mm = 6;
  const tet::HandTets released = tet::build_hand_tets(in, o);
  auto near_joint = [](const tet::HandTets& r, double side) {
    int n = 0;
    for (const auto& c : r.constraints) {
      const Eigen::Vector3d x = r.mesh.V.row(c.vertex).transpose() - Eigen::Vector3d(0, -1, 0);
      if (!c.nail && x.norm() < 6 && side * x.z() > 0) ++n;
    }
    return n;
  };
  EXPECT_GT(near_joint(finger(), +1), 5);
  EXPECT_EQ(near_joint(released, +1), 0);
  EXPECT_EQ(near_joint(released, -1), near_joint(finger(), -1));
  EXPECT_GT(near_joint(released, -1), 5);
  const int freed = static_cast<int>(finger().constraints.size() - released.constraints.size());
  EXPECT_GT(freed, 5);
  EXPECT_LE(freed, released.figures["flexion_release"]["inner_vertices"].get<int>());
  EXPECT_EQ(finger().figures["flexion_release"]["inner_vertices"].get<int>(), 0);
}

TEST(HandTets, MaterialsFollowTheRegions) {
  const tet::HandTets& r = finger();
  const auto& n = r.figures["tets_per_material"];
  EXPECT_GT(n.value("default", 0), 100);
  EXPECT_GT(n.value("dorsal", 0), 100);
  EXPECT_GT(n.value("crease", 0), 10);
  const Field& E = r.mesh.cell_data.at("E_Pa");
  for (Eigen::Index t = 0; t < E.values.rows(); ++t) {
    const double e = E.values(t, 0);
    EXPECT_TRUE(e == 12000 || e == 6000 || e == 2000) << e;
  }
}

TEST(HandTets, WritesEveryOutputAndReadsBack) {
  const tet::HandTets& r = finger();
  test::TempDir dir;
  const auto in = test::finger_inputs();
  tet::write_hand_tets(dir / "tet", r, in.skeleton, {"veg", "msh"});
  for (const char* f : {"hand.vtu", "hand.node", "hand.ele", "hand.veg", "hand.msh", "outer.obj", "inner.obj",
                        "creases.ply", "constraints.json", "summary.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / ("tet/" + std::string(f)))) << f;
  const TetMesh back = io::read_tet_mesh(dir / "tet/hand.vtu");
  EXPECT_EQ(back.T.rows(), r.mesh.T.rows());
  EXPECT_EQ(back.cell_data.count("material"), 1u);
  EXPECT_EQ(back.point_data.count("constrained"), 1u);
}

TEST(HandTets, BoneOutsideTheSkinIsBadInput) {
  auto in = test::finger_inputs(1.5);
  in.bones[2].V.col(1).array() += 30;  // the tip pokes out of the skin
  EXPECT_THROW(tet::build_hand_tets(in, tet::HandTetOptions()), Error);
}


namespace {

// Two three-phalanx fingers along +y, `spacing` mm apart in x, MP joints at y = 0, each
// finger's skin a capsule of radius 8; a palm capsule up to `palm_top` on the midline.
double joined_mm(double spacing, double palm_top, bool* beyond_web) {
  tet::HandTetInputs in;
  std::string bones = R"({"name": "carpal", "label": 2, "parent": null})", joints;
  int label = 3;
  for (const char* f : {"a", "b"}) {
    const std::string s(f);
    std::string parent = "carpal";
    for (const char* b : {"mc", "prox", "mid", "dist"}) {
      bones += R"(, {"name": ")" + std::string(b) + s + R"(", "label": )" + std::to_string(label++) +
               R"(, "parent": ")" + parent + "\"}";
      const bool flex = std::string(b) != "mc";
      joints += std::string(joints.empty() ? "" : ", ") + R"({"name": "j)" + std::string(b) + s + R"(", "parent": ")" +
                parent + R"(", "child": ")" + b + s + R"(", "dofs": )" + (flex ? "1" : "0") + R"(, "dof_names": )" +
                (flex ? "[\"" + std::string(b) + s + "_flex\"]" : "[]") + R"(, "range_deg": )" +
                (flex ? "[[0, 90]]" : "[]") + "}";
      parent = std::string(b) + s;
    }
  }
  in.skeleton = rig::skeleton_from_json(
      nlohmann::json::parse(R"({"name": "two fingers", "bones": [)" + bones + R"(], "joints": [)" + joints + "]}"),
      "two fingers");
  const double y0[] = {-30, 1, 41, 66}, y1[] = {-1, 39, 64, 85}, centre[] = {-35, 0, 40, 65};
  in.bones.push_back(test::capsule_mesh({0, -50, 0}, {0, -50.01, 0}, 3, 1.0));
  for (int f = 0; f < 2; ++f)
    for (int k = 0; k < 4; ++k) {
      const double x = f * spacing;
      in.bones.push_back(test::capsule_mesh({x, y0[k], 0}, {x, y1[k], 0}, 3, 1.0));
      rig::RigJoint j = rig::rig_joint_of(in.skeleton, in.skeleton.joints[static_cast<std::size_t>(4 * f + k)]);
      j.center = Eigen::Vector3d(x, centre[k], 0);
      in.rig.joints.push_back(j);
    }
  mesh::ImplicitMeshOptions o;
  o.facet_size_mm = 1.5;
  o.approximation_mm = 0.15;
  const TriMesh skin = mesh::mesh_implicit(
      [&](const Eigen::Vector3d& p) {
        return std::min({test::capsule(p, {0, -40, 0}, {0, 84, 0}, 8), test::capsule(p, {spacing, -40, 0}, {spacing, 84, 0}, 8),
                         test::capsule(p, {0.5 * spacing, -40, 0}, {0.5 * spacing, palm_top - 16, 0}, 16)});
      },
      Eigen::Vector3d(0.5 * spacing, 20, 0), 90, o);
  const nlohmann::json pairs = tet::joined_digits(in, mesh::MeshQuery(skin.V, skin.F, "two fingers"));
  EXPECT_EQ(pairs.size(), 1u);
  if (pairs.empty()) return -1;
  EXPECT_NEAR(pairs[0]["first_bone_mm"].get<double>(), 40.0, 1e-9);
  *beyond_web = pairs[0]["beyond_web"].get<bool>();
  return pairs[0]["joined_mm"].get<double>();
}

}  // namespace

TEST(HandTets, FingersJoinedBeyondTheirWebAreFound) {
  bool beyond = false;
  // 14 mm apart with radius 8: one volume all the way, through the tip: 40 + 25 + 23 mm
  // (measured 87.99).
  EXPECT_NEAR(joined_mm(14, 0, &beyond), 88.0, 0.5);
  EXPECT_TRUE(beyond);
  // 24 mm apart: separate above a palm whose top is 12 mm past the MP joints on the midline
  // (measured 8.00: the samples are 4 mm apart along the 40 mm first bone, and the one at 12 mm
  // lies on the palm's surface).
  const double web = joined_mm(24, 12, &beyond);
  EXPECT_GE(web, 8.0);
  EXPECT_LE(web, 12.0);
  EXPECT_FALSE(beyond);
}
