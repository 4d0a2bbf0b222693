#include "cli_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <fstream>
#include <regex>
#include <sstream>

namespace osteoscale {
namespace {

using testing::runTool;
using testing::ScratchDir;
using testing::slurp;
using testing::specimen;

double numberAfter(const std::string& text, const std::string& key) {
  const auto at = text.find(key);
  EXPECT_NE(at, std::string::npos) << key << " in\n" << text;
  return at == std::string::npos ? 0.0 : std::stod(text.substr(at + key.size()));
}

TEST(CliMesh, InfoReportsCountsAndClosedness) {
  ScratchDir dir;
  const auto run = runTool({"mesh", "info", specimen("gait2392-right/tibia_r.vtp"), "--units", "m"}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("vertices  145"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("faces     286"), std::string::npos);
  EXPECT_NE(run.out.find("surface   closed"), std::string::npos);
  EXPECT_NEAR(numberAfter(run.out, "volume    "), 409275.0, 1.0);  // mm^3
}

/// An ASCII STL of a 60 mm cube with one facet repeated and a fin on one edge: the
/// defects of real exported meshes.
std::string dirtyCubeStl() {
  const double h = 30.0;
  const auto corner = [&](int i) {
    std::ostringstream text;
    text << (i & 1 ? h : -h) << ' ' << (i & 2 ? h : -h) << ' ' << (i & 4 ? h : -h);
    return text.str();
  };
  const int faces[][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                          {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}, {0, 2, 3}};
  std::string text = "solid dirty\n";
  for (const auto& f : faces) {
    text += " facet normal 0 0 0\n  outer loop\n";
    for (int k : f) text += "   vertex " + corner(k) + "\n";
    text += "  endloop\n endfacet\n";
  }
  // A fin: a triangle on the edge (0, 2) with a new vertex.
  text += " facet normal 0 0 0\n  outer loop\n   vertex " + corner(0) + "\n   vertex " + corner(2) +
          "\n   vertex -50 0 0\n  endloop\n endfacet\nendsolid dirty\n";
  return text;
}

TEST(CliMesh, DirtyMeshesAreReadAndReportedNotRefused) {
  ScratchDir dir;
  { std::ofstream(dir / "dirty.stl") << dirtyCubeStl(); }
  const auto json = dir / "info.json";
  auto run = runTool({"mesh", "info", (dir / "dirty.stl").string(), "--json", json.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto info = nlohmann::json::parse(slurp(json));
  EXPECT_EQ(info.at("vertices"), 9);
  EXPECT_EQ(info.at("faces"), 14);
  EXPECT_EQ(info.at("duplicate_faces"), 1);
  // The repeated facet's three edges have three faces, and so does the fin's edge (0, 2),
  // counted once: it is also an edge of the repeated facet.
  EXPECT_EQ(info.at("non_manifold_edges"), 3);
  EXPECT_EQ(info.at("degenerate_faces"), 0);
  EXPECT_EQ(info.at("closed"), false);
  EXPECT_TRUE(info.at("volume_mm3").is_null());
  EXPECT_EQ(info.at("extent_mm"), nlohmann::json::array({80.0, 60.0, 60.0}));
  EXPECT_EQ(info.at("bounds_mm").at("min"), nlohmann::json::array({-50.0, -30.0, -30.0}));
  EXPECT_NE(run.out.find("volume    not defined"), std::string::npos) << run.out;
  EXPECT_NE(run.err.find("warning: mesh '"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("1 duplicate face(s)"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("Repair non Manifold Edges"), std::string::npos) << run.err;
  // Mapping it works, and warns the same.
  run = runTool({"mesh", "transform", (dir / "dirty.stl").string(), "--fit", (std::string(OSTEOSCALE_TEST_DATA) + "/../corpus/fit_identity.json"), "-o",
                 (dir / "mapped.stl").string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.err.find("1 duplicate face(s)"), std::string::npos) << run.err;
}

TEST(CliMesh, OpenSimGeometryIsReadInMetres) {
  ScratchDir dir;
  const auto run = runTool({"mesh", "info", specimen("gait2392-right/tibia_r.vtp")}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("(read as m)"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("size      70.351 x 386.749 x 67.992 mm"), std::string::npos) << run.out;
  EXPECT_EQ(run.err, "");
}

TEST(CliMesh, UnreadableMeshIsAOneLineError) {
  ScratchDir dir;
  { std::ofstream(dir / "broken.stl") << "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0\n"; }
  const auto run = runTool({"mesh", "info", (dir / "broken.stl").string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(run.err.rfind("error: ", 0), 0u) << run.err;
  EXPECT_NE(run.err.find("broken.stl"), std::string::npos);
}

TEST(CliMesh, TransformingWithAMirrorKeepsTheVolumePositive) {
  ScratchDir dir;
  const auto fit = dir / "fit.json";
  auto run = runTool({"fit", specimen("gait2392-right/tibia_r.landmarks.csv"), specimen("vhf-left/tibia_l.landmarks.csv"),
                      "--reflection", "allow", "--json", fit.string()},
                     dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto scale = nlohmann::json::parse(slurp(fit)).at("scale").get<double>();
  const auto out = dir / "mapped.stl";
  run = runTool({"mesh", "transform", specimen("gait2392-right/tibia_r.vtp"), "--units", "m", "--fit", fit.string(),
                 "-o", out.string(), "--output-units", "mm"},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("winding reversed"), std::string::npos) << run.out;
  run = runTool({"mesh", "info", out.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  // s^3 times the source volume, and positive: the normals still point outward.
  EXPECT_NEAR(numberAfter(run.out, "volume    "), std::pow(scale, 3) * 409275.0, 0.001 * 409275.0) << run.out;
  // A mesh output that names an input is refused.
  run = runTool({"mesh", "transform", out.string(), "--fit", fit.string(), "-o", fit.string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("is one of the inputs"), std::string::npos);
}

TEST(CliLandmarks, CheckReportsSurfaceDistancesAndSnaps) {
  ScratchDir dir;
  // Move one landmark 25 mm along x, off the surface.
  std::string text = slurp(specimen("vhf-right/tibia_r.landmarks.csv"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, std::regex("\nmedial_malleolus,([-0-9.]+),")));
  const double x = std::stod(m[1].str());
  text.replace(static_cast<std::size_t>(m.position(1)), m[1].length(), std::to_string(x + 25.0));
  { std::ofstream(dir / "moved.csv") << text; }
  const auto snapped = dir / "snapped.csv";
  auto run = runTool({"landmarks", "check", specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"),
                      (dir / "moved.csv").string(), "--snap", snapped.string()},
                     dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_TRUE(std::regex_search(run.out, std::regex("tibial_tuberosity +0\\.000\n"))) << run.out;
  EXPECT_TRUE(std::regex_search(run.out, std::regex("medial_malleolus +[1-9][0-9.]+  far from the surface"))) << run.out;
  EXPECT_NE(run.err.find("warning: landmark 'medial_malleolus' is"), std::string::npos) << run.err;
  run = runTool({"landmarks", "check", specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), snapped.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.err, "");  // every snapped landmark is on the surface
}

TEST(CliLandmarks, ConvertBetweenFormatsAndFitAcceptsEveryFormat) {
  ScratchDir dir;
  const std::string source = specimen("gait2392-right/tibia_r.landmarks.csv");
  const std::string target = specimen("vhf-left/tibia_l.landmarks.csv");
  auto reference = runTool({"fit", source, target, "--reflection", "allow", "--json", (dir / "ref.json").string()}, dir);
  ASSERT_EQ(reference.exit_code, 0) << reference.err;
  const double scale = nlohmann::json::parse(slurp(dir / "ref.json")).at("scale").get<double>();
  for (const char* name : {"t.mrk.json", "t.fcsv", "t.pp"}) {
    auto run = runTool({"landmarks", "convert", target, (dir / name).string()}, dir);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    EXPECT_NE(run.out.find("8 landmarks, 0 missing"), std::string::npos) << run.out;
    const auto json = dir / (std::string(name) + ".fit.json");
    run = runTool({"fit", source, (dir / name).string(), "--reflection", "allow", "--json", json.string()}, dir);
    ASSERT_EQ(run.exit_code, 0) << name << ": " << run.err;
    EXPECT_NEAR(nlohmann::json::parse(slurp(json)).at("scale").get<double>(), scale, 1e-12) << name;
  }
  // --format overrides the extension.
  { std::ofstream(dir / "t.txt") << slurp(target); }
  auto run = runTool({"fit", source, (dir / "t.txt").string(), "--target-format", "csv", "--reflection", "allow"}, dir);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  run = runTool({"fit", source, (dir / "t.txt").string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("give --format"), std::string::npos) << run.err;
}

TEST(CliLandmarks, DeriveReproducesTheBundledFile) {
  ScratchDir dir;
  const auto out = dir / "derived.csv";
  const auto run = runTool({"landmarks", "derive", specimen("vhf-left/tibia_l.derive.toml"), "-o", out.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(slurp(out), slurp(specimen("vhf-left/tibia_l.landmarks.csv")));
}

TEST(CliRender, LandmarksImageHasTheRequestedSize) {
  ScratchDir dir;
  const auto png = dir / "check.png";
  const auto run = runTool({"render", "landmarks", specimen("gait2392-right/tibia_r.derive.toml"), "-o", png.string(),
                            "--width", "600", "--height", "300", "--part", "proximal"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string bytes = slurp(png);
  ASSERT_GT(bytes.size(), 24u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  auto be32 = [&](std::size_t at) {
    return (static_cast<unsigned char>(bytes[at]) << 24) | (static_cast<unsigned char>(bytes[at + 1]) << 16) |
           (static_cast<unsigned char>(bytes[at + 2]) << 8) | static_cast<unsigned char>(bytes[at + 3]);
  };
  EXPECT_EQ(be32(16), 600);
  EXPECT_EQ(be32(20), 300);
}


TEST(CliMesh, LandmarksTransferPlacesTheRightTibiasLandmarksOnTheLeftFromTheMeshesAlone) {
  // The VHF right tibia's rule landmarks onto her left tibia, which the command is given no
  // frame and no landmark of: the mirror is found, the CSV reads back as landmarks, and the
  // left tibia's own rule-picked tuberosity, 29 mm off where the surfaces put it (study d's
  // flagged landmark), stands out beside the others.
  ScratchDir dir;
  const std::string csv = (dir / "left.csv").string(), json = (dir / "left.json").string();
  const auto run = runTool({"landmarks", "transfer", specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl"), "--atlas-mesh",
                            specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), "--atlas-landmarks",
                            specimen("vhf-right/tibia_r.landmarks.csv"), "--reflection", "allow", "-o", csv, "--json",
                            json},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const nlohmann::json transfer = nlohmann::json::parse(slurp(json));
  EXPECT_TRUE(transfer.at("mirrored").get<bool>());
  EXPECT_GT(transfer.at("pose").at("decisiveness").get<double>(), 1.5);
  EXPECT_LT(transfer.at("pose").at("surface_after").at("mean").get<double>(), 1.1);
  const auto read = runTool({"landmarks", "check", specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl"), csv}, dir);
  ASSERT_EQ(read.exit_code, 0) << read.err;
  const std::string rules = slurp(specimen("vhf-left/tibia_l.landmarks.csv"));
  int far = 0;
  for (const nlohmann::json& landmark : transfer.at("landmarks")) {
    EXPECT_LT(landmark.at("predicted_error").get<double>(), 2.0) << landmark.at("name");
    const std::string name = landmark.at("name");
    const std::size_t at = rules.find("\n" + name + ",");
    ASSERT_NE(at, std::string::npos) << name;
    std::istringstream row(rules.substr(at + name.size() + 2));
    Eigen::Vector3d rule;
    char comma = 0;
    row >> rule.x() >> comma >> rule.y() >> comma >> rule.z();
    const Eigen::Vector3d placed(landmark.at("position")[0], landmark.at("position")[1], landmark.at("position")[2]);
    if ((placed - rule).norm() > 15.0) {
      ++far;
      EXPECT_EQ(name, "tibial_tuberosity") << (placed - rule).norm() << " mm";
    }
  }
  EXPECT_EQ(far, 1);
}

TEST(CliMesh, LandmarksTransferRefusesAMeshOfAFewPointsAndWritesNothing) {
  ScratchDir dir;
  const std::filesystem::path tiny = dir / "tiny.stl";
  std::ofstream(tiny) << "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\n"
                         "endfacet\nendsolid t\n";
  const std::string out = (dir / "out.csv").string();
  const auto run = runTool({"landmarks", "transfer", tiny.string(), "--atlas-mesh",
                            specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), "--atlas-landmarks",
                            specimen("vhf-right/tibia_r.landmarks.csv"), "-o", out},
                           dir);
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("a global alignment needs a bone's surface"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliMesh, LandmarksTransferRefusesAFibulaForATibiaAndWritesNothing) {
  ScratchDir dir;
  const std::string out = (dir / "out.csv").string(), json = (dir / "out.json").string();
  const auto run = runTool({"landmarks", "transfer", specimen("gait2392-right/fibula.vtp"), "--mesh-units", "m",
                            "--atlas-mesh", specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), "--atlas-landmarks",
                            specimen("vhf-right/tibia_r.landmarks.csv"), "-o", out, "--json", json},
                           dir);
  EXPECT_NE(run.exit_code, 0);
  EXPECT_NE(run.err.find("is not shaped like"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(json));
}

TEST(CliMesh, LandmarksCheckAgainstTransferFlagsTheMisPickedTuberosityAlone) {
  // The VHF left tibia's rule landmarks against the right tibia's transferred onto it: the
  // tuberosity's extreme-vertex pick, 29 mm off, is flagged; the others, 2-7 mm from the
  // transfer as extreme vertices are, are not.
  ScratchDir dir;
  const auto run = runTool({"landmarks", "check", specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl"),
                            specimen("vhf-left/tibia_l.landmarks.csv"), "--against-transfer", "--atlas-mesh",
                            specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), "--atlas-landmarks",
                            specimen("vhf-right/tibia_r.landmarks.csv"), "--reflection", "allow"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::istringstream lines(run.out);
  std::string line;
  int flagged = 0;
  while (std::getline(lines, line)) {
    if (line.find("FLAGGED") == std::string::npos) continue;
    ++flagged;
    EXPECT_NE(line.find("tibial_tuberosity"), std::string::npos) << line;
  }
  EXPECT_EQ(flagged, 1) << run.out;
  EXPECT_NE(run.err.find("warning: landmark 'tibial_tuberosity'"), std::string::npos) << run.err;
}

}  // namespace
}  // namespace osteoscale
