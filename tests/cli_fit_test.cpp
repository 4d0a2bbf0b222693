#include "cli_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

namespace osteoscale {
namespace {

using testing::dataFile;
using testing::runTool;
using testing::ScratchDir;
using testing::slurp;
using testing::specimen;

/// Exactly one line on stderr, starting with "error: ".
void expectOneLineError(const testing::ToolRun& run, const std::string& fragment) {
  EXPECT_NE(run.exit_code, 0);
  EXPECT_FALSE(run.signalled);
  EXPECT_EQ(run.err.rfind("error: ", 0), 0u) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  EXPECT_NE(run.err.find(fragment), std::string::npos) << run.err;
}

TEST(CliFit, PrintsASummaryAndWritesTheJsonFields) {
  ScratchDir dir;
  const auto json_path = dir / "fit.json";
  const auto run = runTool({"fit", dataFile("source.csv"), dataFile("target.csv"), "--json", json_path.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("s = 2"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("unmatched (left out): fibular_head"), std::string::npos) << run.out;

  const auto j = nlohmann::json::parse(slurp(json_path));
  EXPECT_NEAR(j.at("scale").get<double>(), 2.0, 1e-12);
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  const double expected[3][3] = {{c, -s, 0}, {s, c, 0}, {0, 0, 1}};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(j.at("rotation")[r][k].get<double>(), expected[r][k], 1e-12);
  EXPECT_NEAR(j.at("translation")[0].get<double>(), 100.0, 1e-9);
  EXPECT_NEAR(j.at("translation")[1].get<double>(), -50.0, 1e-9);
  EXPECT_NEAR(j.at("translation")[2].get<double>(), 25.0, 1e-9);
  EXPECT_NEAR(j.at("determinant").get<double>(), 1.0, 1e-12);
  EXPECT_EQ(j.at("reflection"), "forbid");
  EXPECT_EQ(j.at("reflection_corrected"), false);
  EXPECT_TRUE(j.at("mirror_plane").is_null());
  EXPECT_EQ(j.at("singular_values").size(), 3u);
  EXPECT_LT(j.at("rms").get<double>(), 1e-9);
  EXPECT_NEAR(j.at("helical_angles_deg")[2].get<double>(), 30.0, 1e-9);
  EXPECT_EQ(j.at("landmarks").size(), 7u);
  EXPECT_EQ(j.at("landmarks")[0].at("name"), "medial_malleolus");
  EXPECT_EQ(j.at("landmarks")[0].at("residual").size(), 3u);
  EXPECT_LT(j.at("landmarks")[0].at("distance").get<double>(), 1e-9);
  EXPECT_EQ(j.at("unmatched"), nlohmann::json::array({"fibular_head"}));
  EXPECT_EQ(j.at("unit"), "mm");
  EXPECT_NEAR(j.at("inverse").at("scale").get<double>(), 0.5, 1e-12);
  EXPECT_NE(run.out.find("wrote"), std::string::npos);
}

TEST(CliFit, AllowPicksTheMirrorAndForceNamesThePlane) {
  ScratchDir dir;
  const auto allow_json = dir / "allow.json";
  auto run = runTool({"fit", dataFile("source.csv"), dataFile("target_mirrored.csv"), "--reflection", "allow",
                      "--json", allow_json.string()},
                     dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  auto j = nlohmann::json::parse(slurp(allow_json));
  EXPECT_NEAR(j.at("determinant").get<double>(), -1.0, 1e-12);
  EXPECT_EQ(j.at("handedness").at("mirror_chosen"), true);
  EXPECT_GT(j.at("handedness").at("margin").get<double>(), 10.0);
  EXPECT_LT(j.at("rms").get<double>(), 1e-9);

  const auto force_json = dir / "force.json";
  run = runTool({"fit", dataFile("source.csv"), dataFile("target_mirrored.csv"), "--reflection", "force",
                 "--mirror-plane", "y", "--json", force_json.string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  j = nlohmann::json::parse(slurp(force_json));
  EXPECT_EQ(j.at("mirror_plane"), "y");
  EXPECT_NEAR(j.at("determinant").get<double>(), -1.0, 1e-12);
  EXPECT_LT(j.at("rms").get<double>(), 1e-9);

  // Forbid on mirrored data: det +1, the correction reported, a warning printed.
  run = runTool({"fit", dataFile("source.csv"), dataFile("target_mirrored.csv")}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("correction APPLIED"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("warning: the unconstrained optimum was a reflection"), std::string::npos);
}

TEST(CliFit, RigidKeepsUnitScale) {
  ScratchDir dir;
  const auto json = dir / "rigid.json";
  const auto run = runTool({"fit", dataFile("source.csv"), dataFile("target.csv"), "--rigid", "--json", json.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = nlohmann::json::parse(slurp(json));
  EXPECT_EQ(j.at("scale").get<double>(), 1.0);
  EXPECT_EQ(j.at("mode"), "rigid");
}

TEST(CliFit, MalformedInputNamesFileAndLineAndWritesNothing) {
  ScratchDir dir;
  const auto json = dir / "fit.json";
  const auto run = runTool({"fit", dataFile("malformed.csv"), dataFile("target.csv"), "--json", json.string()}, dir);
  expectOneLineError(run, "malformed.csv:3: landmark 'tibial_tuberosity': y is not a number: 'five'");
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_FALSE(std::filesystem::exists(json));
  // No temporary file is left behind either.
  std::size_t entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    if (entry.path().filename().string()[0] != '.' || entry.path().filename().string().find("tmp") != std::string::npos)
      ++entries;
  }
  EXPECT_EQ(entries, 0u);
}

TEST(CliFit, DegenerateGeometryIsAnError) {
  ScratchDir dir;
  auto run = runTool({"fit", dataFile("collinear.csv"), dataFile("collinear.csv")}, dir);
  expectOneLineError(run, "the source points are collinear");
  run = runTool({"fit", dataFile("three.csv"), dataFile("target.csv"), "--reflection", "allow"}, dir);
  expectOneLineError(run, "--reflection force");
}

TEST(CliFit, AFailedRunLeavesAnEarlierOutputIntact) {
  ScratchDir dir;
  const auto json = dir / "fit.json";
  { std::ofstream(json) << "earlier result\n"; }
  const auto run = runTool({"fit", dataFile("collinear.csv"), dataFile("collinear.csv"), "--json", json.string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(slurp(json), "earlier result\n");
}

TEST(CliFit, RefusesToOverwriteAnInput) {
  ScratchDir dir;
  const auto input = dir / "target.csv";
  std::filesystem::copy_file(dataFile("target.csv"), input);
  const std::string before = slurp(input);
  const auto run = runTool({"fit", dataFile("source.csv"), input.string(), "--json", input.string()}, dir);
  expectOneLineError(run, "is one of the inputs");
  EXPECT_EQ(slurp(input), before);
}

TEST(CliFit, UsageErrorsExitTwoWithOneLine) {
  ScratchDir dir;
  auto run = runTool({"fit", dataFile("source.csv")}, dir);
  expectOneLineError(run, "TARGET is required");
  EXPECT_EQ(run.exit_code, 2);
  run = runTool({"fit", dataFile("source.csv"), dataFile("target.csv"), "--reflection", "sometimes"}, dir);
  expectOneLineError(run, "sometimes");
  EXPECT_EQ(run.exit_code, 2);
  run = runTool({"fit", dataFile("source.csv"), "/nonexistent.csv"}, dir);
  expectOneLineError(run, "/nonexistent.csv");
  run = runTool({"fit", dataFile("source.csv"), dataFile("target.csv"), "--mirror-plane", "x"}, dir);
  expectOneLineError(run, "--mirror-plane needs --reflection force or allow");
}

TEST(CliFit, VersionAndHelp) {
  ScratchDir dir;
  auto run = runTool({"--version"}, dir);
  EXPECT_EQ(run.exit_code, 0);
  // The project version, then the source's git describe where the build saw one.
  EXPECT_EQ(run.out.rfind(std::string("osteoscale ") + OSTEOSCALE_VERSION, 0), 0u) << run.out;
  run = runTool({"fit", "--help"}, dir);
  EXPECT_EQ(run.exit_code, 0);
  EXPECT_NE(run.out.find("--reflection"), std::string::npos);
  EXPECT_NE(run.out.find("--mirror-plane"), std::string::npos);
  run = runTool({}, dir);
  EXPECT_EQ(run.exit_code, 2);
}

TEST(CliFit, UnitsAreConvertedToMillimetres) {
  ScratchDir dir;
  const auto json = dir / "fit.json";
  // Same numbers, the target declared in cm: the scale becomes 20.
  const auto run = runTool({"fit", dataFile("source.csv"), dataFile("target.csv"), "--target-units", "cm", "--json",
                            json.string()},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NEAR(nlohmann::json::parse(slurp(json)).at("scale").get<double>(), 20.0, 1e-11);
}

TEST(CliFit, LandmarksInAnotherUnitThanTheyWereReadInAreAWarningNamingTheMixUp) {
  ScratchDir dir;
  // The gait2392 landmarks are in metres; without their `# unit: m` line they read as mm.
  std::string text = slurp(specimen("gait2392-right/tibia_r.landmarks.csv"));
  text.erase(0, text.find('\n') + 1);
  { std::ofstream(dir / "no_unit.csv") << text; }
  auto run = runTool({"fit", (dir / "no_unit.csv").string(), specimen("vhf-right/tibia_r.landmarks.csv")}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("warning: the landmarks of '" + (dir / "no_unit.csv").string() + "' span 0.3914 mm"),
            std::string::npos)
      << run.out;
  EXPECT_NE(run.out.find("as between m and mm"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("--source-units"), std::string::npos) << run.out;
  // Cross-validation says the same.
  run = runTool({"crossval", (dir / "no_unit.csv").string(), specimen("vhf-right/tibia_r.landmarks.csv")}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.err.find("warning: the landmarks of"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("as between m and mm"), std::string::npos) << run.err;
  // Declared, the warning goes.
  run = runTool({"fit", (dir / "no_unit.csv").string(), specimen("vhf-right/tibia_r.landmarks.csv"), "--source-units",
                 "m"},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.out.find("warning"), std::string::npos) << run.out;
}

TEST(CliFit, SurfaceRefinementOnTheVisibleHumanPairMarksTheTuberosity) {
  ScratchDir dir;
  const auto json = dir / "fit.json";
  const std::vector<std::string> base{"fit", specimen("vhf-right/tibia_r.landmarks.csv"),
                                      specimen("vhf-left/tibia_l.landmarks.csv"), "--reflection", "allow"};
  auto args = base;
  args.insert(args.end(), {"--source-mesh", specimen("vhf-right/VHF_Right_Bone_Tibia_smooth.stl"), "--target-mesh",
                            specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl"), "--refine", "surface", "--json",
                            json.string()});
  auto run = runTool(args, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto fit = nlohmann::json::parse(slurp(json));
  const auto& surface = fit.at("surface");
  // The same person's two tibiae: the surfaces agree to about a millimetre (docs/registration.md).
  EXPECT_LT(surface.at("after").at("mean").get<double>(), 1.1);
  EXPECT_GT(surface.at("before").at("mean").get<double>(), 2.0);
  EXPECT_LT(surface.at("mirror_mean").get<double>(), surface.at("proper_mean").get<double>());
  EXPECT_LT(fit.at("determinant").get<double>(), 0.0);
  for (const auto& landmark : fit.at("landmarks")) {
    EXPECT_EQ(landmark.at("inconsistent").get<bool>(), landmark.at("name") == "tibial_tuberosity") << landmark;
  }
  EXPECT_NE(run.out.find("tibial_tuberosity"), std::string::npos);
  EXPECT_NE(run.out.find("INCONSISTENT: re-pick it, or give it weight 0"), std::string::npos) << run.out;
  // Without both meshes, or with a mesh but no --refine: a clear error, and nothing written.
  std::filesystem::remove(json);
  args = base;
  args.insert(args.end(), {"--refine", "surface", "--json", json.string()});
  run = runTool(args, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("surface refinement needs both meshes"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(json));
}

// A spline fit, end to end: fit --model tps writes the model, and mesh transform, landmarks
// transform and scale map through it. Study e's bent tibia: the spline puts the
// specimen's landmarks where the subject's are (it interpolates at lambda 0).
TEST(CliFit, ASplineFitMapsMeshesLandmarksAndTheAtlas) {
  ScratchDir dir;
  const auto json = dir / "tps.json";
  const std::string source = specimen("known-truth-bent/tibia_r.specimen-landmarks.csv");
  const std::string target = specimen("known-truth-bent/tibia_r.landmarks.csv");
  auto run = runTool({"fit", source, target, "--model", "auto", "--json", json.string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("<- chosen"), std::string::npos) << run.out;
  const auto fit = nlohmann::json::parse(slurp(json));
  EXPECT_EQ(fit.at("model"), "tps");
  EXPECT_EQ(fit.at("models").size(), 4u);
  EXPECT_EQ(fit.at("tps").at("centres").size(), 12u);
  EXPECT_EQ(fit.at("error_model").at("prediction_model"), "tps");

  run = runTool({"landmarks", "transform", source, "--fit", json.string(), "-o", (dir / "mapped.csv").string()}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("(tps)"), std::string::npos) << run.out;
  run = runTool({"mesh", "transform", specimen("gait2392-right/tibia_r.vtp"), "--units", "m", "--fit", json.string(),
                 "-o", (dir / "mapped.stl").string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("tps model"), std::string::npos) << run.out;
  run = runTool({"scale", specimen("gait2392-right/muscle_attachments.csv"), "--units", "m", "--fit",
                 "tibia_r=" + json.string(), "--only-fitted", "--json", (dir / "scaled.json").string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("tibia_r: tps model"), std::string::npos) << run.out;
  const auto scaled = nlohmann::json::parse(slurp(dir / "scaled.json"));
  int mapped = 0;
  for (const auto& point : scaled.at("points")) {
    if (!point.at("mapped").get<bool>()) continue;
    ++mapped;
    EXPECT_GT(point.at("predicted_error").get<double>(), 0.0);  // the spline's own error model
  }
  EXPECT_EQ(mapped, 21);
  // The similarity-only commands refuse what they cannot do, and say how.
  run = runTool({"fit", source, target, "--model", "tps-surface"}, dir);
  expectOneLineError(run, "the tps-surface model is driven by the surface refinement");
  run = runTool({"crossval", source, target, "--model", "affine"}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
}

}  // namespace
}  // namespace osteoscale
