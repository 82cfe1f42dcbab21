// The subject folder contract (DESIGN.md): every path where DESIGN.md puts it, pose names and
// discovery, and require()'s message naming the stage that makes a missing input.
#include "hand/subject/subject.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "hand/io/output.h"
#include "test_util.h"

namespace fs = std::filesystem;
using namespace hand;
using subject::Mode;

namespace {

// A file with a byte in it, its folders created.
void touch(const fs::path& p) {
  fs::create_directories(p.parent_path());
  test::write_bytes(p.string(), "x");
}

// Every path function, with the relative path DESIGN.md gives it.
std::vector<std::pair<fs::path, std::string>> every_path(const fs::path& d) {
  using namespace subject;
  return {{skeleton(d), "skeleton.json"},
          {mri(d, "p03"), "mri/p03.nii.gz"},
          {mri_picture(d, "p03"), "mri/p03.png"},
          {seeds(d, "p03"), "seeds/p03.nii.gz"},
          {skin(d), "skin/neutral.obj"},
          {labelled_skin(d), "skin/neutral.ply"},
          {seg_dir(d), "seg"},
          {labels(d, "p03", Mode::Cancellous), "seg/p03-cancellous.nii.gz"},
          {labels(d, "p00", Mode::Full), "seg/p00-full.nii.gz"},
          {bones_dir(d), "bones"},
          {bone_meshes(d, "p03", Mode::Cancellous), "bones/p03/cancellous"},
          {bone_meshes(d, "p00", Mode::Full), "bones/p00/full"},
          {bone_mesh(bone_meshes(d, "p03", Mode::Cancellous), "mc1"), "bones/p03/cancellous/mc1.obj"},
          {reg_dir(d), "reg"},
          {transforms(d), "reg/transforms.json"},
          {registered_meshes(d, "p03"), "reg/p03"},
          {bone_mesh(registered_meshes(d, "p03"), "mc1"), "reg/p03/mc1.obj"},
          {rig_dir(d), "rig"},
          {rig(d), "rig/rig.json"},
          {rig_report(d), "rig/report.csv"},
          {rig_angles(d), "rig/angles.csv"},
          {tet_dir(d), "tet"},
          {tet_mesh(d), "tet/hand.vtu"},
          {tet_constraints(d), "tet/constraints.json"},
          {tet_summary(d), "tet/summary.json"},
          {tet_outer(d), "tet/outer.obj"},
          {tet_inner(d), "tet/inner.obj"},
          {tet_creases(d), "tet/creases.ply"},
          {animation(d, "opposition"), "anim/opposition.csv"},
          {animation(d, "sweep-pip2"), "anim/sweep-pip2.csv"},
          {animation(d, "pinch"), "anim/pinch.csv"},
          {sim_dir(d, "pinch"), "sim/pinch"},
          {skinning_dir(d, "pinch"), "skinning/pinch"},
          {pictures_dir(d), "pictures"},
          {truth_dir(d), "truth"},
          {truth_labels(d, "p03", Mode::Cancellous), "truth/seg/p03-cancellous.nii.gz"},
          {truth_labels(d, "p03", Mode::Full), "truth/seg/p03-full.nii.gz"},
          {truth_bone_meshes(d, "p03", Mode::Full), "truth/bones/p03/full"},
          {truth_bone_meshes(d, "p03", Mode::Cancellous), "truth/bones/p03/cancellous"},
          {truth_tissue(d, "p03"), "truth/tissue/p03.nii.gz"},
          {truth_skin(d, "p03"), "truth/skin/p03.obj"},
          {truth_transforms(d), "truth/transforms.json"},
          {truth_rig(d), "truth/rig.json"},
          {truth_angles(d), "truth/angles.csv"},
          {truth_phantom(d), "truth/phantom.json"}};
}

}  // namespace

TEST(Subject, PathsAreWhereDesignPutsThem) {
  const fs::path d = "some/subject";
  for (const auto& [p, rel] : every_path(d)) EXPECT_EQ(p.generic_string(), "some/subject/" + rel);
}

