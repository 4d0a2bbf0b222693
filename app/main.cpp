// osteoscale: the command-line tool. It only parses arguments and calls the library;
// every library error becomes one line `error: ...` on stderr and a non-zero exit.

#include "commands.h"

#include "osteoscale/error.h"

#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>
#include <vector>

int main(int argc, char** argv) {
  CLI::App app{"osteoscale: osteometric scaling by least-squares similarity fits (Challis 1995)"};
  app.set_version_flag("--version", std::string("osteoscale ") + OSTEOSCALE_VERSION);
  app.require_subcommand(1);
  app.failure_message([](const CLI::App*, const CLI::Error& e) { return std::string("error: ") + e.what() + "\n"; });

  const std::vector<osteoscale::cli::Action> actions{osteoscale::cli::addFitCommand(app),
                                                     osteoscale::cli::addCrossValidationCommand(app),
                                                     osteoscale::cli::addScaleCommand(app),
                                                     osteoscale::cli::addRunCommand(app),
                                                     osteoscale::cli::addSimulateCommands(app),
                                                     osteoscale::cli::addMeshCommands(app),
                                                     osteoscale::cli::addLandmarksCommands(app),
                                                     osteoscale::cli::addRenderCommands(app)};

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // 2: a usage error, as is customary
  }
  try {
    for (const auto& action : actions) action();
  } catch (const osteoscale::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "error: internal: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
