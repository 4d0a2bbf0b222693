// `osteoscale batch`: a study template over a manifest, resumable, sharded, summarised.

#include "cli_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <Eigen/Core>

#include <chrono>
#include <map>
#include <optional>
#include <sstream>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace osteoscale::testing {
namespace {

namespace fs = std::filesystem;

/// The bundled @p study as a template: its path matching @p pattern becomes
/// @p placeholder, its other paths point into the bundled specimens, and it names no output.
fs::path writeTemplateOf(const ScratchDir& dir, const std::string& study, const std::string& pattern,
                         const std::string& placeholder) {
  std::string text = slurp(specimen("studies/" + study));
  text = std::regex_replace(text, std::regex(pattern), placeholder);
  text = std::regex_replace(text, std::regex("\"\\.\\./"), "\"" + specimen(""));
  text = std::regex_replace(text, std::regex("\noutput = [^\n]*"), "");
  const fs::path path = dir / "template.toml";
  std::ofstream(path) << text;
  return path;
}

/// Study c as a template: its subject tibia's landmarks come from the manifest's
/// `tibia_landmarks` column.
fs::path writeTemplate(const ScratchDir& dir) {
  return writeTemplateOf(dir, "c-known-truth.toml", "\\.\\./known-truth/tibia_r\\.landmarks\\.csv", "{tibia_landmarks}");
}

/// A manifest of @p subjects rows, each with its own copy of the known-truth landmarks.
fs::path writeManifest(const ScratchDir& dir, int subjects, const std::string& broken = "") {
  std::string text = "subject,tibia_landmarks,age\n";
  for (int s = 1; s <= subjects; ++s) {
    const std::string name = "s" + std::to_string(100 + s);
    const fs::path landmarks = dir / (name + ".csv");
    fs::copy_file(specimen("known-truth/tibia_r.landmarks.csv"), landmarks, fs::copy_options::overwrite_existing);
    text += name + "," + (name == broken ? (dir / "no-such-file.csv").string() : landmarks.string()) + "," +
            std::to_string(40 + s) + "\n";
  }
  const fs::path path = dir / "manifest.csv";
  std::ofstream(path) << text;
  return path;
}

int countOf(const std::string& out, const std::string& what) {
  std::smatch m;
  return std::regex_search(out, m, std::regex("(\\d+) " + what)) ? std::stoi(m[1]) : -1;
}

TEST(CliBatch, RunsEverySubjectAndSummarisesTheCohort) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 3);
  const auto run = runTool({"batch", templ.string(), manifest.string(), "--output", (dir / "out").string(), "--no-render",
                            "--jobs", "2"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(countOf(run.out, "done"), 3);
  const std::string csv = slurp(dir / "out" / "cohort.csv");
  // One row per subject and bone, with study c's known scale (1.08) within its noise.
  const nlohmann::json cohort = nlohmann::json::parse(slurp(dir / "out" / "cohort.json"));
  ASSERT_EQ(cohort.at("rows").size(), 6u);
  for (const nlohmann::json& row : cohort.at("rows")) {
    EXPECT_EQ(row.at("status"), "done");
    EXPECT_NEAR(row.at("scale").get<double>(), 1.08, 0.01) << row.dump();
    EXPECT_NEAR(row.at("det_r").get<double>(), 1.0, 1e-9);  // proper: a right leg onto a right leg
  }
  EXPECT_NE(slurp(dir / "out" / "cohort.html").find("<svg"), std::string::npos);
  // Each subject's run.json records its manifest row.
  const nlohmann::json record = nlohmann::json::parse(slurp(dir / "out" / "s102" / "run.json"));
  EXPECT_EQ(record.at("batch").at("row").at("age"), "42");
}

/// A copy of the binary STL @p from with every vertex scaled by @p scale about the origin
/// (the facet normals are unchanged by a uniform scale).
void writeScaledStl(const fs::path& from, const fs::path& to, float scale) {
  std::string bytes = slurp(from);
  std::uint32_t triangles = 0;
  std::memcpy(&triangles, bytes.data() + 80, sizeof triangles);
  ASSERT_EQ(bytes.size(), 84u + 50u * triangles) << from;
  for (std::uint32_t t = 0; t < triangles; ++t) {
    for (int k = 3; k < 12; ++k) {  // the three corners, after the normal
      char* at = bytes.data() + 84 + 50 * static_cast<std::size_t>(t) + 4 * static_cast<std::size_t>(k);
      float value = 0.0F;
      std::memcpy(&value, at, sizeof value);
      value *= scale;
      std::memcpy(at, &value, sizeof value);
    }
  }
  std::ofstream(to, std::ios::binary) << bytes;
}

TEST(CliBatch, ACohortOfMeshesAloneHasItsLandmarksTransferredForEverySubject) {
  // Study f as a template whose subject mesh comes from the manifest: the left VHF tibia,
  // and the same tibia 1.1 times larger. Nobody picked a landmark on either; each
  // subject's landmarks are the right tibia's, transferred by the meshes.
  ScratchDir dir;
  const fs::path templ = writeTemplateOf(dir, "f-vhf-right-to-vhf-left-meshes-only.toml",
                                         "\\.\\./vhf-left/VHF_Left_Bone_Tibia_smooth\\.stl", "{tibia_mesh}");
  const fs::path left = specimen("vhf-left/VHF_Left_Bone_Tibia_smooth.stl");
  writeScaledStl(left, dir / "larger.stl", 1.1F);
  std::ofstream(dir / "manifest.csv") << "subject,tibia_mesh\nas_is," << left.string() << "\nlarger,"
                                      << (dir / "larger.stl").string() << "\n";
  const auto run = runTool({"batch", templ.string(), (dir / "manifest.csv").string(), "--output",
                            (dir / "out").string(), "--no-render", "--jobs", "2"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(countOf(run.out, "done"), 2);
  std::map<std::string, double> scale;
  for (const std::string subject : {"as_is", "larger"}) {
    const nlohmann::json record = nlohmann::json::parse(slurp(dir / "out" / subject / "run.json"));
    EXPECT_EQ(record.at("bones").at("tibia_r").at("subject_landmarks"), "transferred") << subject;
    const nlohmann::json transfer = nlohmann::json::parse(slurp(dir / "out" / subject / "fits" / "tibia_r.transfer.json"));
    EXPECT_TRUE(transfer.at("mirrored").get<bool>()) << subject;
    EXPECT_EQ(transfer.at("landmarks").size(), 8u) << subject;
    EXPECT_TRUE(fs::exists(dir / "out" / subject / "fits" / "tibia_r.subject-landmarks.csv")) << subject;
  }
  const nlohmann::json cohort = nlohmann::json::parse(slurp(dir / "out" / "cohort.json"));
  for (const nlohmann::json& row : cohort.at("rows")) {
    ASSERT_EQ(row.at("status"), "done") << row.dump();
    scale[row.at("subject").get<std::string>()] = row.at("scale").get<double>();
  }
  ASSERT_EQ(scale.size(), 2u);
  // The same bone, larger by 1.1: the refined fits' scales differ by that factor, to the
  // surface refinement's convergence.
  EXPECT_NEAR(scale["larger"] / scale["as_is"], 1.1, 1e-3);
}

// --timings: each stage summed over the subjects run, per run, and as a share of the
// subjects' time; the shares and the rest add up to the whole, and one job's subjects'
// time lies within the batch's wall time.
TEST(CliBatch, TimingsSumEachStageOverTheSubjectsRun) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 3);
  const std::vector<std::string> command = {"batch", templ.string(), manifest.string(), "--output",
                                            (dir / "out").string(), "--no-render", "--timings"};
  const auto first = runTool(command, dir);
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.out.find("timings: 3 subjects (3 run, 0 skipped or failed before their stages), 1 job"),
            std::string::npos)
      << first.out;
  double share_sum = 0.0, stage_sum = 0.0;
  std::map<std::string, std::pair<double, double>> stages;  // total, per run
  const std::regex stage_line("\\n  ([a-z]+) +([0-9.]+) +([0-9.]+) +([0-9.]+)%");
  for (auto it = std::sregex_iterator(first.out.begin(), first.out.end(), stage_line); it != std::sregex_iterator(); ++it) {
    stages[(*it)[1]] = {std::stod((*it)[2]), std::stod((*it)[3])};
    stage_sum += std::stod((*it)[2]);
    share_sum += std::stod((*it)[4]);
  }
  for (const char* stage : {"prepare", "load", "fit", "crossval", "scale", "write", "wait", "report", "record"}) {
    ASSERT_EQ(stages.count(stage), 1u) << stage << "\n" << first.out;
    EXPECT_NEAR(stages[stage].second, stages[stage].first / 3.0, 0.0015) << stage;  // printed to 1 ms
  }
  std::smatch m;
  ASSERT_TRUE(std::regex_search(first.out, m, std::regex("up-to-date checks +([0-9.]+) +([0-9.]+)%")));
  const double rest = std::stod(m[1]);
  share_sum += std::stod(m[2]);
  EXPECT_NEAR(share_sum, 100.0, 0.1 * 7);  // each share printed to 0.1 %
  ASSERT_TRUE(std::regex_search(first.out, m, std::regex("subjects' time \\(all jobs\\) +([0-9.]+)")));
  const double subjects_time = std::stod(m[1]);
  EXPECT_NEAR(stage_sum + rest, subjects_time, 0.001 * 8);
  ASSERT_TRUE(std::regex_search(first.out, m, std::regex("\\n  wall +([0-9.]+) +([0-9.]+) subjects/s")));
  EXPECT_LE(subjects_time, std::stod(m[1]) + 0.001);
  EXPECT_NEAR(std::stod(m[2]), 3.0 / std::stod(m[1]), 0.05 + 0.01 * std::stod(m[2]));
  // A rerun runs no stage: every subject is skipped, and its time is the up-to-date check.
  const auto second = runTool(command, dir);
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.out.find("timings: 3 subjects (0 run, 3 skipped or failed before their stages)"), std::string::npos)
      << second.out;
  EXPECT_EQ(second.out.find("\n  fit "), std::string::npos) << second.out;
}

