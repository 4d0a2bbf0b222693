// `scale --scale-factors / --scale-setup` and `model lengths`, run as a user runs them.

#include "cli_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>
#include <array>

namespace osteoscale::testing {
namespace {

const std::string kGait2392 = specimen("gait2392-right/gait2392_millard2012muscle.osim");

/// subject01's factors as --scale-factors arguments (docs/opensim.md).
std::vector<std::string> subject01Arguments() {
  std::vector<std::string> args{"scale", kGait2392, "--subject-mass", "72.6"};
  const std::vector<std::pair<std::string, std::string>> factors{
      {"pelvis", "1.02457703783319"}, {"femur", "1.14724"}, {"tibia", "0.988523"}, {"talus", "1.11397807405311"},
      {"calcn", "1.02708476828216"},  {"toes", "1.02708476828216"}};
  for (const auto& [body, s] : factors) {
    for (const char* side : {"", "_r", "_l"}) {
      if (body == "pelvis" && *side != '\0') continue;
      if (body != "pelvis" && *side == '\0') continue;
      args.push_back("--scale-factors");
      args.push_back(body + side + "=" + s);
    }
  }
  args.push_back("--scale-factors");
  args.push_back("torso=1.07971989182957");
  return args;
}

/// study c's tibia fit (gait2392's right tibia onto its known similarity), written by `fit`.
std::string knownTruthTibiaFit(const ScratchDir& scratch) {
  const std::string fit = (scratch / "fit.json").string();
  const ToolRun run = runTool(
      {"fit", specimen("gait2392-right/tibia_r.landmarks.csv"), specimen("known-truth/tibia_r.landmarks.csv"), "--json", fit},
      scratch);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  return fit;
}

/// Every <optimal_fiber_length> of a model, in file order.
std::vector<double> fibreLengths(const std::string& text) {
  std::vector<double> values;
  const std::regex element("<optimal_fiber_length>([^<]+)</optimal_fiber_length>");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), element); it != std::sregex_iterator(); ++it) {
    values.push_back(std::stod((*it)[1]));
  }
  return values;
}

TEST(CliModel, ScaleFactorsReproduceOpenSimsScaleTool) {
  ScratchDir scratch;
  std::vector<std::string> args = subject01Arguments();
  args.insert(args.end(), {"--osim", (scratch / "s01.osim").string(), "--changes-json", (scratch / "c.json").string()});
  const ToolRun run = runTool(args, scratch);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("model mass 75.165 kg -> 72.600 kg"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("92 of 92 muscles' fibre and tendon slack lengths scaled"), std::string::npos) << run.out;
  const std::vector<double> ours = fibreLengths(slurp(scratch / "s01.osim"));
  const std::vector<double> theirs = fibreLengths(slurp(specimen("gait2392-subject01/subject01.osim")));
  ASSERT_EQ(ours.size(), 92u);
  ASSERT_EQ(theirs.size(), 92u);
  for (std::size_t i = 0; i < ours.size(); ++i) EXPECT_NEAR(ours[i] / theirs[i], 1.0, 1e-9) << i;
  const nlohmann::json changes = nlohmann::json::parse(slurp(scratch / "c.json"));
  EXPECT_EQ(changes["muscles"].size(), 92u);
  EXPECT_NEAR(changes["model_mass"][1].get<double>(), 72.6, 1e-9);
}

TEST(CliModel, AScaleSetupFileGivesTheSameModel) {
  ScratchDir scratch;
  std::vector<std::string> args = subject01Arguments();
  std::string scale_set;
  std::vector<std::string> from_setup{"scale", kGait2392, "--subject-mass", "72.6"};
  for (std::size_t i = 4; i + 1 < args.size(); i += 2) {
    const std::string& item = args[i + 1];
    const std::string body = item.substr(0, item.find('=')), s = item.substr(item.find('=') + 1);
    scale_set += "<Scale><scales> " + s + " " + s + " " + s + " </scales><segment>" + body +
                 "</segment><apply>true</apply></Scale>\n";
  }
  std::ofstream(scratch / "setup.xml") << "<?xml version=\"1.0\"?>\n<OpenSimDocument Version=\"40000\"><ScaleTool>"
                                       << "<ModelScaler><ScaleSet><objects>\n"
                                       << scale_set << "</objects></ScaleSet></ModelScaler></ScaleTool></OpenSimDocument>\n";
  args.insert(args.end(), {"--osim", (scratch / "a.osim").string()});
  from_setup.insert(from_setup.end(), {"--scale-setup", (scratch / "setup.xml").string(), "--osim", (scratch / "b.osim").string()});
  ASSERT_EQ(runTool(args, scratch).exit_code, 0);
  const ToolRun run = runTool(from_setup, scratch);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(slurp(scratch / "a.osim"), slurp(scratch / "b.osim"));
}

TEST(CliModel, WhatIsNotAScaleIsRefusedAndNothingIsWritten) {
  ScratchDir scratch;
  const std::string out = (scratch / "out.osim").string();
  const std::string fit = knownTruthTibiaFit(scratch);
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases{
      {{"--scale-factors", "tibia_r=0"}, "a factor must be finite and above 0, not 0"},
      {{"--scale-factors", "tibia_r=1,2"}, "2 factors"},
      {{"--scale-factors", "tibia_r=1.1", "--scale-factors", "tibia_r=1.2"}, "names body 'tibia_r' twice"},
      {{"--scale-factors", "tibia_rr=1.1"}, "no body 'tibia_rr' to scale"},
      {{"--scale-factors", "tibia_r=1.1", "--subject-mass", "-3"}, "the subject mass must be a finite number"},
      {{"--scale-factors", "tibia_r=1.1", "--fit", "tibia_r=" + fit}, "body 'tibia_r' has both a fit (--fit) and scale factors"},
      {{"--subject-mass", "70"}, "give --fit BODY=FIT.json, or --scale-factors"},
      {{"--scale-factors", "tibia_r=1.1", "--inertia", "cylinder"}, "--inertia: cylinder not in {stretch,scale-tool}"},
  };
  for (const auto& [extra, message] : cases) {
    std::vector<std::string> args{"scale", kGait2392, "--osim", out};
    args.insert(args.end(), extra.begin(), extra.end());
    const ToolRun run = runTool(args, scratch);
    EXPECT_NE(run.exit_code, 0) << message;
    EXPECT_NE(run.err.find(message), std::string::npos) << run.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << message;
  }
}

