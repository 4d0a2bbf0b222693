#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include <filesystem>

namespace osteoscale {
namespace {

TEST(LandmarkCsv, ParsesNamesCoordinatesAndWeights) {
  const LandmarkSet set = parseLandmarksCsv(
      "name,x,y,z,weight\n"
      "medial_malleolus,1.5,-2,3e1,0.5\n"
      "tibial_tuberosity,4,5,6,1\n",
      "t.csv");
  ASSERT_EQ(set.landmarks.size(), 2u);
  EXPECT_EQ(set.landmarks[0].name, "medial_malleolus");
  EXPECT_EQ(set.landmarks[0].position, Eigen::Vector3d(1.5, -2.0, 30.0));
  EXPECT_EQ(set.landmarks[0].weight, 0.5);
  EXPECT_EQ(set.landmarks[1].weight, 1.0);
  EXPECT_EQ(set.file_unit, LengthUnit::Millimetre);
  EXPECT_NE(set.find("tibial_tuberosity"), nullptr);
  EXPECT_EQ(set.find("nope"), nullptr);
}

TEST(LandmarkCsv, WeightDefaultsToOneWithoutAColumn) {
  const LandmarkSet set = parseLandmarksCsv("name,x,y,z\na,1,2,3\n", "t.csv");
  EXPECT_EQ(set.landmarks.at(0).weight, 1.0);
}

TEST(LandmarkCsv, AcceptsCommentsBlankLinesQuotesCrlfAndBom) {
  const LandmarkSet set = parseLandmarksCsv(
      "\xEF\xBB\xBF# picked in Slicer\r\n"
      "\r\n"
      "  name , x , y , z \r\n"
      "\"Gerdy's tubercle, lateral\",1,2,3\r\n"
      "   # an indented comment\r\n"
      "\"say \"\"hi\"\"\", +4 , 5,6\r\n"
      "plain,7,8,9",  // no final newline
      "t.csv");
  ASSERT_EQ(set.landmarks.size(), 3u);
  EXPECT_EQ(set.landmarks[0].name, "Gerdy's tubercle, lateral");
  EXPECT_EQ(set.landmarks[1].name, "say \"hi\"");
  EXPECT_EQ(set.landmarks[1].position, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(set.landmarks[2].position, Eigen::Vector3d(7, 8, 9));
}

TEST(LandmarkCsv, ColumnsMayComeInAnyOrderAndExtraColumnsAreKept) {
  const LandmarkSet set = parseLandmarksCsv("z,name,method,x,y\n3,a,extreme point along -z,1,2\n", "t.csv");
  ASSERT_EQ(set.landmarks.size(), 1u);
  EXPECT_EQ(set.landmarks[0].position, Eigen::Vector3d(1, 2, 3));
  ASSERT_EQ(set.landmarks[0].extra.size(), 1u);
  EXPECT_EQ(set.landmarks[0].extra[0].first, "method");
  EXPECT_EQ(set.landmarks[0].extra[0].second, "extreme point along -z");
}

TEST(LandmarkCsv, ConvertsUnitsToMillimetres) {
  const LandmarkSet declared = parseLandmarksCsv("name,x,y,z\na,0.1,0.2,-0.3\n", "t.csv", LengthUnit::Metre);
  EXPECT_NEAR((declared.landmarks[0].position - Eigen::Vector3d(100, 200, -300)).norm(), 0.0, 1e-12);
  EXPECT_EQ(declared.file_unit, LengthUnit::Metre);
  const LandmarkSet stated = parseLandmarksCsv("# unit: cm\nname,x,y,z\na,1,2,3\n", "t.csv");
  EXPECT_EQ(stated.landmarks[0].position, Eigen::Vector3d(10, 20, 30));
  EXPECT_EQ(stated.file_unit, LengthUnit::Centimetre);
  // A declaration that agrees with the file is fine.
  EXPECT_NO_THROW(parseLandmarksCsv("# units = m\nname,x,y,z\na,1,2,3\n", "t.csv", LengthUnit::Metre));
}

TEST(LandmarkCsv, RoundTripIsExact) {
  LandmarkSet set;
  set.origin = "memory";
  set.landmarks.push_back({"a, with comma", Eigen::Vector3d(0.1, 1.0 / 3.0, -1e-7), 0.25, {{"method", "rule \"A\""}}});
  set.landmarks.push_back({"b", Eigen::Vector3d(123456.789, -0.0, 42.0), 0.0, {{"method", ""}}});
  const LandmarkSet back = parseLandmarksCsv(formatLandmarksCsv(set), "again.csv");
  ASSERT_EQ(back.landmarks.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.landmarks[i].name, set.landmarks[i].name);
    EXPECT_EQ(back.landmarks[i].position, set.landmarks[i].position);
    EXPECT_EQ(back.landmarks[i].weight, set.landmarks[i].weight);
    EXPECT_EQ(back.landmarks[i].extra, set.landmarks[i].extra);
  }
  // Written in metres, read back to the same millimetres.
  const LandmarkSet metres = parseLandmarksCsv(formatLandmarksCsv(set, LengthUnit::Metre), "m.csv");
  EXPECT_EQ(metres.file_unit, LengthUnit::Metre);
  EXPECT_NEAR((metres.landmarks[0].position - set.landmarks[0].position).norm(), 0.0, 1e-12);
}

TEST(LandmarkCsvErrors, MissingHeader) {
  EXPECT_THROW_WITH(parseLandmarksCsv("", "empty.csv"), ParseError, "empty.csv: no header line");
  EXPECT_THROW_WITH(parseLandmarksCsv("# only a comment\n\n", "c.csv"), ParseError, "c.csv: no header line");
}

TEST(LandmarkCsvErrors, MissingColumn) {
  EXPECT_THROW_WITH(parseLandmarksCsv("# c\nname,x,y\na,1,2\n", "f.csv"), ParseError,
                    "f.csv:2: the header has no 'z' column");
  // A data row where the header should be.
  EXPECT_THROW_WITH(parseLandmarksCsv("a,1,2,3\n", "f.csv"), ParseError, "f.csv:1: the header has no 'name' column");
}

TEST(LandmarkCsvErrors, WrongFieldCount) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\na,1,2,3\nb,1,2\n", "f.csv"), ParseError,
                    "f.csv:3: expected 4 fields as in the header, found 3");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\na,1,2,3,4\n", "f.csv"), ParseError, "f.csv:2: expected 4 fields");
}