TEST(CliBatch, APlaceholderNamingNoColumnIsAnErrorBeforeAnythingRuns) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 2);
  std::string text = slurp(templ);
  text = std::regex_replace(text, std::regex("\\{tibia_landmarks\\}"), "{tibia_landmark}");
  std::ofstream(dir / "bad.toml") << text;
  const auto run = runTool({"batch", (dir / "bad.toml").string(), manifest.string(), "--output", (dir / "out").string()}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_NE(run.err.find("bad.toml:"), std::string::npos) << run.err;  // the template's line
  EXPECT_NE(run.err.find("{tibia_landmark}"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("tibia_landmarks"), std::string::npos) << run.err;  // the columns it has
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(CliBatch, AFailingSubjectIsRecordedAndTheOthersGoOn) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 3, "s102");
  const auto run = runTool({"batch", templ.string(), manifest.string(), "--output", (dir / "out").string(), "--no-render"}, dir);
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_EQ(countOf(run.out, "done"), 2);
  EXPECT_NE(run.err.find("failed: s102: "), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("no-such-file.csv"), std::string::npos) << run.err;
  EXPECT_TRUE(fs::exists(dir / "out" / "s102.failed.json"));
  const nlohmann::json cohort = nlohmann::json::parse(slurp(dir / "out" / "cohort.json"));
  int failed = 0;
  for (const nlohmann::json& row : cohort.at("rows")) {
    if (row.at("status") == "failed") {
      ++failed;
      EXPECT_EQ(row.at("subject"), "s102");
      EXPECT_NE(row.at("error").get<std::string>().find("no-such-file.csv"), std::string::npos);
    }
  }
  EXPECT_EQ(failed, 1);
}

