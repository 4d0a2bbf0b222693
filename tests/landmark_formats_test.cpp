#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"
#include "test_support.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace osteoscale {
namespace {

std::string data(const std::string& name) { return std::string(OSTEOSCALE_TEST_DATA) + "/" + name; }

LandmarkSet sample() {
  LandmarkSet set;
  set.origin = "memory";
  set.landmarks.push_back({"medial_malleolus", Eigen::Vector3d(10.25, -20.0, -300.125), 1.0, {{"description", "tip"}}});
  set.landmarks.push_back({"Gerdy's tubercle, \"lateral\"", Eigen::Vector3d(1.0 / 3.0, 5e-7, 42.0), 1.0, {}});
  set.landmarks.push_back({"missing_one", Eigen::Vector3d(1.0, 2.0, 3.0), 0.0, {}});
  return set;
}

void expectSameLandmarks(const LandmarkSet& a, const LandmarkSet& b, double tolerance, bool positions_of_missing) {
  ASSERT_EQ(a.landmarks.size(), b.landmarks.size());
  for (std::size_t i = 0; i < a.landmarks.size(); ++i) {
    EXPECT_EQ(a.landmarks[i].name, b.landmarks[i].name);
    EXPECT_EQ(a.landmarks[i].weight, b.landmarks[i].weight) << a.landmarks[i].name;
    if (a.landmarks[i].weight > 0.0 || positions_of_missing) {
      EXPECT_LT((a.landmarks[i].position - b.landmarks[i].position).norm(), tolerance) << a.landmarks[i].name;
    }
  }
}

TEST(LandmarkFormats, FollowTheExtensionWithAnOverride) {
  EXPECT_EQ(landmarkFormatFromPath("a/b.CSV"), LandmarkFormat::Csv);
  EXPECT_EQ(landmarkFormatFromPath("F.mrk.json"), LandmarkFormat::SlicerJson);
  EXPECT_EQ(landmarkFormatFromPath("F.fcsv"), LandmarkFormat::SlicerFcsv);
  EXPECT_EQ(landmarkFormatFromPath("points.pp"), LandmarkFormat::MeshLabPp);
  EXPECT_THROW_WITH(landmarkFormatFromPath("points.txt"), InvalidArgumentError, "give --format");
  EXPECT_EQ(parseLandmarkFormat("meshlab"), LandmarkFormat::MeshLabPp);
  // An override reads a .txt as CSV.
  const auto dir = std::filesystem::temp_directory_path() / ("osteoscale-fmt-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  writeLandmarks(dir / "points.txt", sample(), LandmarkFormat::Csv);
  EXPECT_EQ(readLandmarks(dir / "points.txt", LandmarkFormat::Csv).landmarks.size(), 3u);
  std::filesystem::remove_all(dir);
}

TEST(SlicerJson, ReadsPointListsKeepsMissingPointsVisiblyAndSkipsOtherMarkups) {
  const LandmarkSet set = readLandmarks(data("slicer_lps.mrk.json"));
  ASSERT_EQ(set.landmarks.size(), 4u);  // the Line markup is not a landmark list
  EXPECT_EQ(set.landmarks[0].name, "medial_malleolus");
  EXPECT_EQ(set.landmarks[0].position, Eigen::Vector3d(10.5, -20.0, -300.0));
  EXPECT_EQ(set.landmarks[0].weight, 1.0);
  ASSERT_EQ(set.landmarks[0].extra.size(), 1u);
  EXPECT_EQ(set.landmarks[0].extra[0].second, "tip");
  EXPECT_EQ(set.landmarks[2].name, "gerdy_tubercle");
  EXPECT_EQ(set.landmarks[2].weight, 0.0);  // positionStatus missing
  EXPECT_EQ(set.landmarks[3].weight, 0.0);  // undefined, no position
  EXPECT_FALSE(set.landmarks[3].position.allFinite());
}

TEST(SlicerJson, ConvertsRasToLpsAndHonoursUnits) {
  const LandmarkSet set = readLandmarks(data("slicer_ras_m.mrk.json"));
  EXPECT_EQ(set.file_unit, LengthUnit::Metre);
  // RAS (0.1, 0.2, 0.3) m -> LPS (-100, -200, 300) mm.
  EXPECT_LT((set.landmarks[0].position - Eigen::Vector3d(-100.0, -200.0, 300.0)).norm(), 1e-12);
  EXPECT_LT((set.landmarks[1].position - Eigen::Vector3d(50.0, 0.0, 10.0)).norm(), 1e-12);
  EXPECT_THROW_WITH(readLandmarks(data("slicer_ras_m.mrk.json"), std::nullopt, LengthUnit::Millimetre), ParseError,
                    "the file says its unit is m but mm was declared");
}

TEST(SlicerJson, RoundTrip) {
  const LandmarkSet set = sample();
  const LandmarkSet back = parseSlicerJson(formatSlicerJson(set), "rt.mrk.json");
  expectSameLandmarks(set, back, 1e-12, true);
  EXPECT_EQ(back.landmarks[0].extra, set.landmarks[0].extra);
  const LandmarkSet metres = parseSlicerJson(formatSlicerJson(set, LengthUnit::Metre), "rt.mrk.json");
  EXPECT_EQ(metres.file_unit, LengthUnit::Metre);
  expectSameLandmarks(set, metres, 1e-9, true);
}

TEST(SlicerJson, MalformedFilesNameFileAndPlace) {
  EXPECT_THROW_WITH(parseSlicerJson("{\n  \"markups\": [\n  oops\n]}", "bad.mrk.json"), ParseError,
                    "bad.mrk.json:3: not valid JSON");
  EXPECT_THROW_WITH(parseSlicerJson("{}", "bad.mrk.json"), ParseError, "no \"markups\" array");
  EXPECT_THROW_WITH(parseSlicerJson(R"({"markups":[{"type":"Line"}]})", "bad.mrk.json"), ParseError,
                    "holds no point list");
  EXPECT_THROW_WITH(
      parseSlicerJson(R"({"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[1,2]}]}]})", "b.json"),
      ParseError, "b.json: markups[0].controlPoints[0] ('a'): position must be [x, y, z]");
  EXPECT_THROW_WITH(
      parseSlicerJson(R"({"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[1,"2",3]}]}]})", "b"),
      ParseError, "position[1] is not a finite number");
  EXPECT_THROW_WITH(parseSlicerJson(R"({"markups":[{"type":"Fiducial","coordinateSystem":"IJK"}]})", "b"), ParseError,
                    "coordinateSystem 'IJK' is neither LPS nor RAS");
  EXPECT_THROW_WITH(parseSlicerJson(R"({"markups":[{"type":"Fiducial","coordinateUnits":"furlong"}]})", "b"), ParseError,
                    "unknown coordinateUnits 'furlong'");
  EXPECT_THROW_WITH(parseSlicerJson(R"({"markups":[{"type":"Fiducial","controlPoints":[{"label":"a","position":[1,2,3]},
                    {"label":"a","position":[1,2,3]}]}]})", "b"), ParseError, "duplicate landmark label 'a'");
  EXPECT_THROW_WITH(parseSlicerJson(R"({"markups":[{"type":"Fiducial","controlPoints":[{"label":"a"}]}]})", "b"),
                    ParseError, "a defined control point has no position");
}

