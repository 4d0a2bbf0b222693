#include "commands.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/core/error.h"
#include "osteoscale/opensim/fitted_model.h"
#include "osteoscale/opensim/opensim.h"
#include "osteoscale/opensim/scale_tool.h"
#include "osteoscale/report/opensim_report.h"
#include "osteoscale/report/report.h"
#include "osteoscale/scaling/scaling.h"

#include <fmt/format.h>

#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <set>

namespace osteoscale::cli {

namespace {

/// What was copied beside the model for OpenSim, and what could not be.
void printGeometryCopies(const ModelGeometryCopies& geometry) {
  if (!geometry.files.empty()) {
    std::cout << fmt::format("wrote {} mesh(es) into {}, where OpenSim looks for them\n", geometry.files.size(),
                             geometry.files.front().first.parent_path().string());
  }
  printWarnings(geometry.warnings);
}

struct ScaleCommand {
  std::string atlas;
  std::vector<std::string> fits;  // BODY=FIT.json
  std::string csv;
  std::string json;
  std::string osim;
  std::string units;
  std::string output_units = "mm";
  std::string side_labels;
  bool keep_unmapped = false;
  bool only_fitted = false;
  double attachment_sd = 0.0;
  std::vector<std::string> scale_factors;  // BODY=S or BODY=SX,SY,SZ
  std::string scale_setup;
  std::optional<double> subject_mass;
  std::string inertia = "stretch";
  std::string changes_json;

  /// --fit BODY=FIT.json, each bone once; each file read is added to @p inputs.
  std::map<std::string, BoneMapping> readFitArguments(std::vector<std::filesystem::path>& inputs) const {
    std::map<std::string, BoneMapping> bones;
    for (const std::string& item : fits) {
      const std::size_t equals = item.find('=');
      if (equals == std::string::npos || equals == 0 || equals + 1 == item.size()) {
        throw InvalidArgumentError(fmt::format("--fit '{}': expected BODY=FIT.json", item));
      }
      const std::string body = item.substr(0, equals);
      const std::string file = item.substr(equals + 1);
      if (bones.count(body) != 0) throw InvalidArgumentError(fmt::format("--fit names bone '{}' twice", body));
      bones[body] = readBoneMapping(file);
      inputs.emplace_back(file);
    }
    return bones;
  }

  /// --scale-factors and the setup's ScaleSet, none of them a fitted body.
  std::map<std::string, Eigen::Vector3d> readScaleFactors(const std::set<std::string>& fitted,
                                                          std::vector<std::filesystem::path>& inputs) const {
    if (scale_setup.empty()) return collectScaleFactors(scale_factors, {}, fitted);
    inputs.emplace_back(scale_setup);
    return collectScaleFactors(scale_factors, readScaleSet(scale_setup), fitted);
  }

  /// OpenSim's Scale Tool, body by body, with no fit.
  void runScaleTool(const std::map<std::string, Eigen::Vector3d>& factors,
                    const std::vector<std::filesystem::path>& inputs) const {
    if (!csv.empty() || !json.empty()) {
      throw InvalidArgumentError("--csv and --json write a fitted atlas: give --fit, or only --osim");
    }
    checkOutputsAreNotInputs({osim, changes_json}, inputs);
    ModelScalingOptions options;
    for (const auto& [body, f] : factors) options.bodies[body] = BodyScaling::factors(f);
    options.subject_mass = subject_mass;
    options.inertia = parseInertiaRule(inertia);
    const OsimModel model = readOsimModel(atlas);
    const ScaledMechanics scaled = scaleModelMechanics(model, options);
    std::vector<std::pair<std::filesystem::path, std::string>> outputs{{osim, scaled.text}};
    if (!changes_json.empty()) outputs.emplace_back(changes_json, formatScaledMechanicsJson(scaled));
    const ModelGeometryCopies geometry = geometryBesideOutput(model, atlas, osim);
    writeModelOutputs(outputs, geometry);
    std::cout << formatScaledMechanics(scaled, options);
    std::cout << fmt::format("wrote {}\n", osim);
    if (!changes_json.empty()) std::cout << fmt::format("wrote {}\n", changes_json);
    for (const std::string& note : scaled.notes) std::cout << "  note: " << note << "\n";
    printGeometryCopies(geometry);
    printWarnings(scaled.warnings);
  }

