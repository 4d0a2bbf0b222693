#include "commands.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/crossval/crossval.h"
#include "osteoscale/core/error.h"
#include "osteoscale/models/models.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/report/report.h"

#include <iostream>
#include <memory>

namespace osteoscale::cli {

namespace {

struct CrossValidationCommand {
  std::string source;
  std::string target;
  std::string csv;
  std::string json;
  std::string markdown;
  double flag_factor = 0.0;
  double flag_min = 1.0;
  double fle = 0.0;  // 0: measured by leave-one-out
  std::string model = "similarity";
  FitArguments fit;

  void run() const {
    checkOutputsAreNotInputs({csv, json, markdown}, {source, target});
    CrossValidationOptions options;
    options.fit = fit.toOptions();
    options.flag_factor = flag_factor;
    options.flag_min_distance = flag_min;
    if (fle > 0.0) options.fle = fle;
    const LandmarkPairs pairs = loadLandmarkPairs(source, target, fit);
    const ModelKind kind = parseModelKind(model);
    if (kind == ModelKind::TpsSurface) {
      throw InvalidArgumentError("crossval has no meshes for tps-surface: use `fit --model tps-surface --refine surface`, "
                                 "which cross-validates every model it fits");
    }
    const CrossValidationResult result = leaveOneOutModel(pairs, kind, options);
    // Everything is computed first, then written all or nothing.
    std::vector<std::pair<std::filesystem::path, std::string>> outputs;
    if (!csv.empty()) outputs.emplace_back(csv, formatCrossValidationCsv(result));
    if (!json.empty()) outputs.emplace_back(json, formatCrossValidationJson(result));
    if (!markdown.empty()) outputs.emplace_back(markdown, formatCrossValidationMarkdown(result, source + " → " + target));
    writeFilesAtomically(outputs);
    std::cout << formatCrossValidationSummary(result);
    printWarnings(pairs.warnings);  // a unit mix-up, say
  }
};

}  // namespace

Action addCrossValidationCommand(CLI::App& app) {
  auto command = std::make_shared<CrossValidationCommand>();
  CLI::App* sub = app.add_subcommand(
      "crossval", "Leave-one-out cross-validation: predict each landmark from a fit to the others");
  sub->add_option("SOURCE", command->source, "Source (specimen) landmark file")->required()->check(CLI::ExistingFile);
  sub->add_option("TARGET", command->target, "Target (subject) landmark file")->required()->check(CLI::ExistingFile);
  sub->add_option("--fle", command->fle,
                  "RMS landmark picking error, mm, if known; otherwise the folds' own distances measure it")
      ->check(finiteNumber(0.0, false));
  addFitOptions(*sub, command->fit);
  sub->add_option("--flag-factor", command->flag_factor,
                  "Also flag a landmark whose error exceeds this multiple of the median error (the earlier rule; "
                  "0: off). Every landmark beyond its predicted error at 5 % false flags per set is flagged anyway")
      ->check(finiteNumber(0.0))
      ->default_str("0");
  sub->add_option("--flag-min", command->flag_min,
                  "... and exceeds this distance in mm (errors below picking precision are never flagged)")
      ->check(finiteNumber(0.0))
      ->default_str("1");
  sub->add_option("--model", command->model, "The model each fold fits: similarity, affine or tps (docs/models.md)")
      ->check(CLI::IsMember({"similarity", "affine", "tps"}));
  sub->add_option("--csv", command->csv, "Write one row per landmark as CSV");
  sub->add_option("--json", command->json, "Write the folds and summary as JSON");
  sub->add_option("--markdown", command->markdown, "Write a Markdown table laid out like Challis (1995) Table 1");
  return [sub, command]() {
    if (sub->parsed()) command->run();
  };
}

}  // namespace osteoscale::cli
