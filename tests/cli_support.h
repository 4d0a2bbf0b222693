#pragma once
// Runs the osteoscale binary as a user would and captures its exit code and output.

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <vector>

namespace osteoscale::testing {

struct ToolRun {
  int exit_code = -1;
  bool signalled = false;
  std::string out;
  std::string err;
};

inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

inline std::string shellQuote(const std::string& arg) {
  std::string quoted = "'";
  for (char c : arg) {
    if (c == '\'') quoted += "'\\''";
    else quoted += c;
  }
  return quoted + "'";
}

/// A fresh folder per test, removed afterwards.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("osteoscale-test-" + std::string(info->test_suite_name()) + "-" + info->name() + "-" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// Runs `osteoscale ARGS...` with stdout and stderr captured.
inline ToolRun runTool(const std::vector<std::string>& args, const ScratchDir& scratch) {
  std::string command = shellQuote(OSTEOSCALE_EXE);
  for (const std::string& arg : args) command += " " + shellQuote(arg);
  const auto out = scratch / ".stdout";
  const auto err = scratch / ".stderr";
  // DISPLAY unset: nothing the tool does may need an X server.
  command = "env -u DISPLAY " + command + " >" + shellQuote(out.string()) + " 2>" + shellQuote(err.string()) + " </dev/null";
  const int status = std::system(command.c_str());
  ToolRun run;
  if (WIFEXITED(status)) run.exit_code = WEXITSTATUS(status);
  // The shell reports a child killed by signal N as exit status 128 + N.
  run.signalled = WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) > 128);
  run.out = slurp(out);
  run.err = slurp(err);
  return run;
}

inline std::string dataFile(const std::string& name) { return std::string(OSTEOSCALE_TEST_DATA) + "/" + name; }

/// A file of the bundled specimens.
inline std::string specimen(const std::string& path) { return std::string(OSTEOSCALE_SPECIMENS) + "/" + path; }

}  // namespace osteoscale::testing
