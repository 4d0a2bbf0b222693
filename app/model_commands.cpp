#include "commands.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/opensim/kinematics.h"
#include "osteoscale/report/opensim_report.h"
#include "osteoscale/report/report.h"

#include <fmt/format.h>

#include <iostream>
#include <memory>

namespace osteoscale::cli {

namespace {

struct ModelLengthsCommand {
  std::string model;
  std::string json;

  void run() const {
    checkOutputsAreNotInputs({json}, {model});
    const OsimModel parsed = readOsimModel(model);
    const std::vector<MusculotendonLength> lengths = defaultPoseLengths(parsed, readMechanics(parsed));
    if (!json.empty()) writeFilesAtomically({{json, formatMusculotendonLengthsJson(lengths, model)}});
    std::cout << formatMusculotendonLengths(lengths, model);
    if (!json.empty()) std::cout << fmt::format("wrote {}\n", json);
  }
};

}  // namespace

Action addModelCommands(CLI::App& app) {
  CLI::App* model = app.add_subcommand("model", "Inspect an OpenSim model");
  model->require_subcommand(1);
  auto lengths = std::make_shared<ModelLengthsCommand>();
  CLI::App* sub = model->add_subcommand("lengths", "Every muscle's musculotendon length in the model's default pose");
  sub->add_option("MODEL", lengths->model, "An OpenSim model (.osim)")->required()->check(CLI::ExistingFile);
  sub->add_option("--json", lengths->json, "Write the lengths as JSON");
  return [sub, lengths]() {
    if (sub->parsed()) lengths->run();
  };
}

}  // namespace osteoscale::cli