  /// The options that scale a model need one, and --osim.
  void checkModelOptions(bool fitted, bool scaled) const {
    if (!fitted && !scaled) {
      throw InvalidArgumentError("give --fit BODY=FIT.json, or --scale-factors / --scale-setup");
    }
    const bool model_option = subject_mass || !changes_json.empty() || inertia != "stretch";
    if (!isOsimPath(atlas) && (!osim.empty() || scaled || model_option)) {
      throw InvalidArgumentError(fmt::format(
          "--osim, --scale-factors, --scale-setup, --subject-mass, --inertia and --changes-json need an OpenSim model "
          "as the atlas, not '{}'",
          atlas));
    }
    if (osim.empty() && (scaled || model_option)) {
      throw InvalidArgumentError("--scale-factors, --scale-setup, --subject-mass, --inertia and --changes-json scale "
                                 "the model: give --osim OUT.osim");
    }
  }

  void run() const {
    std::vector<std::filesystem::path> inputs{atlas};
    const std::map<std::string, BoneMapping> bones = readFitArguments(inputs);
    std::set<std::string> fitted;
    for (const auto& [body, mapping] : bones) fitted.insert(body);
    const std::map<std::string, Eigen::Vector3d> factors = readScaleFactors(fitted, inputs);
    checkModelOptions(!bones.empty(), !factors.empty());
    if (bones.empty()) return runScaleTool(factors, inputs);
    runFits(bones, factors, inputs);
  }

