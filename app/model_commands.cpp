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
  std::vector<std::string> pose;
  std::vector<std::string> moment_arms;

  void run() const {
    checkOutputsAreNotInputs({json}, {model});
    const OsimModel parsed = readOsimModel(model);
    const PoseMeasurement measured = measurePose(parsed, readMechanics(parsed), pose, moment_arms);
    if (!json.empty()) writeFilesAtomically({{json, formatMusculotendonLengthsJson(measured, model)}});
    std::cout << formatMusculotendonLengths(measured, model);
    if (!json.empty()) std::cout << fmt::format("wrote {}\n", json);
  }
};

}  // namespace

Action addModelCommands(CLI::App& app) {
  CLI::App* model = app.add_subcommand("model", "Inspect an OpenSim model");
  model->require_subcommand(1);
  auto lengths = std::make_shared<ModelLengthsCommand>();
  CLI::App* sub = model->add_subcommand(
      "lengths", "Every muscle's musculotendon length, and its moment arms, in the default pose or a given one");
  sub->add_option("MODEL", lengths->model, "An OpenSim model (.osim)")->required()->check(CLI::ExistingFile);
  sub->add_option("--pose", lengths->pose,
                  "COORD=VALUE, repeatable: a rotational coordinate in degrees, a translational one in metres, as "
                  "OpenSim's GUI shows them; the others stay at their defaults");
  sub->add_option("--moment-arms", lengths->moment_arms,
                  "COORD, repeatable: each muscle's moment arm about it, -dL/dq as OpenSim's computeMomentArm gives it");
  sub->add_option("--json", lengths->json, "Write the lengths (and moment arms) as JSON");
  return [sub, lengths]() {
    if (sub->parsed()) lengths->run();
  };
}

}  // namespace osteoscale::cli