TEST(CliBatch, ARerunSkipsUnchangedSubjectsAndRedoesChangedOnes) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 3);
  const std::vector<std::string> args{"batch", templ.string(), manifest.string(), "--output", (dir / "out").string(),
                                      "--no-render"};
  ASSERT_EQ(runTool(args, dir).exit_code, 0);
  const std::string first = slurp(dir / "out" / "s101" / "run.json");
  auto again = runTool(args, dir);
  EXPECT_EQ(countOf(again.out, "skipped"), 3) << again.out;
  EXPECT_EQ(slurp(dir / "out" / "s101" / "run.json"), first);  // untouched
  // One subject's landmarks change: only it is recomputed.
  std::ofstream(dir / "s103.csv", std::ios::app) << "# re-picked\n";
  again = runTool(args, dir);
  EXPECT_EQ(countOf(again.out, "done"), 1) << again.out;
  EXPECT_EQ(countOf(again.out, "skipped"), 2) << again.out;
  std::vector<std::string> forced = args;
  forced.push_back("--force");
  again = runTool(forced, dir);
  EXPECT_EQ(countOf(again.out, "done"), 3) << again.out;
}

TEST(CliBatch, ShardsTogetherGiveTheWholeCohort) {
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 5);
  const auto whole = runTool({"batch", templ.string(), manifest.string(), "--output", (dir / "whole").string(), "--no-render"}, dir);
  ASSERT_EQ(whole.exit_code, 0) << whole.err;
  std::set<std::string> seen;
  for (const char* shard : {"1/2", "2/2"}) {
    const auto run = runTool({"batch", templ.string(), manifest.string(), "--output", (dir / "sharded").string(),
                              "--no-render", "--shard", shard},
                             dir);
    ASSERT_EQ(run.exit_code, 0) << run.err;
    EXPECT_EQ(countOf(run.out, "done"), std::string(shard) == "1/2" ? 3 : 2) << run.out;
  }
  EXPECT_EQ(slurp(dir / "sharded" / "cohort.csv"), slurp(dir / "whole" / "cohort.csv"));
  const auto bad = runTool({"batch", templ.string(), manifest.string(), "--output", (dir / "x").string(), "--shard", "3/2"}, dir);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("--shard '3/2'"), std::string::npos) << bad.err;
}

