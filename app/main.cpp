// osteoscale: the command-line tool. It only parses arguments and calls the library;
// every library error becomes one line `error: ...` on stderr and a non-zero exit.

#include "commands.h"

#include "osteoscale/core/version.h"
#include "osteoscale/core/error.h"
#include "osteoscale/core/text_fields.h"

#include <CLI/CLI.hpp>

#include <exception>
#include <filesystem>
#include <new>
#include <string>
#include <string_view>
#include <iostream>
#include <vector>

namespace {

/// @p text with control characters escaped (\\xNN), so that no input can send escape
/// sequences to the user's terminal.
std::string printable(std::string_view text) { return osteoscale::text::printable(text, text.size()); }

}  // namespace

void osteoscale::cli::printWarnings(const std::vector<Warning>& warnings) {
  for (const Warning& warning : warnings) std::cerr << "warning: " << printable(warning.message) << "\n";
}

int main(int argc, char** argv) {
  CLI::App app{"osteoscale: osteometric scaling by least-squares similarity fits (Challis 1995)"};
  app.set_version_flag("--version", "osteoscale " + osteoscale::version());
  app.require_subcommand(1);
  app.failure_message([](const CLI::App*, const CLI::Error& e) { return std::string("error: ") + e.what() + "\n"; });

  const std::vector<osteoscale::cli::Action> actions{osteoscale::cli::addFitCommand(app),
                                                     osteoscale::cli::addCrossValidationCommand(app),
                                                     osteoscale::cli::addScaleCommand(app),
                                                     osteoscale::cli::addRunCommand(app),
                                                     osteoscale::cli::addBatchCommand(app),
                                                     osteoscale::cli::addSimulateCommands(app),
                                                     osteoscale::cli::addMeshCommands(app),
                                                     osteoscale::cli::addLandmarksCommands(app),
                                                     osteoscale::cli::addRenderCommands(app),
                                                     osteoscale::cli::addModelCommands(app)};

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // 2: a usage error, as is customary
  }
  try {
    for (const auto& action : actions) action();
  } catch (const osteoscale::Error& e) {
    std::cerr << "error: " << printable(e.what()) << "\n";
    return 1;
  } catch (const std::filesystem::filesystem_error& e) {
    // The environment, not a bug: a read-only or full file system, a name too long.
    std::cerr << "error: " << printable(e.what()) << "\n";
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "error: internal: " << printable(e.what()) << "\n";
    return 3;
  }
  return 0;
}