TEST(SlicerFcsv, ReadsLegacyRasAndCurrentLpsFiles) {
  const LandmarkSet old_ras = readLandmarks(data("slicer_4_6.fcsv"));
  ASSERT_EQ(old_ras.landmarks.size(), 2u);
  EXPECT_EQ(old_ras.landmarks[0].name, "F-1");
  EXPECT_EQ(old_ras.landmarks[0].position, Eigen::Vector3d(-1.5, -2.5, -3.5));  // RAS -> LPS
  EXPECT_EQ(old_ras.landmarks[1].name, "Gerdy's tubercle, lateral");           // quoted, extra columns
  EXPECT_EQ(old_ras.landmarks[1].extra.at(0).second, "anterolateral");
  const LandmarkSet lps = readLandmarks(data("slicer_4_11.fcsv"));
  EXPECT_EQ(lps.landmarks[0].position, Eigen::Vector3d(1.5, 2.5, -3.5));
  EXPECT_EQ(lps.landmarks[1].weight, 0.0);  // NaN coordinates: missing
  EXPECT_EQ(parseSlicerFcsv("# Markups fiducial file version = 4.6\n# CoordinateSystem = 1\n1,1,2,3,0,0,0,1,1,1,0,A,,\n",
                            "f.fcsv")
                .landmarks[0]
                .position,
            Eigen::Vector3d(1, 2, 3));
  // Slicer 5 keeps the same layout.
  EXPECT_NO_THROW(parseSlicerFcsv("# Markups fiducial file version = 5.2\n# CoordinateSystem = LPS\n"
                                  "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n"
                                  "1,1,2,3,0,0,0,1,1,1,0,A,,\n",
                                  "f.fcsv"));
}

TEST(SlicerFcsv, RoundTrip) {
  const LandmarkSet set = sample();
  const LandmarkSet back = parseSlicerFcsv(formatSlicerFcsv(set), "rt.fcsv");
  expectSameLandmarks(set, back, 1e-12, false);
}