TEST(CliBatch, ASimulatedKnownTruthCohortIsRecoveredWithinItsNoise) {
  // simulate cohort, then batch: every subject's fitted scale against its true one, within
  // 4 standard errors of the landmark noise (sigma / sqrt(sum |x_i - centroid|^2), from the
  // specimen's landmarks; a bent subject's bend, a fraction of its length, added), and the
  // straight subjects' attachments against their true positions, against their predicted
  // errors.
  ScratchDir dir;
  const auto simulated = runTool({"simulate", "cohort", "--subjects", "8", "--seed", "11", "--noise", "1",
                                  "--specimens", specimen(""), "--output", (dir / "cohort").string()},
                                 dir);
  ASSERT_EQ(simulated.exit_code, 0) << simulated.err;
  const auto run = runTool({"batch", (dir / "cohort" / "template.toml").string(), (dir / "cohort" / "manifest.csv").string(),
                            "--output", (dir / "out").string(), "--no-render", "--jobs", "2"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const nlohmann::json truth = nlohmann::json::parse(slurp(dir / "cohort" / "truth.json"));
  const nlohmann::json cohort = nlohmann::json::parse(slurp(dir / "out" / "cohort.json"));
  std::map<std::string, double> spread2;  // sum |x_i - centroid|^2 of each specimen bone's landmarks, mm^2
  for (const char* bone : {"tibia_r", "femur_r"}) {
    std::vector<Eigen::Vector3d> points;
    std::ifstream in(specimen(std::string("gait2392-right/") + bone + ".landmarks.csv"));
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#' || line.rfind("name,", 0) == 0) continue;
      std::stringstream fields(line);
      std::string name, x, y, z;
      std::getline(fields, name, ',');
      std::getline(fields, x, ',');
      std::getline(fields, y, ',');
      std::getline(fields, z, ',');
      points.emplace_back(1000.0 * std::stod(x), 1000.0 * std::stod(y), 1000.0 * std::stod(z));  // the file is in m
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : points) centroid += p / static_cast<double>(points.size());
    for (const auto& p : points) spread2[bone] += (p - centroid).squaredNorm();
  }
  ASSERT_EQ(cohort.at("rows").size(), 16u);
  int within = 0, attachments = 0;
  std::vector<double> ratios;  // |mapped - true| / predicted error
  for (const nlohmann::json& row : cohort.at("rows")) {
    const std::string subject = row.at("subject"), bone = row.at("bone");
    const nlohmann::json& true_bone = truth.at(subject).at("bones").at(bone);
    const double se = 1.0 / std::sqrt(spread2.at(bone));
    const double bow = true_bone.at("bow").get<double>();
    EXPECT_NEAR(row.at("scale").get<double>(), true_bone.at("scale").get<double>(), 4.0 * se + bow)
        << subject << " " << bone << " (bow " << bow << ")";
    if (bow != 0.0) continue;
    const nlohmann::json scaled = nlohmann::json::parse(slurp(dir / "out" / subject / "atlas" / "scaled.json"));
    for (const nlohmann::json& t : true_bone.at("attachments")) {
      for (const nlohmann::json& p : scaled.at("points")) {
        if (p.at("specimen_muscle") != t.at("muscle") || p.at("role") != t.at("role") || !p.at("mapped").get<bool>()) continue;
        const Eigen::Vector3d mapped(p.at("subject").at(0), p.at("subject").at(1), p.at("subject").at(2));
        const Eigen::Vector3d real(t.at("subject").at(0), t.at("subject").at(1), t.at("subject").at(2));
        ++attachments;
        ratios.push_back((mapped - real).norm() / p.at("predicted_error").get<double>());
        within += ratios.back() <= 2.0;
      }
    }
  }
  ASSERT_GT(attachments, 50);
  RecordProperty("attachments_within_2x_predicted", std::to_string(within) + " of " + std::to_string(attachments));
  EXPECT_GE(within, 0.9 * attachments) << within << " of " << attachments;
  // The bar is the map's error there, which the subjects' meshes measure (docs/math.md):
  // calibrated, neither the landmarks' FLE floor of before (median 0.37 at seed 11) nor
  // optimistic.
  std::nth_element(ratios.begin(), ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2), ratios.end());
  const double median_ratio = ratios[ratios.size() / 2];
  RecordProperty("median_error_over_predicted", std::to_string(median_ratio));
  EXPECT_GT(median_ratio, 0.67);
  EXPECT_LT(median_ratio, 1.5);
}

