#include "commands.h"
#include "fit_options.h"

#include "osteoscale/atomic_file.h"
#include "osteoscale/error.h"
#include "osteoscale/landmarks.h"
#include "osteoscale/report.h"

#include <iostream>
#include <memory>

namespace osteoscale::cli {

namespace {

struct FitCommand {
  std::string source;
  std::string target;
  std::string json;
  FitArguments fit;

  void run() const {
    checkOutputsAreNotInputs({json}, {source, target});
    const FitOptions options = fit.toOptions();
    const FitResult result = fitSimilarity(loadLandmarkPairs(source, target, fit), options);
    const FitProvenance provenance{source, target};
    if (!json.empty()) writeFileAtomically(json, formatJson(fitToJson(result, provenance)));
    std::cout << formatFitSummary(result, provenance);
    if (!json.empty()) std::cout << "wrote " << json << "\n";
  }
};

}  // namespace

Action addFitCommand(CLI::App& app) {
  auto command = std::make_shared<FitCommand>();
  CLI::App* sub = app.add_subcommand("fit", "Fit y = s R x + v from SOURCE (specimen) to TARGET (subject) landmarks");
  sub->add_option("SOURCE", command->source, "Source (specimen) landmark file: .csv, .mrk.json, .fcsv or .pp")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("TARGET", command->target, "Target (subject) landmark file")->required()->check(CLI::ExistingFile);
  addFitOptions(*sub, command->fit);
  sub->add_option("--json", command->json, "Write the fit as JSON to this file (atomically)");
  return [sub, command]() {
    if (sub->parsed()) command->run();
  };
}

}  // namespace osteoscale::cli
