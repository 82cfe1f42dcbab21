#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "hand/core/error.h"
#include "hand/rig/skeleton.h"
#include "test_util.h"

using namespace hand;
using nlohmann::json;

namespace {
// A 3-bone chain: root -> a (1 DOF) -> b (2 DOF).
json chain() {
  return json::parse(R"({
    "bones": [{"name": "root", "label": 2, "parent": null},
              {"name": "a", "label": 3, "parent": "root"},
              {"name": "b", "label": 4, "parent": "a"}],
    "joints": [{"name": "j1", "parent": "root", "child": "a", "dofs": 1,
                "dof_names": ["j1_flex"], "range_deg": [[-10, 90]]},
               {"name": "j2", "parent": "a", "child": "b", "dofs": 2,
                "dof_names": ["j2_flex", "j2_abd"], "range_deg": [[0, 90], [-20, 20]]}]})");
}

std::string error_of(const json& j) {
  try {
    rig::skeleton_from_json(j, "sk.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Skeleton, DefaultHandMatchesThePaper) {
  rig::Skeleton s = rig::default_skeleton();
  EXPECT_EQ(s.bones.size(), 27u);
  int with_dofs = 0, one = 0, two = 0, zero = 0;
  for (const auto& j : s.joints) {
    with_dofs += !j.dofs.empty();
    one += j.dofs.size() == 1;
    two += j.dofs.size() == 2;
    zero += j.dofs.empty();
  }
  EXPECT_EQ(with_dofs, 17);
  EXPECT_EQ(one, 11);
  EXPECT_EQ(two, 6);
  EXPECT_EQ(zero, 2);  // CMC II and III
  EXPECT_EQ(s.dof_count(), 23);
  EXPECT_EQ(s.joints[s.joint_index("cmc2")].dofs.size(), 0u);
  EXPECT_EQ(s.joints[s.joint_index("cmc1")].dofs.size(), 2u);
  EXPECT_EQ(s.topological_order().size(), 27u);
  for (const auto& b : s.bones) EXPECT_GE(b.label, 2);
}

TEST(Skeleton, JsonRoundTrip) {
  rig::Skeleton s = rig::skeleton_from_json(chain(), "chain");
  rig::Skeleton r = rig::skeleton_from_json(rig::skeleton_to_json(s), "again");
  ASSERT_EQ(r.bones.size(), 3u);
  EXPECT_EQ(r.bones[2].parent, 1);
  EXPECT_EQ(r.dof_names(), (std::vector<std::string>{"j1_flex", "j2_flex", "j2_abd"}));
  EXPECT_DOUBLE_EQ(r.joints[1].dofs[1].min_deg, -20);
  test::TempDir dir;
  rig::save_skeleton(dir / "s.json", s);
  EXPECT_EQ(rig::load_skeleton(dir / "s.json").dof_count(), 3);
}

TEST(Skeleton, RejectsCycle) {
  json j = chain();
  j["bones"][0]["parent"] = "b";
  j["bones"].push_back({{"name", "r2"}, {"label", 9}, {"parent", nullptr}});
  std::string e = error_of(j);
  EXPECT_NE(e.find("sk.json"), std::string::npos);
  EXPECT_NE(e.find("cycle"), std::string::npos) << e;
}

TEST(Skeleton, RejectsUnknownBone) {
  json j = chain();
  j["joints"][0]["child"] = "zz";
  EXPECT_NE(error_of(j).find("unknown child bone 'zz'"), std::string::npos);
  j = chain();
  j["bones"][1]["parent"] = "nowhere";
  EXPECT_NE(error_of(j).find("unknown parent bone"), std::string::npos);
}

TEST(Skeleton, RejectsDuplicateAndReservedLabel) {
  json j = chain();
  j["bones"][2]["label"] = 3;
  EXPECT_NE(error_of(j).find("duplicate label 3"), std::string::npos);
  j = chain();
  j["bones"][2]["label"] = 1;
  EXPECT_NE(error_of(j).find("reserved"), std::string::npos);
}

TEST(Skeleton, RejectsBadDofCount) {
  json j = chain();
  j["joints"][0]["dofs"] = 3;
  EXPECT_NE(error_of(j).find("must be 0, 1 or 2"), std::string::npos);
  j = chain();
  j["joints"][1]["dofs"] = 1;
  EXPECT_NE(error_of(j).find("dof_names"), std::string::npos);
  j = chain();
  j["joints"][0]["range_deg"][0] = {90, -10};
  EXPECT_NE(error_of(j).find("min must be below max"), std::string::npos);
}

TEST(Skeleton, RejectsJointAgainstTheTree) {
  json j = chain();
  j["joints"][1]["parent"] = "root";  // b's parent is a
  EXPECT_NE(error_of(j).find("has parent 'a'"), std::string::npos);
  j = chain();
  j["bones"][2]["parent"] = nullptr;
  EXPECT_NE(error_of(j).find("exactly one root"), std::string::npos);
}