TEST(CliBatch, TheCohortPageHighlightsASubjectBeyondThreeMads) {
  // Eight simulated subjects, one of whose tibiae, landmarks and mesh alike, is spread to
  // 2.5 times its size about its first landmark: its tibia's scale, far beyond the others',
  // is an outlier, and the fit's own warning of a scale outside [0.5, 2] reaches both the
  // cohort table and the batch output (it used to reach neither). The mesh goes with the
  // landmarks, so that the mapped attachments still lie on the subject's bone, as run checks.
  ScratchDir dir;
  ASSERT_EQ(runTool({"simulate", "cohort", "--subjects", "8", "--seed", "4", "--specimens", specimen(""), "--output",
                     (dir / "cohort").string()},
                    dir)
                .exit_code,
            0);
  const fs::path landmarks = dir / "cohort" / "subjects" / "sim0005" / "tibia_r.landmarks.csv";
  std::istringstream in(slurp(landmarks));
  std::string line, out;
  std::optional<Eigen::Vector3d> first;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("name,", 0) == 0) {
      out += line + "\n";
      continue;
    }
    std::stringstream fields(line);
    std::string name, x, y, z, rest;
    std::getline(fields, name, ',');
    std::getline(fields, x, ',');
    std::getline(fields, y, ',');
    std::getline(fields, z, ',');
    std::getline(fields, rest);
    const Eigen::Vector3d p(std::stod(x), std::stod(y), std::stod(z));
    if (!first) first = p;
    const Eigen::Vector3d q = *first + 2.5 * (p - *first);
    out += name + "," + std::to_string(q.x()) + "," + std::to_string(q.y()) + "," + std::to_string(q.z()) + "," + rest + "\n";
  }
  std::ofstream(landmarks) << out;
  const fs::path mesh = dir / "cohort" / "subjects" / "sim0005" / "tibia_r.stl";
  {
    std::ofstream fit(dir / "double.json");
    fit.precision(17);
    fit << "{\"scale\": 2.5, \"rotation\": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], \"translation\": [" << -1.5 * first->x()
        << ", " << -1.5 * first->y() << ", " << -1.5 * first->z() << "], \"unit\": \"mm\"}";
  }
  ASSERT_EQ(runTool({"mesh", "transform", mesh.string(), "--fit", (dir / "double.json").string(), "-o",
                     (dir / "doubled.stl").string()},
                    dir)
                .exit_code,
            0);
  fs::rename(dir / "doubled.stl", mesh);
  const auto run = runTool({"batch", (dir / "cohort" / "template.toml").string(), (dir / "cohort" / "manifest.csv").string(),
                            "--output", (dir / "out").string(), "--no-render"},
                           dir);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::string html = slurp(dir / "out" / "cohort.html");
  std::smatch row;
  ASSERT_TRUE(std::regex_search(html, row, std::regex("<tr class=\"done\"><td><a href=\"sim0005/report.html\">sim0005</a></td>"
                                                      "<td>tibia_r</td>[^\n]*")));
  // Its scale cell (the fifth) is the highlighted one: subject, bone, status, model, scale.
  std::smatch cells;
  const std::string row_text = row.str();
  ASSERT_TRUE(std::regex_search(row_text, cells, std::regex("^(<tr[^>]*>)(<td[^>]*>.*?</td>){4}(<td[^>]*>)")));
  EXPECT_EQ(cells[3].str(), "<td class=\"outlier\">") << row_text;
  EXPECT_NE(html.find("fill=\"#c0392b\""), std::string::npos);  // red in the strip plot
  // Counted with its severity, and in full on pointing with its code (docs/warnings.md).
  EXPECT_NE(row_text.find("<td class=\"warned high\" title=\"[high] fit.scale_implausible: the scale s = 2.7"),
            std::string::npos)
      << row_text;
  EXPECT_NE(row_text.find(">1 (high)</td>"), std::string::npos) << row_text;
  EXPECT_NE(run.out.find("warning: sim0005: tibia_r: the scale s = 2.7"), std::string::npos) << run.out;
  // Only the fits' own warnings: one line, not every landmark check of every subject.
  EXPECT_EQ(std::count(run.out.begin(), run.out.end(), '\n'), 2) << run.out;
}