TEST(SlicerFcsv, MalformedFilesNameFileAndLine) {
  EXPECT_THROW_WITH(parseSlicerFcsv("1,2,3\n", "f.fcsv"), ParseError, "f.fcsv:1: not a Slicer .fcsv file");
  EXPECT_THROW_WITH(parseSlicerFcsv("# Markups fiducial file version = 4.11\n# CoordinateSystem = 2\n", "f.fcsv"),
                    ParseError, "f.fcsv:2: CoordinateSystem '2'");
  EXPECT_THROW_WITH(parseSlicerFcsv("# Markups fiducial file version = 4.11\n1,1,2\n", "f.fcsv"), ParseError,
                    "f.fcsv:2: expected at least 12 fields");
  EXPECT_THROW_WITH(parseSlicerFcsv("# Markups fiducial file version = 4.11\n1,1,x,3,0,0,0,1,1,1,0,A,,\n", "f.fcsv"),
                    ParseError, "f.fcsv:2: landmark 'A': y is not a number: 'x'");
  EXPECT_THROW_WITH(parseSlicerFcsv("# Markups fiducial file version = 4.11\n1,1,2,3,0,0,0,1,1,1,0,A,,\n"
                                    "2,1,2,3,0,0,0,1,1,1,0,A,,\n",
                                    "f.fcsv"),
                    ParseError, "f.fcsv:3: duplicate landmark name 'A'");
  EXPECT_THROW_WITH(parseSlicerFcsv("# Markups fiducial file version = 4.11\n", "f.fcsv", LengthUnit::Metre), ParseError,
                    "the file says its unit is mm but m was declared");
}

TEST(MeshLabPp, ReadsPointsAndInactiveOnesAsMissing) {
  const LandmarkSet set = readLandmarks(data("meshlab.pp"), std::nullopt, LengthUnit::Metre);
  ASSERT_EQ(set.landmarks.size(), 3u);
  EXPECT_EQ(set.landmarks[0].position, Eigen::Vector3d(1250.0, -2000.0, 3000.0));
  EXPECT_EQ(set.landmarks[1].weight, 0.0);
  EXPECT_EQ(set.landmarks[2].weight, 1.0);
}

TEST(MeshLabPp, RoundTrip) {
  const LandmarkSet set = sample();
  expectSameLandmarks(set, parseMeshLabPp(formatMeshLabPp(set), "rt.pp"), 1e-12, true);
}

TEST(MeshLabPp, MalformedFilesNameFileAndLine) {
  EXPECT_THROW_WITH(parseMeshLabPp("<PickedPoints>\n<point x='1'\n", "p.pp"), ParseError, "p.pp:");
  EXPECT_THROW_WITH(parseMeshLabPp("<PickedPoints>\n<point x='1'\n", "p.pp"), ParseError, "not valid XML");
  EXPECT_THROW_WITH(parseMeshLabPp("<Other/>", "p.pp"), ParseError, "no <PickedPoints> element");
  EXPECT_THROW_WITH(parseMeshLabPp("<PickedPoints>\n <point x='1' y='2' name='a'/>\n</PickedPoints>", "p.pp"),
                    ParseError, "p.pp:2: point 'a' has no z attribute");
  EXPECT_THROW_WITH(parseMeshLabPp("<PickedPoints>\n\n <point x='1' y='two' z='3' name='a'/>\n</PickedPoints>", "p.pp"),
                    ParseError, "p.pp:3: landmark 'a': y is not a number");
  EXPECT_THROW_WITH(parseMeshLabPp("<PickedPoints><point x='1' y='2' z='3' active='yes' name='a'/></PickedPoints>", "p"),
                    ParseError, "active must be 0 or 1");
}

TEST(LandmarkCsv, MissingLandmarksMayHaveNoCoordinates) {
  const LandmarkSet set = parseLandmarksCsv("name,x,y,z,weight\na,,,,0\nb,1,2,3,1\n", "m.csv");
  EXPECT_FALSE(set.landmarks[0].position.allFinite());
  EXPECT_EQ(set.landmarks[0].weight, 0.0);
  EXPECT_THROW_WITH(parseLandmarksCsv("name,x,y,z,weight\na,,,,1\n", "m.csv"), ParseError, "x is not a number: ''");
  // ...and are written back without them, never as "nan".
  const std::string text = formatLandmarksCsv(set);
  EXPECT_NE(text.find("\na,,,,0\n"), std::string::npos) << text;
  EXPECT_EQ(text.find("nan"), std::string::npos);
}

TEST(LandmarkFormats, ConvertingBetweenAllFormatsKeepsTheLandmarks) {
  const LandmarkSet set = sample();
  for (LandmarkFormat from : {LandmarkFormat::Csv, LandmarkFormat::SlicerJson, LandmarkFormat::MeshLabPp,
                              LandmarkFormat::SlicerFcsv}) {
    const std::string text = formatLandmarks(set, from);
    LandmarkSet back;
    switch (from) {
      case LandmarkFormat::Csv: back = parseLandmarksCsv(text, "x"); break;
      case LandmarkFormat::SlicerJson: back = parseSlicerJson(text, "x"); break;
      case LandmarkFormat::SlicerFcsv: back = parseSlicerFcsv(text, "x"); break;
      case LandmarkFormat::MeshLabPp: back = parseMeshLabPp(text, "x"); break;
    }
    expectSameLandmarks(set, back, 1e-12, false);
  }
}

}  // namespace
}  // namespace osteoscale
