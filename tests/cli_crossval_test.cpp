#include "cli_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

namespace osteoscale {
namespace {

using testing::dataFile;
using testing::runTool;
using testing::ScratchDir;
using testing::slurp;

TEST(CliCrossval, WritesCsvJsonAndMarkdown) {
  ScratchDir dir;
  const auto csv = dir / "cv.csv";
  const auto json = dir / "cv.json";
  const auto markdown = dir / "cv.md";
  const auto run = runTool({"crossval", dataFile("source.csv"), dataFile("target_mirrored.csv"), "--reflection",
                            "allow", "--csv", csv.string(), "--json", json.string(), "--markdown", markdown.string()},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("leave-one-out: similarity fit, reflection allow, 7 folds"), std::string::npos) << run.out;

  const auto j = nlohmann::json::parse(slurp(json));
  ASSERT_EQ(j.at("folds").size(), 7u);
  const auto& fold = j.at("folds")[0];
  for (const char* key : {"name", "measured", "predicted", "error", "distance", "relative_difference",
                          "predicted_tre", "flagged", "degenerate"}) {
    EXPECT_TRUE(fold.contains(key)) << key;
  }
  EXPECT_EQ(fold.at("name"), "medial_malleolus");
  EXPECT_LT(fold.at("distance").get<double>(), 1e-9);  // exact data
  EXPECT_EQ(fold.at("mirrored"), true);
  for (const char* key : {"mean", "median", "max", "rms"}) {
    EXPECT_TRUE(j.at("summary").contains(key)) << key;
    EXPECT_TRUE(j.at("summary").at(key).contains("distance"));
  }
  EXPECT_EQ(j.at("summary").at("folds"), 7);

  const std::string table = slurp(csv);
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 2 + 7);  // comment, header, 7 rows
  EXPECT_NE(table.find("\nmedial_malleolus,"), std::string::npos);

  const std::string md = slurp(markdown);
  EXPECT_NE(md.find("| Point excluded/predicted | x | y | z | distance (mm) | predicted TRE (mm) |"), std::string::npos);
  EXPECT_NE(md.find("| Mean |"), std::string::npos);
}

TEST(CliCrossval, ErrorsWriteNothing) {
  ScratchDir dir;
  const auto json = dir / "cv.json";
  auto run = runTool({"crossval", dataFile("three.csv"), dataFile("target.csv"), "--json", json.string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("error: leave-one-out needs at least 4 landmarks"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(json));
  run = runTool({"crossval", dataFile("source.csv"), dataFile("target.csv"), "--json", json.string(), "--csv",
                 json.string()},
                dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("is named twice"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(json));
}

}  // namespace
}  // namespace osteoscale
