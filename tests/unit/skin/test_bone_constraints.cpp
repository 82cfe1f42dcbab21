#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "hand/io/json.h"
#include "hand/skin/bone_constraints.h"
#include "test_util.h"

using namespace hand;
using nlohmann::json;

namespace {

json constraints_file() {
  return {{"format", "mrihand-constraints"},
          {"version", 1},
          {"tet_vertices", 10},
          {"constraints",
           {{{"vertex", 3},
             {"bone", "mc2"},
             {"point", {1.0, 2.0, 3.0}},
             {"triangle", 7},
             {"barycentric", {0.2, 0.3, 0.5}}},
            {{"vertex", 9}, {"bone", "dist2"}, {"point", {4.0, 5.0, 6.5}}, {"nail", true}}}}};
}

}  // namespace

TEST(BoneConstraints, ReadsHtetsFormat) {
  test::TempDir dir;
  io::write_json(dir / "constraints.json", constraints_file());
  const rig::Skeleton sk = rig::default_skeleton();
  const auto c = skin::load_bone_constraints(dir / "constraints.json", sk, 10);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c[0].vertex, 3);
  EXPECT_EQ(c[0].bone, sk.bone_index("mc2"));
  EXPECT_EQ(c[0].point, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(c[0].nail);
  EXPECT_EQ(c[1].bone, sk.bone_index("dist2"));
  EXPECT_TRUE(c[1].nail);
}

TEST(BoneConstraints, BadFilesNameTheFileAndTheEntry) {
  test::TempDir dir;
  const std::string path = dir / "constraints.json";
  const rig::Skeleton sk = rig::default_skeleton();
  const auto expect_bad = [&](const json& j, int num_vertices,
                              const std::vector<std::string>& words) {
    io::write_json(path, j);
    std::vector<std::string> all = words;
    all.insert(all.begin(), path);
    test::expect_error([&] { skin::load_bone_constraints(path, sk, num_vertices); }, all);
  };
  json j = constraints_file();
  j["constraints"][1]["bone"] = "radius";
  expect_bad(j, 10, {"constraint 1", "'radius'", "skeleton"});
  j = constraints_file();
  j["constraints"][0]["vertex"] = 10;
  j.erase("tet_vertices");
  expect_bad(j, 10, {"constraint 0", "vertex 10", "outside"});
  j = constraints_file();
  j["constraints"][1]["vertex"] = 3;
  expect_bad(j, 10, {"constraint 1", "twice"});
  expect_bad(constraints_file(), 12, {"10 vertices", "12"});
  j = constraints_file();
  j["constraints"][0]["point"] = {1.0, 2.0};
  expect_bad(j, 10, {"constraint 0", "point"});
  j = constraints_file();
  j["format"] = "mrihand-rig";
  expect_bad(j, 10, {"not a constraints file"});
  j = constraints_file();
  j["constraints"][0].erase("vertex");
  expect_bad(j, 10, {"constraint 0", "vertex"});
}

TEST(BoneConstraints, BonesWithoutAJointMoveWithTheirParentsBone) {
  const rig::Skeleton sk = rig::default_skeleton();
  const std::vector<int> of = skin::rigid_bone_of(sk);
  const int capitate = sk.bone_index("capitate");
  ASSERT_EQ(sk.root(), capitate);
  for (const char* carpal :
       {"hamate", "trapezium", "trapezoid", "scaphoid", "lunate", "triquetrum", "pisiform"})
    EXPECT_EQ(of[sk.bone_index(carpal)], capitate) << carpal;
  for (const char* moved : {"capitate", "mc1", "mc3", "prox2", "dist5"})
    EXPECT_EQ(of[sk.bone_index(moved)], sk.bone_index(moved)) << moved;
}