TEST(Subject, PoseNames) {
  EXPECT_TRUE(subject::is_pose("p00"));
  EXPECT_TRUE(subject::is_pose("p11"));
  for (const char* bad : {"", "p0", "p000", "P00", "q00", "p0a", "neutral", "p-1"})
    EXPECT_FALSE(subject::is_pose(bad)) << bad;
  EXPECT_EQ(subject::pose_name(0), "p00");
  EXPECT_EQ(subject::pose_name(7), "p07");
  EXPECT_EQ(subject::pose_name(99), "p99");
  EXPECT_EQ(subject::kNeutral, subject::pose_name(0));
  test::expect_error([] { subject::pose_name(100); }, {"100"});
  test::expect_error([] { subject::pose_name(-1); }, {"-1"});
  EXPECT_STREQ(subject::mode_name(Mode::Cancellous), "cancellous");
  EXPECT_STREQ(subject::mode_name(Mode::Full), "full");
}

// Every path of the contract has a maker in the library's one table (the table cannot drift
// from the path functions unnoticed); the stages that run per pose are told which.
TEST(Subject, EveryPathHasAMaker) {
  const fs::path d = "subj";
  for (const auto& [p, rel] : every_path(d)) {
    const std::string m = subject::maker(d, p);
    EXPECT_FALSE(m.empty()) << rel;
    for (const char* per_pose : {"mri/", "seeds/", "seg/", "bones/"})
      if (rel.rfind(per_pose, 0) == 0 && rel.find("p03") != std::string::npos)
        EXPECT_NE(m.find("p03"), std::string::npos) << rel << ": " << m;
  }
  EXPECT_EQ(subject::maker(d, "elsewhere/file.obj"), "");
  EXPECT_EQ(subject::maker(d, d / "notes.txt"), "");
}

TEST(Subject, MakersNameTheStage) {
  const fs::path d = "subj";
  using namespace subject;
  EXPECT_EQ(maker(d, labels(d, "p04", Mode::Cancellous)), "run hseg --subject subj --pose p04");
  EXPECT_EQ(maker(d, labels(d, "p00", Mode::Full)), "run hseg --subject subj --pose p00 --mode full");
  EXPECT_EQ(maker(d, bone_meshes(d, "p04", Mode::Cancellous)), "run hsurf --subject subj --pose p04");
  EXPECT_EQ(maker(d, bone_mesh(bone_meshes(d, "p04", Mode::Cancellous), "mc1")),
            "run hsurf --subject subj --pose p04");
  EXPECT_EQ(maker(d, transforms(d)), "run hreg --subject subj");
  EXPECT_EQ(maker(d, bone_mesh(registered_meshes(d, "p02"), "mc1")), "run hreg --subject subj");
  EXPECT_EQ(maker(d, rig(d)), "run hrig fit --subject subj");
  EXPECT_EQ(maker(d, rig_angles(d)), "run hrig fit --subject subj");
  EXPECT_EQ(maker(d, tet_mesh(d)), "run htet --subject subj");
  EXPECT_EQ(maker(d, animation(d, "sweep-pip2")), "run hrig sweep --subject subj --joint pip2");
  EXPECT_EQ(maker(d, animation(d, "opposition")), "run hrig ik --subject subj --opposition");
  EXPECT_NE(maker(d, mri(d, "p05")).find("hphantom subj"), std::string::npos);
  // The subject folder as given, also with a trailing slash.
  EXPECT_EQ(maker("a/b/", transforms("a/b/")), "run hreg --subject a/b/");
}

TEST(Subject, RequireNamesTheStage) {
  test::TempDir t;
  const fs::path d = t.path();
  const fs::path canc = subject::bone_meshes(d, "p00", Mode::Cancellous);
  test::expect_error([&] { subject::require(d, canc); },
                     {canc.string() + ": missing (run hsurf --subject " + d.string() + " --pose p00)"});
  fs::create_directories(canc);
  EXPECT_NO_THROW(subject::require(d, canc));
  test::expect_error([&] { subject::require(d, d / "other.txt"); }, {"other.txt: missing"});
  touch(subject::transforms(d));
  EXPECT_NO_THROW(subject::require(d, subject::transforms(d)));
}

