#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/units.h"
#include "osteoscale/core/warning.h"
#include "test_support.h"

#include "osteoscale/core/statistics.h"

#include <gtest/gtest.h>

#include <vector>

#include <cmath>

#include <algorithm>

#include <random>

#include <limits>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sys/stat.h>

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

TEST(AtomicFile, AnInputNotGivenIsNoInput) {
  // An optional input left empty must not match an output the system cannot resolve.
  const std::string long_name = "/tmp/" + std::string(300, 'a') + ".json";
  EXPECT_FALSE(samePath(long_name, ""));
  EXPECT_FALSE(samePath("", ""));
  EXPECT_NO_THROW(checkOutputsAreNotInputs({long_name}, {"", "b.csv"}));
  EXPECT_TRUE(samePath(long_name, long_name));
}

TEST(AtomicFile, RefusesDevicesFifosAndSocketsAndWritesThroughLinks) {
  const fs::path dir = scratch("special");
  EXPECT_THROW_WITH(writeFileAtomically("/dev/null", "x"), IoError,
                    "cannot write '/dev/null': it is a device node; osteoscale writes only regular files");
  const fs::path fifo = dir / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THROW_WITH(writeFileAtomically(fifo, "x"), IoError, "it is a FIFO");
  EXPECT_TRUE(fs::is_fifo(fifo));
  // A link is written through: the target gets the new content, the link stays a link.
  const fs::path target = dir / "real.json";
  std::ofstream(target) << "old";
  fs::create_symlink("real.json", dir / "link.json");
  writeFileAtomically(dir / "link.json", "new");
  EXPECT_TRUE(fs::is_symlink(dir / "link.json"));
  EXPECT_EQ(readFile(target), "new");
  // A dangling link creates its target.
  fs::create_symlink("made.json", dir / "dangling.json");
  writeFileAtomically(dir / "dangling.json", "made");
  EXPECT_EQ(readFile(dir / "made.json"), "made");
  fs::remove_all(dir);
}

TEST(AtomicFile, SeveralOutputsAreWrittenAllOrNothing) {
  const fs::path dir = scratch("several");
  std::ofstream(dir / "a.csv") << "old a";
  // The second output cannot be written: the first keeps its old content.
  EXPECT_THROW_WITH(writeFilesAtomically({{dir / "a.csv", "new a"}, {dir / "missing" / "b.json", "new b"}}), IoError,
                    "missing/b.json");
  EXPECT_EQ(readFile(dir / "a.csv"), "old a");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1) << "no temporaries left";
  writeFilesAtomically({{dir / "a.csv", "new a"}, {dir / "b.json", "new b"}});
  EXPECT_EQ(readFile(dir / "a.csv"), "new a");
  EXPECT_EQ(readFile(dir / "b.json"), "new b");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2) << "no backups left";
  fs::remove_all(dir);
}

TEST(FileNames, NamesFromDataMustBePlain) {
  EXPECT_NO_THROW(checkFileNameComponent("tibia_r", "bone"));
  EXPECT_THROW_WITH(checkFileNameComponent("../x", "bone"), InvalidArgumentError,
                    "bone '../x' holds a path separator");
  EXPECT_THROW_WITH(checkFileNameComponent("..", "bone"), InvalidArgumentError, "is a folder reference");
  EXPECT_THROW_WITH(checkFileNameComponent("a\x1b[2J", "bone"), InvalidArgumentError,
                    "bone 'a\\x1b[2J' holds a control character");
  EXPECT_THROW_WITH(checkFileNameComponent(std::string(257, 'a'), "bone"), InvalidArgumentError,
                    "is 257 bytes long (the limit is 256)");
  EXPECT_THROW_WITH(checkFileNameComponent("", "bone"), InvalidArgumentError, "is empty");
}

