#include <gtest/gtest.h>

#include <filesystem>

#include "hand/core/error.h"
#include "hand/io/csv.h"
#include "hand/io/json.h"
#include "hand/io/output.h"
#include "test_util.h"

using namespace hand;

TEST(Csv, RoundTripWithQuoting) {
  test::TempDir dir;
  io::CsvTable t;
  t.header = {"name", "value"};
  t.rows = {{"a,b", "1.5"}, {"say \"hi\"", "-2"}};
  io::write_csv(dir / "t.csv", t);
  io::CsvTable r = io::read_csv(dir / "t.csv");
  EXPECT_EQ(r.header, t.header);
  EXPECT_EQ(r.rows, t.rows);
  EXPECT_EQ(r.column("value"), 1);
  EXPECT_THROW(r.column("nope"), Error);
}

TEST(Csv, RaggedRowNamesFileAndLine) {
  test::TempDir dir;
  io::write_text_file(dir / "bad.csv", "a,b\n1,2\n3\n");
  try {
    io::read_csv(dir / "bad.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.csv"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos);
  }
}

TEST(Csv, NumbersRejectText) {
  io::CsvTable t{{"x"}, {{"1"}, {"abc"}}};
  EXPECT_THROW(io::csv_numbers(t, "t"), Error);
  t.rows[1][0] = "2e-3";
  EXPECT_DOUBLE_EQ(io::csv_numbers(t, "t")(1, 0), 2e-3);
}

TEST(Csv, FormatNumberRoundTrips) {
  for (double v : {0.1, 1.0 / 3.0, 1e-300, -12345.678901234567, 0.0})
    EXPECT_EQ(std::strtod(io::format_number(v).c_str(), nullptr), v);
}

TEST(Json, ParseErrorNamesFile) {
  test::TempDir dir;
  io::write_text_file(dir / "x.json", "{\"a\": [1, 2,}");
  try {
    io::read_json(dir / "x.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("x.json"), std::string::npos);
  }
  io::write_json(dir / "y.json", nlohmann::json{{"a", 1}});
  EXPECT_EQ(io::read_json(dir / "y.json")["a"], 1);
}

TEST(StagedFile, NothingLeftWithoutCommit) {
  test::TempDir dir;
  std::string target = dir / "sub/out.nii.gz";
  {
    io::StagedFile f(target);
    EXPECT_EQ(io::extension(f.temp()), ".nii.gz");
    io::write_text_file(f.temp(), "x");
  }
  EXPECT_FALSE(std::filesystem::exists(target));
  EXPECT_TRUE(test::folder_has_no_temp_files(dir / "sub"));
  {
    io::StagedFile f(target);
    io::write_text_file(f.temp(), "x");
    f.commit();
  }
  EXPECT_TRUE(std::filesystem::exists(target));
}

TEST(Files, MissingAndEmptyAreNamed) {
  test::TempDir dir;
  EXPECT_THROW(io::require_readable_file(dir / "none.obj"), Error);
  io::write_text_file(dir / "empty.obj", "");
  try {
    io::require_readable_file(dir / "empty.obj");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("empty"), std::string::npos);
  }
}