TEST(Subject, FindPoses) {
  test::TempDir t;
  const fs::path d = t.path();
  using subject::PoseData;
  EXPECT_TRUE(subject::find_poses(d, PoseData::Mri).empty());  // no mri/ at all
  for (const char* f : {"mri/p00.nii.gz", "mri/p02.nii.gz", "mri/p00.png", "mri/p07.png",
                        "mri/x.nii.gz", "mri/p1.nii.gz", "seeds/p01.nii.gz",
                        "seg/p00-cancellous.nii.gz", "seg/p00-cancellous.json", "seg/p00-full.nii.gz",
                        "seg/p05-full.nii.gz", "seg/p03-cancellous.nii.gz", "reg/transforms.json"})
    touch(d / f);
  for (const char* f : {"bones/p00/cancellous", "bones/p00/full", "bones/p03/cancellous",
                        "bones/p04/full", "bones/q05/cancellous", "reg/p01", "reg/p00"})
    fs::create_directories(d / f);
  touch(d / "bones/p06/cancellous");  // a file, not the folder of meshes
  using V = std::vector<std::string>;
  EXPECT_EQ(subject::find_poses(d, PoseData::Mri), (V{"p00", "p02"}));
  EXPECT_EQ(subject::find_poses(d, PoseData::Seeds), (V{"p01"}));
  EXPECT_EQ(subject::find_poses(d, PoseData::Labels), (V{"p00", "p03"}));
  EXPECT_EQ(subject::find_poses(d, PoseData::BoneMeshes), (V{"p00", "p03"}));
  EXPECT_EQ(subject::find_poses(d, PoseData::Registered), (V{"p00", "p01"}));
}

// A stage's own folder (reg/, tet/) staged whole and swapped in: the old one goes only then.
TEST(StagedFolder, ReplaceSwapsTheWholeFolder) {
  test::TempDir t;
  const fs::path out = t.path() / "reg";
  touch(out / "old.obj");
  {
    io::StagedFolder f(out.string());
    test::write_bytes(f.file("p01/a.obj"), "new");
    EXPECT_EQ(test::read_bytes((out / "old.obj").string()), "x");  // untouched until commit
    f.commit();
  }
  EXPECT_FALSE(fs::exists(out / "old.obj"));
  EXPECT_EQ(test::read_bytes((out / "p01/a.obj").string()), "new");
  EXPECT_TRUE(test::folder_has_no_temp_files(t.path().string()));
}

TEST(StagedFolder, WithoutCommitNothingChanges) {
  test::TempDir t;
  const fs::path out = t.path() / "reg";
  touch(out / "old.obj");
  {
    io::StagedFolder f(out.string());
    test::write_bytes(f.file("a.obj"), "new");
    f.move_into_place();  // in place, but not committed: undone
    EXPECT_TRUE(fs::exists(out / "a.obj"));
  }
  EXPECT_TRUE(fs::exists(out / "old.obj"));
  EXPECT_FALSE(fs::exists(out / "a.obj"));
  EXPECT_TRUE(test::folder_has_no_temp_files(t.path().string()));
  const fs::path fresh = t.path() / "new/deep/tet";
  {
    io::StagedFolder f(fresh.string());
    test::write_bytes(f.file("hand.vtu"), "x");
  }
  EXPECT_FALSE(fs::exists(t.path() / "new"));  // the parents it made are gone too
}

// A folder the user names: files are moved in, the others stay.
TEST(StagedFolder, MergeKeepsOtherFiles) {
  test::TempDir t;
  const fs::path out = t.path() / "out";
  touch(out / "keep.txt");
  touch(out / "a.obj");
  {
    io::StagedFolder f(out.string(), io::StagedFolder::Mode::Merge);
    test::write_bytes(f.file("a.obj"), "new");
    test::write_bytes(f.file("b.obj"), "new");
    f.commit();
  }
  EXPECT_EQ(test::read_bytes((out / "keep.txt").string()), "x");
  EXPECT_EQ(test::read_bytes((out / "a.obj").string()), "new");
  EXPECT_EQ(test::read_bytes((out / "b.obj").string()), "new");
  EXPECT_TRUE(test::folder_has_no_temp_files(out.string()));
  EXPECT_TRUE(test::folder_has_no_temp_files(t.path().string()));
}