TEST(Units, ConvertAndName) {
  EXPECT_EQ(millimetresPer(parseLengthUnit("m")), 1000.0);
  EXPECT_EQ(millimetresPer(parseLengthUnit("Centimetres")), 10.0);
  EXPECT_EQ(unitName(parseLengthUnit("millimeters")), "mm");
  EXPECT_THROW_WITH(parseLengthUnit("inch"), InvalidArgumentError, "unknown length unit 'inch'");
}

TEST(Units, RatiosNameTheUnitMixUpThatExplainsThem) {
  EXPECT_EQ(unitMixUp(1000.0), "m and mm");
  EXPECT_EQ(unitMixUp(1.0 / 924.9), "m and mm");  // a MeshLab .pp in metres read as mm
  EXPECT_EQ(unitMixUp(100.0), "m and cm");
  EXPECT_EQ(unitMixUp(10.5), "cm and mm");
  EXPECT_EQ(unitMixUp(25.4), "inches and mm");
  EXPECT_EQ(unitMixUp(3.0), "");     // no unit pair: another cause
  EXPECT_EQ(unitMixUp(1.0), "");
  EXPECT_EQ(unitMixUp(std::numeric_limits<double>::quiet_NaN()), "");
  EXPECT_EQ(unitMixUp(0.0), "");
  EXPECT_EQ(unitMixUp(1730.0), "");  // the spread of a cluster of attachments, in m read as mm
  EXPECT_EQ(unitMixUp(1730.0, 3.0), "m and mm");
  EXPECT_EQ(unitMixUp(250.0, 3.0), "m and cm");
}

TEST(ParseErrors, CarryFileAndLine) {
  const ParseError e("a.csv", 12, "bad");
  EXPECT_STREQ(e.what(), "a.csv:12: bad");
  EXPECT_EQ(e.line(), 12u);
  EXPECT_STREQ(ParseError("a.csv", 0, "empty").what(), "a.csv: empty");
}

}  // namespace
}  // namespace osteoscale