  /// The atlas through the fits, and the model when --osim is given.
  void runFits(const std::map<std::string, BoneMapping>& bones, const std::map<std::string, Eigen::Vector3d>& factors,
               const std::vector<std::filesystem::path>& inputs) const {
    checkOutputsAreNotInputs({csv, json, osim, changes_json}, inputs);
    ScalingOptions options;
    options.keep_unmapped = keep_unmapped;
    options.only_fitted = only_fitted;
    options.attachment_sd = attachment_sd;
    if (!side_labels.empty()) options.side_labels = SideLabels::parse(side_labels);
    std::optional<OsimModel> model;
    if (isOsimPath(atlas)) model = readOsimModel(atlas);
    const AtlasTable table = model ? atlasFromModel(*model) : readAtlasCsv(atlas, optionalUnit(units));
    if (model && !units.empty() && optionalUnit(units) != LengthUnit::Metre) {
      throw InvalidArgumentError(fmt::format("--units {}: OpenSim models are in metres", units));
    }
    const ScaledAtlas scaled = scaleAtlas(table, bones, options);
    const LengthUnit unit = parseLengthUnit(output_units);
    std::vector<std::pair<std::filesystem::path, std::string>> outputs;  // all or nothing
    if (!csv.empty()) outputs.emplace_back(csv, formatScaledAtlasCsv(scaled, unit));
    if (!json.empty()) outputs.emplace_back(json, formatScaledAtlasJson(scaled));
    std::optional<ScaledModel> scaled_model;
    ModelGeometryCopies geometry;
    if (!osim.empty()) {
      ScaledModelOptions model_options;
      model_options.side_labels = options.side_labels;
      model_options.subject_mass = subject_mass;
      model_options.inertia = parseInertiaRule(inertia);
      model_options.scale_factors = factors;
      scaled_model = scaleModel(*model, bones, model_options);
      outputs.emplace_back(osim, scaled_model->text);
      if (!changes_json.empty()) outputs.emplace_back(changes_json, formatScaledModelJson(*scaled_model));
      geometry = geometryBesideOutput(*model, atlas, osim);
    }
    writeModelOutputs(outputs, geometry);
    std::cout << formatScalingSummary(scaled, bones, atlas);
    if (!csv.empty()) std::cout << fmt::format("wrote {} (in {})\n", csv, unitName(unit));
    if (!json.empty()) std::cout << fmt::format("wrote {} (in mm)\n", json);
    if (scaled_model) {
      std::cout << fmt::format("wrote {}: each fitted body in the frame its fit gives it on the subject\n", osim);
      std::cout << formatScaledModel(*scaled_model);
      if (!changes_json.empty()) std::cout << fmt::format("wrote {}\n", changes_json);
      for (const std::string& note : scaled_model->notes) std::cout << "  note: " << note << "\n";
      printGeometryCopies(geometry);
    }
    for (const std::string& note : scaled.notes) std::cout << "  note: " << note << "\n";
    std::vector<Warning> warnings = scaled.warnings;
    if (scaled_model) appendWarnings(warnings, scaled_model->warnings);
    printWarnings(warnings);
  }
};

}  // namespace

Action addScaleCommand(CLI::App& app) {
  auto command = std::make_shared<ScaleCommand>();
  CLI::App* sub = app.add_subcommand("scale", "Map a muscle attachment atlas onto a subject, each point with its bone's fit");
  sub->add_option("ATLAS", command->atlas,
                  "Atlas: an OpenSim model (.osim), or a CSV of muscle,body,origin_x,origin_y,origin_z,insertion_x,"
                  "insertion_y,insertion_z,insertion_body")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--fit", command->fits, "BODY=FIT.json, a fit written by `osteoscale fit --json`, once per bone");
  sub->add_option("--scale-factors", command->scale_factors,
                  "BODY=S or BODY=SX,SY,SZ: scale the OpenSim model's body as OpenSim's Scale Tool does (repeatable)");
  sub->add_option("--scale-setup", command->scale_setup,
                  "An OpenSim Scale Tool setup file: its ScaleSet's factors (--scale-factors overrides them)")
      ->check(CLI::ExistingFile);
  sub->add_option("--subject-mass", command->subject_mass,
                  "kg: the scaled model's mass, distributed as the generic model's (else masses follow volume)");
  sub->add_option("--inertia", command->inertia,
                  "How a scaled body's inertia is found: stretch (its mass distribution stretched with it, the "
                  "default) or scale-tool (OpenSim's Scale Tool: a cylinder under unequal factors)")
      ->check(CLI::IsMember({"stretch", "scale-tool"}));
  sub->add_option("--changes-json", command->changes_json,
                  "With --osim: write every body's frame or factors, the joint checks, and every muscle's lengths and parameters before and after, as JSON");
  sub->add_option("--csv", command->csv, "Write the scaled atlas as CSV (same columns, plus 'mapping')");
  sub->add_option("--json", command->json, "Write every mapped point with its predicted error as JSON");
  sub->add_option("--osim", command->osim,
                  "Write the scaled OpenSim model (the atlas must be one)");
  sub->add_option("--units", command->units, "Unit of the atlas when it does not say: mm, cm or m");
  sub->add_option("--output-units", command->output_units, "Unit of the CSV output (default mm)");
  sub->add_flag("--keep-unmapped", command->keep_unmapped,
                "Copy the points on bones without a fit through, in their atlas frame, instead of leaving them out");
  sub->add_flag("--only-fitted", command->only_fitted, "Leave out the muscles with no point on a fitted bone");
  sub->add_option("--attachment-sd", command->attachment_sd,
                  "RMS anatomical spread of attachments between people, mm: added in quadrature to the map's error, "
                  "and reported beside it (default 0; docs/math.md)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--side-labels", command->side_labels,
                  "Name tokens swapped on a mirror, as a:b pairs (default r:l,right:left)");
  return [sub, command]() {
    if (sub->parsed()) command->run();
  };
}

}  // namespace osteoscale::cli