TEST(LandmarkCsvErrors, NonNumericValues) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\na,1,2,3\nknee,1,two,3\n", "f.csv"), ParseError,
                    "f.csv:3: landmark 'knee': y is not a number: 'two'");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,1,,3\n", "f.csv"), ParseError, "y is not a number: ''");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,1.5.2,2,3\n", "f.csv"), ParseError, "x is not a number");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,1,2,3mm\n", "f.csv"), ParseError, "z is not a number: '3mm'");
}

TEST(LandmarkCsvErrors, NonFiniteValues) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,nan,2,3\n", "f.csv"), ParseError,
                    "f.csv:2: landmark 'knee': x is not finite: 'nan'");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,1,-inf,3\n", "f.csv"), ParseError, "y is not finite");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nknee,1,2,1e999\n", "f.csv"), ParseError, "z is out of range: '1e999'");
}

TEST(LandmarkCsvErrors, BadWeights) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z,weight\nknee,1,2,3,-1\n", "f.csv"), ParseError,
                    "f.csv:2: landmark 'knee': weight -1 is negative");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z,weight\nknee,1,2,3,heavy\n", "f.csv"), ParseError,
                    "weight is not a number: 'heavy'");
}

TEST(LandmarkCsvErrors, DuplicateAndEmptyNames) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\na,1,2,3\nb,1,2,3\na,4,5,6\n", "f.csv"), ParseError,
                    "f.csv:4: duplicate landmark name 'a' (first on line 2)");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\n,1,2,3\n", "f.csv"), ParseError, "f.csv:2: empty landmark name");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,name,z\n", "f.csv"), ParseError, "names column 'name' twice");
}

TEST(LandmarkCsvErrors, BadQuoting) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\n\"open,1,2,3\n", "f.csv"), ParseError,
                    "f.csv:2: unterminated quoted field");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\n\"a\"b,1,2,3\n", "f.csv"), ParseError,
                    "unexpected character 'b' after a quoted field");
}

TEST(LandmarkCsvErrors, Units) {
  EXPECT_THROW_WITH(parseLandmarksCsv("# unit: furlong\nname,x,y,z\n", "f.csv"), ParseError,
                    "f.csv:1: unknown unit 'furlong'");
  EXPECT_THROW_WITH(parseLandmarksCsv("# unit: m\nname,x,y,z\n", "f.csv", LengthUnit::Millimetre), ParseError,
                    "f.csv:1: the file says its unit is m but mm was declared");
  EXPECT_THROW_WITH(parseLandmarksCsv("# unit: m\n# unit: mm\nname,x,y,z\n", "f.csv"), ParseError,
                    "a second unit line says mm after m");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\na,1,2,3\n# unit: m\n", "f.csv"), ParseError,
                    "f.csv:3: the unit line must come before the first landmark");
}