namespace osteoscale {
namespace {

/// The share of cohorts of @p n Gaussian values, none an outlier, in which some value lies
/// beyond @p threshold robust SDs of the median.
double falseAlarmRate(std::size_t n, double threshold, std::mt19937_64& rng, int trials = 4000) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  int alarms = 0;
  std::vector<double> v(n), deviations(n);
  for (int trial = 0; trial < trials; ++trial) {
    for (double& x : v) x = gauss(rng);
    const double m = median(v);
    for (std::size_t i = 0; i < n; ++i) deviations[i] = std::abs(v[i] - m);
    const double mad = 1.4826 * median(deviations);
    alarms += std::any_of(v.begin(), v.end(), [&](double x) { return std::abs(x - m) > threshold * mad; }) ? 1 : 0;
  }
  return static_cast<double>(alarms) / trials;
}

TEST(OutlierRule, ACleanCohortShowsAnOutlierInOneMetricOneTimeInTwentyAtEverySize) {
  std::mt19937_64 rng(2026);
  for (std::size_t n : {8u, 11u, 30u, 150u}) {
    // 4000 cohorts: the rate's standard error is 0.0034 at 5 %.
    const double rate = falseAlarmRate(n, outlierThreshold(n), rng);
    EXPECT_GT(rate, 0.035) << n;
    EXPECT_LT(rate, 0.065) << n;
    // The fixed 3 robust SDs the page used: an outlier in most cohorts of one in five.
    EXPECT_GT(falseAlarmRate(n, 3.0, rng), 0.15) << n;
  }
}

TEST(OutlierRule, NoOutlierIsCalledAmongFewerThanEight) {
  EXPECT_TRUE(std::isnan(outlierThreshold(3)));
  EXPECT_TRUE(std::isnan(outlierThreshold(7)));
  EXPECT_NEAR(outlierThreshold(8), 4.96, 1e-12);
  EXPECT_NEAR(outlierThreshold(100), 3.75, 1e-12);
  EXPECT_NEAR(outlierThreshold(100000), 4.21, 1e-12);
}

TEST(Median, IsTheMiddleOrTheMeanOfTheTwoMiddlesOfTheFiniteValues) {
  EXPECT_EQ(median({3.0, 1.0, 2.0}), 2.0);
  EXPECT_EQ(median({4.0, 1.0, 3.0, 2.0}), 2.5);
  EXPECT_EQ(median({NAN, 5.0, INFINITY, 1.0}), 3.0);
  EXPECT_TRUE(std::isnan(median({NAN})));
}

// ---- warnings as data ---------------------------------------------------------------

/// docs/warnings.md's code tables: each row "| `code` | severity | ... |", code -> severity.
std::map<std::string, std::string> documentedWarningCodes() {
  std::ifstream in(fs::path(OSTEOSCALE_DOCS) / "warnings.md");
  std::map<std::string, std::string> codes;
  const std::regex row(R"(^\| `([a-z_.]+)` \| (high|medium|low) \|)");
  std::smatch m;
  for (std::string line; std::getline(in, line);) {
    if (std::regex_search(line, m, row)) codes[m[1]] = m[2];
  }
  return codes;
}

TEST(Warnings, EveryCodeIsDocumentedWithItsSeverityAndNoOtherIs) {
  const std::map<std::string, std::string> documented = documentedWarningCodes();
  ASSERT_FALSE(documented.empty()) << "docs/warnings.md has no code table";
  std::set<std::string> codes;
  for (int k = 0; k < kWarningCodeCount; ++k) {
    const auto code = static_cast<WarningCode>(k);
    const std::string name(warningCode(code));
    EXPECT_TRUE(codes.insert(name).second) << "two kinds share the code " << name;
    EXPECT_NE(name, "unknown") << "WarningCode " << k << " has no entry in kindOf()";
    const auto it = documented.find(name);
    ASSERT_NE(it, documented.end()) << name << " is not in docs/warnings.md";
    EXPECT_EQ(it->second, severityName(warningSeverity(code))) << name;
  }
  for (const auto& [name, severity] : documented) EXPECT_EQ(codes.count(name), 1u) << name << " is documented but never given";
}

TEST(Warnings, AWarningTakesItsCodesNameAndSeverity) {
  const Warning w(WarningCode::FitScaleImplausible, "the scale s = 915");
  EXPECT_EQ(w.code, "fit.scale_implausible");
  EXPECT_EQ(w.severity, Severity::High);
  const Warning where = prefixed("tibia_r", w);
  EXPECT_EQ(where.message, "tibia_r: the scale s = 915");
  EXPECT_EQ(where.code, w.code);  // where it arose changes the message, not the kind
  EXPECT_EQ(prefixed("", w).message, w.message);
  EXPECT_EQ(warningLines({w}), std::vector<std::string>{"[high] fit.scale_implausible: the scale s = 915"});
  for (Severity s : {Severity::High, Severity::Medium, Severity::Low}) EXPECT_EQ(parseSeverity(severityName(s)), s);
  EXPECT_THROW(parseSeverity("severe"), InvalidArgumentError);
}

TEST(Warnings, BySeverityPutsHighFirstAndKeepsEachSeveritysOrder) {
  const std::vector<Warning> given{{WarningCode::MeshDuplicateFaces, "low 1"},
                                   {WarningCode::FitHandednessWeak, "medium 1"},
                                   {WarningCode::FitScaleImplausible, "high 1"},
                                   {WarningCode::ImagesUnknownLabel, "low 2"},
                                   {WarningCode::PointsOffMesh, "high 2"}};
  EXPECT_EQ(messagesOf(bySeverity(given)),
            (std::vector<std::string>{"high 1", "high 2", "medium 1", "low 1", "low 2"}));
  EXPECT_TRUE(hasWarning(given, WarningCode::PointsOffMesh));
  EXPECT_FALSE(hasWarning(given, WarningCode::RefinementNoGain));
}

}  // namespace
}  // namespace osteoscale
