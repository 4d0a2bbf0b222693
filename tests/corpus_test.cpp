// The malformed-input corpus (tests/corpus/cases.json): every case must end in exactly
// its one-line error (the whole of stderr; {c}, {gen} and {out} stand for the paths, as
// in its arguments), exactly its stdout (empty unless the case gives one) and a non-zero
// exit, never a signal, without creating the output or touching the inputs.

#include "cli_support.h"

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include <fstream>
#include <sys/stat.h>
#include <map>
#include <random>

namespace osteoscale {
namespace {

using testing::runTool;
using testing::ScratchDir;
using testing::slurp;

const std::string kCorpus = std::string(OSTEOSCALE_TEST_DATA) + "/../corpus";

struct Case {
  std::string name;
  std::vector<std::string> args;
  std::string error;   ///< the whole of stderr after "error: ", but its newline
  std::string stdout_text;  ///< the whole of stdout: "" unless the case says otherwise
  int exit = 1;
};

std::vector<Case> loadCases() {
  std::vector<Case> cases;
  const nlohmann::json root = nlohmann::json::parse(slurp(kCorpus + "/cases.json"));
  for (const auto& c : root.at("cases")) {
    cases.push_back({c.at("name"), c.at("args").get<std::vector<std::string>>(), c.at("error"),
                     c.value("stdout", std::string()), c.at("exit")});
  }
  return cases;
}

std::string replaceAll(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

/// Inputs too large or too odd to commit, made afresh for each case.
void generateInputs(const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder);
  { std::ofstream(folder / "long_line.csv") << std::string(10 * 1024 * 1024, 'a'); }  // 10 MB, one line
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> byte(0, 255);
  ::mkfifo((folder / "fifo").c_str(), 0600);  // an output path that is no regular file
  for (const char* name : {"garbage.csv", "garbage.stl"}) {
    std::ofstream out(folder / name, std::ios::binary);
    for (int i = 0; i < 4096; ++i) out.put(static_cast<char>(byte(rng)));
  }
}

// gtest prints a parameter that fails; a case's name says it all.
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class Corpus : public ::testing::TestWithParam<Case> {};

TEST_P(Corpus, GivesASpecificErrorAndWritesNothing) {
  const Case& c = GetParam();
  ScratchDir dir;
  const std::filesystem::path generated = dir / "gen";
  generateInputs(generated);
  const std::filesystem::path out = dir / "output.out";
  std::vector<std::string> args;
  std::vector<std::filesystem::path> outputs{out};
  std::map<std::string, std::string> inputs;  // path -> content before the run
  const auto expand = [&](const std::string& raw) {
    return replaceAll(replaceAll(replaceAll(raw, "{c}", kCorpus), "{gen}", generated.string()), "{out}", out.string());
  };
  for (const std::string& raw : c.args) {
    std::string arg = expand(raw);
    if (raw.find("{out}") != std::string::npos) outputs.emplace_back(arg);
    args.push_back(arg);
    const std::string path = arg.substr(arg.find('=') == std::string::npos ? 0 : arg.find('=') + 1);
    std::error_code ec;  // an argument may be no valid path at all (a name too long)
    if (std::filesystem::is_regular_file(path, ec)) inputs[path] = slurp(path);
  }
  const auto run = runTool(args, dir);
  EXPECT_FALSE(run.signalled) << "died on a signal";
  EXPECT_EQ(run.exit_code, c.exit) << run.err;
  // The whole message, one line, and nothing on stdout but what the case expects.
  EXPECT_EQ(run.err, "error: " + expand(c.error) + "\n");
  EXPECT_EQ(run.out, expand(c.stdout_text));
  for (const auto& output : outputs) {
    std::error_code ec;
    EXPECT_FALSE(std::filesystem::exists(output, ec)) << "an output was written";
  }
  for (const auto& [path, before] : inputs) EXPECT_EQ(slurp(path), before) << path << " was modified";
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    const std::string name = entry.path().filename().string();
    EXPECT_TRUE(name == "gen" || name == ".stdout" || name == ".stderr") << "left behind: " << name;
  }
}

std::string caseName(const ::testing::TestParamInfo<Case>& info) {
  std::string name = std::to_string(info.index) + "_" + info.param.name;
  for (char& ch : name) {
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(MalformedInputs, Corpus, ::testing::ValuesIn(loadCases()), caseName);

}  // namespace
}  // namespace osteoscale