TEST(LandmarkCsvErrors, UnreadableFile) {
  EXPECT_THROW_WITH(readLandmarksCsv("/nonexistent/landmarks.csv"), IoError, "cannot read '/nonexistent/landmarks.csv'");
}

LandmarkSet setOf(const std::vector<std::pair<std::string, double>>& names_and_weights, const char* origin) {
  LandmarkSet set;
  set.origin = origin;
  double k = 0.0;
  for (const auto& [name, weight] : names_and_weights) {
    set.landmarks.push_back({name, Eigen::Vector3d(k, 2.0 * k, k * k), weight, {}});
    k += 1.0;
  }
  return set;
}

TEST(LandmarkNames, TheFirstRepeatInFileOrderIsReportedAndLongNamesAreRefused) {
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\nb,0,0,0\na,1,0,0\nc,0,1,0\na,0,0,1\nb,1,1,1\n", "d.csv"), ParseError,
                    "d.csv:5: duplicate landmark name 'a' (first on line 3)");
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z\n" + std::string(300, 'n') + ",0,0,0\n", "long.csv"), ParseError,
                    "long.csv:2: landmark name 'nnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnnn...' is 300 bytes long; the limit is "
                    "256 bytes");
}

TEST(Matching, PairsByNameNotByOrderAndMultipliesWeights) {
  const LandmarkSet source = setOf({{"a", 1.0}, {"b", 0.5}, {"c", 2.0}, {"only_src", 1.0}}, "s.csv");
  const LandmarkSet target = setOf({{"c", 0.5}, {"only_tgt", 1.0}, {"a", 1.0}, {"b", 0.0}}, "t.csv");
  const LandmarkPairs pairs = matchLandmarks(source, target);
  ASSERT_EQ(pairs.names, (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(pairs.source.col(2), source.find("c")->position);
  EXPECT_EQ(pairs.target.col(2), target.find("c")->position);
  EXPECT_EQ(pairs.target.col(0), target.find("a")->position);
  EXPECT_EQ(pairs.weights(0), 1.0);
  EXPECT_EQ(pairs.weights(1), 0.0);
  EXPECT_EQ(pairs.weights(2), 1.0);
  EXPECT_EQ(pairs.source_only, std::vector<std::string>{"only_src"});
  EXPECT_EQ(pairs.target_only, std::vector<std::string>{"only_tgt"});
}

TEST(Matching, AgreesWithALookupByNameOnLargeShuffledSets) {
  // The brute-force twin: for every source landmark, LandmarkSet::find on the target.
  std::mt19937_64 rng(7);
  std::vector<std::pair<std::string, double>> a, b;
  for (int i = 0; i < 3000; ++i) {
    if (i % 7 != 0) a.emplace_back("m" + std::to_string(i), 1.0);
    if (i % 11 != 0) b.emplace_back("m" + std::to_string(i), 0.5);
  }
  std::shuffle(b.begin(), b.end(), rng);
  const LandmarkSet source = setOf(a, "s.csv"), target = setOf(b, "t.csv");
  const LandmarkPairs pairs = matchLandmarks(source, target);
  std::size_t k = 0;
  for (const Landmark& landmark : source.landmarks) {
    const Landmark* partner = target.find(landmark.name);
    if (partner == nullptr) continue;
    ASSERT_LT(k, pairs.names.size());
    EXPECT_EQ(pairs.names[k], landmark.name);
    EXPECT_EQ(pairs.target.col(static_cast<Eigen::Index>(k)), partner->position);
    ++k;
  }
  EXPECT_EQ(k, pairs.names.size());
  EXPECT_EQ(pairs.source_only.size() + k, source.landmarks.size());
  EXPECT_EQ(pairs.target_only.size() + k, target.landmarks.size());
}

TEST(Matching, FewerThanThreeCommonNamesIsAnError) {
  const LandmarkSet source = setOf({{"a", 1.0}, {"b", 1.0}, {"x", 1.0}}, "s.csv");
  const LandmarkSet target = setOf({{"a", 1.0}, {"b", 1.0}, {"y", 1.0}}, "t.csv");
  EXPECT_THROW_WITH(matchLandmarks(source, target), InvalidArgumentError,
                    "only 2 landmark name(s) are common to 's.csv' and 't.csv' (a fit needs 3); only in the source: "
                    "[x]; only in the target: [y]");
}

}  // namespace
}  // namespace osteoscale