TEST(CliModel, UnequalFactorsNoteTheInertiaRuleAndScaleToolGivesTheCylinder) {
  // Unequal factors on the tibia: by default its inertia follows the stretched mass
  // distribution, and a note says so and names --inertia scale-tool; with it, the Scale
  // Tool's cylinder along the tibia's smallest moment (y) gives Ixx = Izz.
  ScratchDir scratch;
  const std::vector<std::string> base{"scale", kGait2392, "--scale-factors", "tibia_r=1.1,0.9,1.05"};
  std::vector<std::string> stretch = base, cylinder = base;
  stretch.insert(stretch.end(), {"--osim", (scratch / "a.osim").string()});
  cylinder.insert(cylinder.end(), {"--inertia", "scale-tool", "--osim", (scratch / "b.osim").string()});
  const ToolRun a = runTool(stretch, scratch), b = runTool(cylinder, scratch);
  ASSERT_EQ(a.exit_code, 0) << a.err;
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_NE(a.out.find("note: body 'tibia_r' is scaled unequally (1.1, 0.9, 1.05)"), std::string::npos) << a.out;
  EXPECT_EQ(b.out.find("is scaled unequally"), std::string::npos) << b.out;
  const auto inertiaOf = [](const std::string& text) {
    std::smatch match;
    const std::regex tibia(R"(<Body name="tibia_r">[\s\S]*?<inertia>([^<]+)</inertia>)");
    EXPECT_TRUE(std::regex_search(text, match, tibia));
    std::istringstream numbers(match[1].str());
    std::array<double, 6> i{};
    for (double& v : i) numbers >> v;
    return i;
  };
  const std::array<double, 6> i = inertiaOf(slurp(scratch / "a.osim")), j = inertiaOf(slurp(scratch / "b.osim"));
  EXPECT_NEAR(j[0], j[2], 1e-15);
  EXPECT_GT(std::abs(i[0] - i[2]), 1e-4);
}

TEST(CliModel, AFitAndScaleFactorsCombineBodyByBody) {
  // The tibia from its bone fit (a similarity: every location on it s x in its new frame),
  // the femur from a Scale Tool factor: the knee's translations follow the femur's.
  ScratchDir scratch;
  const std::string fit = knownTruthTibiaFit(scratch);
  const ToolRun run = runTool({"scale", kGait2392, "--fit", "tibia_r=" + fit, "--scale-factors", "femur_r=1.2",
                               "--subject-mass", "60", "--osim", (scratch / "out.osim").string(), "--changes-json",
                               (scratch / "c.json").string()},
                              scratch);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const nlohmann::json changes = nlohmann::json::parse(slurp(scratch / "c.json"));
  ASSERT_EQ(changes["frames"].size(), 1u);
  const double s = changes["frames"][0]["scale"].get<double>();
  EXPECT_NEAR(s, 1.08, 0.01);  // study c's known truth: s = 1.08, with 1 mm landmark noise
  EXPECT_NEAR(changes["model_mass"][1].get<double>(), 60.0, 1e-9);
  const std::string out = slurp(scratch / "out.osim");
  EXPECT_NE(out.find("<scale>1.2</scale>"), std::string::npos);  // the knee's translations, by the femur's factor
  // bifemsh_r runs femur -> tibia and grows with both; the left leg is untouched.
  for (const nlohmann::json& m : changes["muscles"]) {
    if (m["muscle"] == "bifemsh_r") EXPECT_GT(m["ratio"].get<double>(), 1.05);
    if (m["muscle"] == "glut_med1_l") EXPECT_EQ(m["scaled"].get<bool>(), false);
  }
  EXPECT_NE(run.out.find("tibia_r    in the subject's frame"), std::string::npos) << run.out;
}

TEST(CliModel, LengthsAreThoseOfTheDefaultPose) {
  ScratchDir scratch;
  const ToolRun run = runTool({"model", "lengths", kGait2392, "--json", (scratch / "l.json").string()}, scratch);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const nlohmann::json lengths = nlohmann::json::parse(slurp(scratch / "l.json"));
  ASSERT_EQ(lengths["muscles"].size(), 92u);
  // semimem_r's conditional via point is active at knee_angle_r = 0 (its range is
  // -0.5585..0.1745): all three points count. vas_lat_r's two conditional points are
  // active only with the knee flexed: three of its five count.
  for (const nlohmann::json& m : lengths["muscles"]) {
    EXPECT_GT(m["length"].get<double>(), 0.03) << m["muscle"];
    EXPECT_LT(m["length"].get<double>(), 0.6) << m["muscle"];
    if (m["muscle"] == "semimem_r") EXPECT_EQ(m["active_points"].size(), 3u);
    if (m["muscle"] == "vas_lat_r") EXPECT_EQ(m["active_points"].size(), 3u);
  }
  EXPECT_NE(run.out.find("semimem_r"), std::string::npos);
}

}  // namespace
}  // namespace osteoscale::testing
