#include "osteoscale/atomic_file.h"
#include "osteoscale/error.h"
#include "osteoscale/units.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace osteoscale {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("osteoscale-core-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(AtomicFile, WritesAndReplacesWholeFilesLeavingNoTemporaries) {
  const fs::path dir = scratch("write");
  const fs::path file = dir / "out.txt";
  writeFileAtomically(file, "first\n");
  EXPECT_EQ(readFile(file), "first\n");
  writeFileAtomically(file, std::string(100000, 'x'));
  EXPECT_EQ(readFile(file).size(), 100000u);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, FailureNamesThePathAndLeavesNothing) {
  EXPECT_THROW_WITH(writeFileAtomically("/nonexistent-folder/out.txt", "x"), IoError,
                    "cannot write '/nonexistent-folder/out.txt': folder '/nonexistent-folder' does not exist");
  const fs::path dir = scratch("folder");
  EXPECT_THROW_WITH(writeFileAtomically(dir, "x"), IoError, "it is a folder");
  EXPECT_THROW_WITH(readFile(dir / "missing"), IoError, "cannot read");
  fs::remove_all(dir);
}

TEST(AtomicFile, SamePathSeesThroughSpellings) {
  const fs::path dir = scratch("same");
  const fs::path file = dir / "a.csv";
  std::ofstream(file) << "x";
  EXPECT_TRUE(samePath(file, dir / "." / "a.csv"));
  EXPECT_FALSE(samePath(file, dir / "b.csv"));
  fs::remove_all(dir);
}

TEST(Units, ConvertAndName) {
  EXPECT_EQ(millimetresPer(parseLengthUnit("m")), 1000.0);
  EXPECT_EQ(millimetresPer(parseLengthUnit("Centimetres")), 10.0);
  EXPECT_EQ(unitName(parseLengthUnit("millimeters")), "mm");
  EXPECT_THROW_WITH(parseLengthUnit("inch"), InvalidArgumentError, "unknown length unit 'inch'");
}

TEST(ParseErrors, CarryFileAndLine) {
  const ParseError e("a.csv", 12, "bad");
  EXPECT_STREQ(e.what(), "a.csv:12: bad");
  EXPECT_EQ(e.line(), 12u);
  EXPECT_STREQ(ParseError("a.csv", 0, "empty").what(), "a.csv: empty");
}

}  // namespace
}  // namespace osteoscale
