#pragma once
// The subcommands of the osteoscale tool. Each registers its options on the CLI11 app
// and returns the action to run once parsing succeeded.

#include "osteoscale/core/warning.h"

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace osteoscale::cli {

using Action = std::function<void()>;

/// Prints each warning as one line `warning: ...` on stderr, control characters escaped.
void printWarnings(const std::vector<Warning>& warnings);

/// `osteoscale fit SOURCE TARGET ...`
Action addFitCommand(CLI::App& app);

/// `osteoscale crossval SOURCE TARGET ...`
Action addCrossValidationCommand(CLI::App& app);

/// `osteoscale scale ATLAS --fit BODY=FIT.json ...`
Action addScaleCommand(CLI::App& app);

/// `osteoscale run STUDY ...`
Action addRunCommand(CLI::App& app);

/// `batch`: a study template per manifest row (batch.h).
Action addBatchCommand(CLI::App& app);

/// `osteoscale simulate attitude ...`
Action addSimulateCommands(CLI::App& app);

/// `osteoscale mesh info|transform ...`
Action addMeshCommands(CLI::App& app);

/// `osteoscale model lengths MODEL.osim ...`
Action addModelCommands(CLI::App& app);

/// `osteoscale landmarks check|convert ...`
Action addLandmarksCommands(CLI::App& app);

/// `osteoscale render ...`
Action addRenderCommands(CLI::App& app);

}  // namespace osteoscale::cli
