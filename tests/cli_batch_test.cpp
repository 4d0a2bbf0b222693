// `osteoscale batch`: a study template over a manifest, resumable, sharded, summarised.

#include "cli_support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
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

/// Study c as a template: its subject tibia's landmarks come from the manifest's
/// `tibia_landmarks` column, and its paths point into the bundled specimens.
fs::path writeTemplate(const ScratchDir& dir) {
  std::string text = slurp(specimen("studies/c-known-truth.toml"));
  text = std::regex_replace(text, std::regex("\\.\\./known-truth/tibia_r\\.landmarks\\.csv"), "{tibia_landmarks}");
  text = std::regex_replace(text, std::regex("\"\\.\\./"), "\"" + specimen(""));
  text = std::regex_replace(text, std::regex("\noutput = [^\n]*"), "");
  const fs::path path = dir / "template.toml";
  std::ofstream(path) << text;
  return path;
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