TEST(CliBatch, AKilledRunLeavesOnlyWholeSubjectsAndTheRerunFinishesExactlyTheRest) {
  // A real run, with images (about a second a subject), killed with SIGKILL once two
  // subjects are in place.
  ScratchDir dir;
  const fs::path templ = writeTemplate(dir), manifest = writeManifest(dir, 6);
  const fs::path out = dir / "out";
  const std::vector<std::string> args{"batch", templ.string(), manifest.string(), "--output", out.string()};
  std::string command = "exec env -u DISPLAY " + shellQuote(OSTEOSCALE_EXE);
  for (const std::string& arg : args) command += " " + shellQuote(arg);
  command += " >/dev/null 2>&1";
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto complete = [&] {
    int n = 0;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(out, ec)) n += fs::exists(entry.path() / "run.json");
    return n;
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (complete() < 2 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // into the next subject
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the batch finished before it could be killed";
  // Only whole subject folders (each with its run.json) and staging folders remain.
  int whole = 0;
  for (const auto& entry : fs::directory_iterator(out)) {
    const std::string name = entry.path().filename().string();
    if (!entry.is_directory()) continue;
    if (name.front() == '.') {
      EXPECT_NE(name.find(".tmp-"), std::string::npos) << name;  // a staging folder
      continue;
    }
    EXPECT_TRUE(fs::exists(entry.path() / "run.json")) << name << " is a half-written subject";
    ++whole;
  }
  ASSERT_GE(whole, 2);
  ASSERT_LT(whole, 6);
  const auto rerun = runTool(args, dir);
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_EQ(countOf(rerun.out, "skipped"), whole) << rerun.out;
  EXPECT_EQ(countOf(rerun.out, "done"), 6 - whole) << rerun.out;
  for (const auto& entry : fs::directory_iterator(out)) {
    EXPECT_NE(entry.path().filename().string().front(), '.') << "staging left: " << entry.path();
  }
}

}  // namespace
}  // namespace osteoscale::testing
