#include "cli_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <regex>

#include <csignal>
#include <cstdlib>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

namespace osteoscale {
namespace {

using testing::runTool;
using testing::ScratchDir;
using testing::slurp;
using testing::specimen;

TEST(CliRun, RunsAStudyAndPrintsTimings) {
  ScratchDir dir;
  const auto out = dir / "study-c";
  const auto run = runTool({"run", specimen("studies/c-known-truth.toml"), "--output", out.string(), "--no-render",
                            "--timings"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  for (const char* stage : {"load", "fit", "crossval", "write", "wait", "render", "report", "record", "total"}) {
    EXPECT_NE(run.out.find("  " + std::string(stage) + " "), std::string::npos) << stage << "\n" << run.out;
  }
  EXPECT_TRUE(std::filesystem::exists(out / "report.html"));
  EXPECT_NE(run.out.find("atlas: 43 muscles, 47 points mapped"), std::string::npos) << run.out;
}

// With images, the render stage lists each image, the wait for the display meshes and the
// 3D view; they are parts of the stage, so together they are not more than it.
TEST(CliRun, TimingsListEachImageWithinTheRenderStage) {
  ScratchDir dir;
  const auto out = dir / "study-e";
  const auto run = runTool({"run", specimen("studies/e-known-truth-bent.toml"), "--output", out.string(), "--timings"}, dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(run.out, m, std::regex("\n  render +([0-9.]+) s\n")));
  const double render = std::stod(m[1]);
  double parts = 0.0;
  for (const char* part : {"tibia_r crossval", "tibia_r display meshes (wait)", "tibia_r overlay", "tibia_r attachments",
                           "tibia_r 3D view", "PNG files (wait)"}) {
    const std::regex line("\n    " + std::regex_replace(std::string(part), std::regex("[()]"), "\\$&") + " +([0-9.]+) s");
    ASSERT_TRUE(std::regex_search(run.out, m, line)) << part << "\n" << run.out;
    parts += std::stod(m[1]);
  }
  EXPECT_LE(parts, render + 5 * 0.0005) << run.out;  // each printed to 1 ms
  for (const char* image : {"overlay", "attachments", "crossval"}) {
    EXPECT_TRUE(std::filesystem::exists(out / "images" / (std::string("tibia_r_") + image + ".png"))) << image;
  }
}

TEST(CliRun, AStudyErrorIsOneLineAndLeavesNoFolder) {
  ScratchDir dir;
  { std::ofstream(dir / "bad.toml") << "name = \"x\"\noutput = \"out\"\n[atlas]\ntable = \"nothing.csv\"\nfoo = 1\n"; }
  const auto run = runTool({"run", (dir / "bad.toml").string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("bad.toml:5: 'atlas.foo': unknown key"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

/// A bundled study, its relative paths made absolute, changed by @p edit and written into
/// @p dir as study.toml.
std::filesystem::path editedStudy(const ScratchDir& dir, const std::string& study,
                                  const std::function<std::string(std::string)>& edit) {
  std::string text = std::regex_replace(slurp(specimen("studies/" + study)), std::regex("\\.\\./"), specimen(""));
  text = std::regex_replace(text, std::regex("output = \"[^\"]*\""), "output = \"" + (dir / "out").string() + "\"");
  const std::filesystem::path path = dir / "study.toml";
  std::ofstream(path) << edit(text);
  return path;
}

/// The study of @p edit is refused with one line holding @p message, and writes nothing.
void expectRefused(const std::string& study, const std::function<std::string(std::string)>& edit,
                   const std::string& message) {
  ScratchDir dir;
  const auto run = runTool({"run", editedStudy(dir, study, edit).string(), "--no-render"}, dir);
  EXPECT_EQ(run.exit_code, 1) << run.out;
  EXPECT_NE(run.err.find(message), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
}

TEST(CliRun, ABodyTheAtlasDoesNotHaveIsRefusedWithTheNearestNames) {
  // Misspelt the same way throughout, it used to map nothing and write the model back unchanged.
  expectRefused("b-gait2392-right-to-vhf-right.toml",
                [](std::string text) { return std::regex_replace(text, std::regex("\\.tibia_r\\]"), ".tibia_rr]"); },
                "has no body 'tibia_rr', so its fit would map nothing (did you mean tibia_r or tibia_l?)");
}

TEST(CliRun, ARightSpecimenUnderALeftBodysNameIsRefused) {
  // The right tibia's landmarks fitted for body tibia_l used to map the left leg's muscles.
  expectRefused("b-gait2392-right-to-vhf-right.toml",
                [](std::string text) { return std::regex_replace(text, std::regex("\\.tibia_r\\]"), ".tibia_l]"); },
                "[specimen.tibia_l] is a right bone (side = \"right\"), but 'tibia_l' is a left body of the atlas");
}

TEST(CliRun, ASubjectOfTheOtherSideWithoutAMirrorIsRefused) {
  expectRefused("a-gait2392-right-to-vhf-left.toml",
                [](std::string text) {
                  return std::regex_replace(text, std::regex("reflection = \"allow\""), "reflection = \"forbid\"");
                },
                "[subject.tibia_r] is a left bone, but the atlas body 'tibia_r' is right and [fit.tibia_r] forbids a "
                "mirror");
}

TEST(CliRun, SwappedSpecimenAndSubjectAreRefused) {
  // The points used to land 0.78 m from the bone with no warning at all.
  expectRefused("b-gait2392-right-to-vhf-right.toml",
                [](std::string text) {
                  text = std::regex_replace(text, std::regex("\\[specimen\\."), "[SWAP.");
                  text = std::regex_replace(text, std::regex("\\[subject\\."), "[specimen.");
                  return std::regex_replace(text, std::regex("\\[SWAP\\."), "[subject.");
                },
                "Are [specimen.femur_r] and [subject.femur_r] swapped, or is a unit wrong?");
}

TEST(CliRun, AMeshInMetresIsNamedAndMeshUnitsReadsIt) {
  // A subject mesh in metres beside landmarks in mm: the run names the mix-up and the key,
  // where it used to say only that the meshes do not overlap; with mesh_units it runs.
  ScratchDir dir;
  { std::ofstream(dir / "identity.json") << R"({"scale": 1, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [0, 0, 0], "unit": "mm"})"; }
  ASSERT_EQ(runTool({"mesh", "transform", specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl"), "--fit",
                     (dir / "identity.json").string(), "-o", (dir / "left_m.stl").string(), "--output-units", "m"},
                    dir)
                .exit_code,
            0);
  const auto study = [&](const std::string& extra) {
    return editedStudy(dir, "d-vhf-right-to-vhf-left.toml", [&](std::string text) {
      return std::regex_replace(text, std::regex("\\[subject\\.tibia_r\\]\n[^\\[]*"),
                                "[subject.tibia_r]\nmesh = \"" + (dir / "left_m.stl").string() + "\"\nlandmarks = \"" +
                                    specimen("vhf-left/tibia_l.landmarks.csv") + "\"\nside = \"left\"\n" + extra + "\n");
    });
  };
  auto run = runTool({"run", study("").string(), "--no-render"}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("their extents differ 983-fold, as between m and mm"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("give [subject.tibia_r] mesh_units (or units)"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out"));
  run = runTool({"run", study("mesh_units = \"m\"").string(), "--no-render"}, dir);
  EXPECT_EQ(run.exit_code, 0) << run.err;
  const std::string fit = slurp(dir / "out" / "fits" / "tibia_r.json");
  const double after = nlohmann::json::parse(fit)["surface"]["after"]["mean"].get<double>();
  EXPECT_LT(after, 1.0) << "the refined surfaces agree as in study d (0.836 mm)";
}

TEST(CliScale, AFitForABodyTheAtlasDoesNotHaveIsRefused) {
  ScratchDir dir;
  auto run = runTool({"fit", specimen("gait2392-right/tibia_r.landmarks.csv"), specimen("vhf-right/tibia_r.landmarks.csv"),
                      "--json", (dir / "fit.json").string()},
                     dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  run = runTool({"scale", specimen("gait2392-right/gait2392_millard2012muscle.osim"), "--fit",
                 "tibia_rr=" + (dir / "fit.json").string(), "--osim", (dir / "scaled.osim").string()},
                dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("has no body 'tibia_rr', so its fit would map nothing (did you mean tibia_r or tibia_l?)"),
            std::string::npos)
      << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "scaled.osim"));
}

TEST(CliRun, AKilledRunLeavesTheEarlierResultAndTheNextRunCleansUp) {
  ScratchDir dir;
  const auto out = dir / "study-c";
  const std::string study = specimen("studies/c-known-truth.toml");
  ASSERT_EQ(runTool({"run", study, "--output", out.string(), "--no-render"}, dir).exit_code, 0);
  const std::string earlier = slurp(out / "run.json");
  { std::ofstream(out / "earlier.txt") << "from the first run"; }
  // A real run, killed with SIGKILL while it renders into its staging folder.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::unsetenv("DISPLAY");
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::dup2(null, 2);
    ::execl(OSTEOSCALE_EXE, OSTEOSCALE_EXE, "run", study.c_str(), "--output", out.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto staging = [&] {
    std::vector<std::filesystem::path> found;
    for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
      if (entry.path().filename().string().rfind(".study-c.tmp-", 0) == 0) found.push_back(entry.path());
    }
    return found;
  };
  // Wait for its staging folder to hold images (it is then rendering), at most 60 s.
  for (int waited = 0; waited < 6000; ++waited) {
    const auto found = staging();
    if (!found.empty() && std::filesystem::exists(found.front() / "images") &&
        !std::filesystem::is_empty(found.front() / "images")) {
      break;
    }
    ::usleep(10000);
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be killed";
  EXPECT_EQ(slurp(out / "run.json"), earlier) << "the earlier result must be intact";
  EXPECT_TRUE(std::filesystem::exists(out / "earlier.txt"));
  ASSERT_EQ(staging().size(), 1u) << "a killed run leaves its staging folder";
  // The next run into the same place removes it, and replaces the earlier result.
  ASSERT_EQ(runTool({"run", study, "--output", out.string(), "--no-render"}, dir).exit_code, 0);
  EXPECT_TRUE(staging().empty());
  EXPECT_FALSE(std::filesystem::exists(out / "earlier.txt")) << "the earlier result is replaced whole";
}

// A full disk, for real: a tmpfs too small for the results. It needs mount (root, or
// CAP_SYS_ADMIN), and fails where it cannot mount: a skip would pass unseen. Only an
// explicit OSTEOSCALE_NO_MOUNT=1 skips it, for a developer's machine without the
// capability; CI checks the capability first (.ci/run) and never sets it.
TEST(CliOutputs, AFullDiskIsAClearErrorAndLosesNothing) {
  ScratchDir dir;
  const auto disk = dir / "small";
  std::filesystem::create_directories(disk);
  const std::string mount = "mount -t tmpfs -o size=96k tmpfs " + testing::shellQuote(disk.string()) + " 2>/dev/null";
  if (std::system(mount.c_str()) != 0) {
    const char* opt_out = std::getenv("OSTEOSCALE_NO_MOUNT");
    if (opt_out != nullptr && std::string(opt_out) == "1") GTEST_SKIP() << "OSTEOSCALE_NO_MOUNT=1: no tmpfs mounted";
    FAIL() << "cannot mount a tmpfs at " << disk << " (needs root or CAP_SYS_ADMIN); set OSTEOSCALE_NO_MOUNT=1 to "
              "skip this test knowingly";
  }
  struct Unmount {
    std::string path;
    ~Unmount() { (void)std::system(("umount " + testing::shellQuote(path)).c_str()); }
  } unmount{disk.string()};
  // A run whose results (~230 kB) do not fit: exit 1, a message naming the cause, no folder.
  const auto run = runTool({"run", specimen("studies/c-known-truth.toml"), "--output", (disk / "out").string(),
                            "--no-render"},
                           dir);
  EXPECT_EQ(run.exit_code, 1) << run.err;
  EXPECT_NE(run.err.find("No space left on device"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(disk / "out"));
  EXPECT_TRUE(std::filesystem::is_empty(disk)) << "no staging folder or temporary left";
  // Two outputs where the second does not fit: the first keeps its earlier content.
  { std::ofstream(disk / "a.csv") << "earlier"; }
  { std::ofstream(disk / "filler") << std::string(90 * 1024, 'x'); }
  const auto crossval = runTool({"crossval", specimen("known-truth/tibia_r.landmarks.csv"),
                                 specimen("known-truth/tibia_r.landmarks.csv"), "--csv", (disk / "a.csv").string(),
                                 "--json", (disk / "b.json").string()},
                                dir);
  EXPECT_EQ(crossval.exit_code, 1) << crossval.err;
  EXPECT_EQ(slurp(disk / "a.csv"), "earlier");
  EXPECT_FALSE(std::filesystem::exists(disk / "b.json"));
}

TEST(CliRender, OneStudyImageFromGivenInputs) {
  ScratchDir dir;
  for (const char* image : {"overlay", "attachments", "crossval"}) {
    const auto png = dir / (std::string(image) + ".png");
    const auto run = runTool({"render", "study", specimen("studies/a-gait2392-right-to-vhf-left.toml"), "--bone",
                              "tibia_r", "--image", image, "-o", png.string(), "--width", "400", "--height", "300"},
                             dir);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    EXPECT_EQ(slurp(png).substr(1, 3), "PNG");
  }
  const auto run = runTool({"render", "study", specimen("studies/a-gait2392-right-to-vhf-left.toml"), "--bone",
                            "femur_r", "-o", (dir / "x.png").string()},
                           dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("the study has no bone 'femur_r' (it fits: tibia_r)"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.png"));
}

TEST(CliSimulate, AttitudeWritesTheCsvAndPlotWithoutAProgressBarOffATerminal) {
  ScratchDir dir;
  const auto csv = dir / "attitude.csv";
  const auto png = dir / "fig2.png";
  const auto run = runTool({"simulate", "attitude", "--markers", "3-6", "--trials", "20", "--seed", "7", "--csv",
                            csv.string(), "--plot", png.string()},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(run.err, "");  // stderr is a file here: no progress bar
  const std::string table = slurp(csv);
  EXPECT_EQ(table.rfind("markers,ardiff,rms_angle_error_deg,reflection_corrections,trials\n3,", 0), 0u) << table;
  EXPECT_EQ(std::count(table.begin(), table.end(), '\n'), 5);
  EXPECT_NE(table.find("\n6,"), std::string::npos);
  EXPECT_EQ(slurp(png).substr(1, 3), "PNG");
}

TEST(CliScale, MapsAnAtlasWithFitJsons) {
  ScratchDir dir;
  const auto fit = dir / "tibia.json";
  auto run = runTool({"fit", specimen("gait2392-right/tibia_r.landmarks.csv"), specimen("vhf-left/tibia_l.landmarks.csv"),
                      "--reflection", "allow", "--json", fit.string()},
                     dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto csv = dir / "scaled.csv";
  const auto json = dir / "scaled.json";
  run = runTool({"scale", specimen("gait2392-right/muscle_attachments.csv"), "--units", "m", "--fit",
                 "tibia_r=" + fit.string(), "--csv", csv.string(), "--json", json.string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;  // bones without a fit: their points are left out, and counted
  EXPECT_NE(run.err.find("warning: no fit for bone 'femur_r': its 26 point(s) of 26 muscle(s)"), std::string::npos)
      << run.err;
  EXPECT_NE(run.err.find("--keep-unmapped"), std::string::npos);
  EXPECT_NE(slurp(csv).find(",omitted,"), std::string::npos);
  run = runTool({"scale", specimen("gait2392-right/muscle_attachments.csv"), "--units", "m", "--fit",
                 "tibia_r=" + fit.string(), "--keep-unmapped", "--only-fitted", "--csv", csv.string(), "--json",
                 json.string()},
                dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto j = nlohmann::json::parse(slurp(json));
  int mapped = 0;
  for (const auto& p : j.at("points")) {
    if (!p.at("mapped").get<bool>()) continue;
    ++mapped;
    EXPECT_EQ(p.at("body"), "tibia_l");  // mirrored: relabelled
    EXPECT_GT(p.at("predicted_tre").get<double>(), 0.0);
  }
  EXPECT_EQ(mapped, 21);
  EXPECT_NE(slurp(csv).find("# unit: mm\n"), std::string::npos);
  run = runTool({"scale", specimen("gait2392-right/muscle_attachments.csv"), "--fit", "tibia_r"}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("expected BODY=FIT.json"), std::string::npos) << run.err;
}

}  // namespace
}  // namespace osteoscale

namespace osteoscale {
namespace {

// No output of any command on the bundled data may hold NaN or infinity: JSON has no
// such numbers, and a CSV cell "nan" would be read back as a number by spreadsheets.
TEST(CliOutputs, HoldNoNanOrInfAcrossAllCommands) {
  using testing::runTool;
  using testing::ScratchDir;
  using testing::specimen;
  ScratchDir dir;
  const std::string tibia = specimen("gait2392-right/tibia_r.landmarks.csv");
  const std::string left = specimen("vhf-left/tibia_l.landmarks.csv");
  std::vector<std::vector<std::string>> commands{
      {"run", specimen("studies/a-gait2392-right-to-vhf-left.toml"), "--output", (dir / "a").string()},
      {"run", specimen("studies/b-gait2392-right-to-vhf-right.toml"), "--output", (dir / "b").string(), "--no-render"},
      {"run", specimen("studies/c-known-truth.toml"), "--output", (dir / "c").string(), "--no-render"},
      {"fit", tibia, left, "--reflection", "allow", "--json", (dir / "fit.json").string()},
      {"crossval", tibia, left, "--reflection", "allow", "--csv", (dir / "cv.csv").string(), "--json",
       (dir / "cv.json").string(), "--markdown", (dir / "cv.md").string()},
      {"scale", specimen("gait2392-right/muscle_attachments.csv"), "--units", "m", "--fit",
       "tibia_r=" + (dir / "fit.json").string(), "--keep-unmapped", "--csv", (dir / "scaled.csv").string(), "--json",
       (dir / "scaled.json").string()},
      {"landmarks", "convert", left, (dir / "l.mrk.json").string()},
      {"landmarks", "convert", left, (dir / "l.fcsv").string()},
      {"landmarks", "convert", left, (dir / "l.pp").string()},
      {"landmarks", "derive", specimen("vhf-right/femur_r.derive.toml"), "-o", (dir / "femur.csv").string()},
      {"landmarks", "check", specimen("vhf-right/FemurR.stl"), specimen("vhf-right/femur_r.landmarks.csv"), "--units",
       "m", "--mesh-units", "m", "--snap", (dir / "snapped.csv").string()},
      {"mesh", "transform", specimen("gait2392-right/femur_r.vtp"), "--units", "m", "--fit", (dir / "fit.json").string(),
       "-o", (dir / "femur.vtp").string()},
      {"simulate", "attitude", "--trials", "10", "--csv", (dir / "attitude.csv").string()},
  };
  for (const auto& command : commands) {
    const auto run = runTool(command, dir);
    ASSERT_EQ(run.exit_code, 0) << command[0] << " " << command[1] << ": " << run.err;
    EXPECT_EQ(run.out.find("nan"), std::string::npos) << command[0];
  }
  const std::regex bad("(^|[^A-Za-z_])(nan|inf|infinity)([^A-Za-z_]|$)", std::regex::icase);
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir.path())) {
    if (!entry.is_regular_file()) continue;
    const std::string extension = entry.path().extension().string();
    if (extension == ".png" || extension == ".stl") continue;  // binary
    // Embedded images are base64, whose alphabet spells "/INf/" by chance: not text. (A
    // std::regex over megabytes of it overflows the stack, so the runs are cut by hand.)
    // The 3D view's glTF is base64 too; its script is three.js's code, not numbers.
    std::string text = slurp(entry.path());
    for (const std::string marker : {";base64,", "\"glb\":\""}) {
      for (std::size_t at = text.find(marker); at != std::string::npos; at = text.find(marker, at)) {
        const std::size_t begin = at + marker.size();
        const std::size_t end = text.find_first_not_of(
            "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=", begin);
        text.erase(begin, (end == std::string::npos ? text.size() : end) - begin);
        at = begin;
      }
    }
    if (const std::size_t script = text.find("<script>\n"); script != std::string::npos) {
      text.erase(script, text.find("</script>", script) - script);
    }
    ++files;
    std::smatch match;
    EXPECT_FALSE(std::regex_search(text, match, bad)) << entry.path() << " holds '" << match.str() << "'";
  }
  EXPECT_GT(files, 30);
}

}  // namespace
}  // namespace osteoscale
