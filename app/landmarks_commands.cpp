#include "commands.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/registration/landmark_transfer.h"
#include "osteoscale/report/report.h"
#include "osteoscale/core/error.h"
#include "osteoscale/report/transfer_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <iostream>
#include <memory>
#include <optional>

namespace osteoscale::cli {

namespace {

struct CheckCommand {
  std::string mesh;
  std::string landmarks;
  std::string mesh_units;
  std::string units;
  std::string format;
  std::string snap;
  double threshold = 2.0;
  bool against_transfer = false;
  std::string atlas_mesh;
  std::string atlas_landmarks;
  std::string atlas_mesh_units;
  std::string reflection = "forbid";

  void run() const {
    checkOutputsAreNotInputs({snap}, {mesh, landmarks});
    if (against_transfer) return checkAgainstTransfer();
    const TriangleMesh surface = readMesh(mesh, optionalUnit(mesh_units));
    printWarnings(surface.warnings);
    const LandmarkSet set = readLandmarks(landmarks, optionalFormat(format), optionalUnit(units));
    const SurfaceIndex index(surface);
    const auto distances = landmarkSurfaceDistances(index, set, threshold);
    std::size_t width = 8;
    for (const auto& d : distances) width = std::max(width, d.name.size());
    std::cout << fmt::format("surface distances of {} to {} (mm; warning beyond {:g} mm)\n", landmarks, mesh,
                             threshold);
    for (const auto& d : distances) {
      if (!std::isfinite(d.distance)) {
        std::cout << fmt::format("  {:<{}}  missing (no position)\n", d.name, width);
        continue;
      }
      std::cout << fmt::format("  {:<{}}  {:9.3f}{}\n", d.name, width, d.distance,
                               d.far ? "  far from the surface" : "");
    }
    if (!snap.empty()) {
      const LandmarkSet snapped = snapLandmarks(surface, set);
      writeLandmarks(snap, snapped, std::nullopt, set.file_unit);
      std::cout << fmt::format("wrote {}: each landmark moved onto the surface by the distance above (in {})\n", snap,
                               unitName(set.file_unit));
    }
    std::vector<Eigen::Vector3d> positions;
    for (const Landmark& landmark : set.landmarks) positions.push_back(landmark.position);
    const std::optional<Warning> units =
        farFromMeshWarning(surface, index, positions, "the landmarks of '" + landmarks + "'", set.file_unit);
    if (units) printWarnings({*units});
    for (const auto& d : distances) {
      if (d.far && !units) {
        std::cerr << fmt::format("warning: landmark '{}' is {:.3f} mm from the surface of {} (threshold {:g} mm)\n",
                                 d.name, d.distance, mesh, threshold);
      }
    }
  }

  /// `--against-transfer`: each picked landmark against where the atlas's lands by the
  /// meshes alone, flagged beyond 3x its predicted error and 3x the median (docs/registration.md).
  void checkAgainstTransfer() const {
    if (atlas_mesh.empty() || atlas_landmarks.empty()) {
      throw InvalidArgumentError("--against-transfer needs --atlas-mesh and --atlas-landmarks: the landmarks to transfer");
    }
    const TriangleMesh subject = readMesh(mesh, optionalUnit(mesh_units));
    const TriangleMesh atlas = readMesh(atlas_mesh, optionalUnit(atlas_mesh_units));
    const LandmarkSet set = readLandmarks(landmarks, optionalFormat(format), optionalUnit(units));
    const LandmarkSet atlas_set = readLandmarks(atlas_landmarks);
    const LandmarkTransfer transfer = transferLandmarks(transferRequest(atlas, atlas_set, subject, reflection));
    printWarnings(transfer.warnings);
    const std::vector<PickAgainstTransfer> checks = checkPicksAgainstTransfer(set, transfer);
    if (checks.empty()) throw InvalidArgumentError(fmt::format("no landmark of {} is named as one of {}", landmarks, atlas_landmarks));
    std::cout << fmt::format("{} against the landmarks of {} transferred onto {} (mm):\n", landmarks, atlas_landmarks, mesh);
    for (const PickAgainstTransfer& c : checks) {
      std::cout << fmt::format("  {:<24} {:8.2f}  (predicted error {:.2f}){}\n", c.name, c.distance, c.predicted_error,
                               c.flagged ? "  FLAGGED: likely picked on the wrong feature" : "");
    }
    for (const PickAgainstTransfer& c : checks) {
      if (c.flagged) {
        std::cerr << fmt::format("warning: landmark '{}' of {} lies {:.1f} mm from where the surfaces put it (> {:g} x its "
                                 "predicted error {:.2f} mm and the median): re-pick it\n",
                                 c.name, landmarks, c.distance, kPickFlagFactor, c.predicted_error);
      }
    }
  }
};

struct ConvertCommand {
  std::string input;
  std::string output;
  std::string from;
  std::string to;
  std::string units;
  std::string output_units;

  void run() const {
    checkOutputsAreNotInputs({output}, {input});
    const LandmarkSet set = readLandmarks(input, optionalFormat(from), optionalUnit(units));
    const LengthUnit unit = output_units.empty() ? set.file_unit : parseLengthUnit(output_units);
    const LandmarkFormat format = to.empty() ? landmarkFormatFromPath(output) : parseLandmarkFormat(to);
    writeLandmarks(output, set, format, unit);
    const auto missing = std::count_if(set.landmarks.begin(), set.landmarks.end(),
                                       [](const Landmark& l) { return l.weight == 0.0; });
    std::cout << fmt::format("wrote {} ({}, {} landmarks, {} missing, in {})\n", output, landmarkFormatName(format),
                             set.landmarks.size(), missing, unitName(unit));
  }
};

struct TransformCommand {
  std::string input;
  std::string fit;
  std::string output;
  std::string units;
  std::string output_units;
  double noise = 0.0;
  std::uint64_t seed = 1;

  void run() const {
    checkOutputsAreNotInputs({output}, {input, fit});
    const PointModel model = readPointModel(fit);
    LandmarkSet set = readLandmarks(input, std::nullopt, optionalUnit(units));
    for (Landmark& landmark : set.landmarks) {
      if (landmark.position.allFinite()) landmark.position = model.apply(landmark.position);
    }
    if (noise > 0.0) set = addNoise(set, noise, seed);
    const LengthUnit unit = output_units.empty() ? set.file_unit : parseLengthUnit(output_units);
    writeLandmarks(output, set, std::nullopt, unit);
    std::cout << fmt::format("wrote {} ({} landmarks mapped by {} ({}){}, in {})\n", output, set.landmarks.size(), fit,
                             modelKindName(model.kind),
                             noise > 0.0 ? fmt::format(", Gaussian noise sigma {:g} mm per axis, seed {}", noise, seed)
                                         : std::string(),
                             unitName(unit));
  }
};

struct DeriveCommand {
  std::string derivation;
  std::string output;  // overrides the file's own

  void run() const {
    const LandmarkDerivation d = readLandmarkDerivation(derivation);
    const std::filesystem::path destination = output.empty() ? d.output : std::filesystem::path(output);
    checkOutputsAreNotInputs({destination}, {derivation, d.mesh, d.rules});
    const TriangleMesh mesh = readMesh(d.mesh, d.mesh_unit);
    printWarnings(mesh.warnings);
    const LandmarkSet set = deriveLandmarks(mesh, derivationFrame(d, mesh), readLandmarkRules(d.rules));
    writeLandmarks(destination, set, std::nullopt, d.output_unit);
    std::cout << fmt::format("wrote {} ({} landmarks on {}, in {})\n", destination.string(), set.landmarks.size(),
                             d.mesh.string(), unitName(d.output_unit));
    for (const Landmark& landmark : set.landmarks) {
      std::cout << fmt::format("  {:<24} ({:9.3f}, {:9.3f}, {:9.3f}) mm  {}\n", landmark.name, landmark.position.x(),
                               landmark.position.y(), landmark.position.z(), landmark.extra.at(1).second);
    }
  }
};

struct TransferCommand {
  std::string subject_mesh;
  std::string atlas_mesh;
  std::string atlas_landmarks;
  std::string output;
  std::string json;
  std::string reflection = "forbid";
  std::string model = "tps-surface";
  std::string mesh_units;
  std::string atlas_mesh_units;
  std::string units;
  std::string side_labels;

  void run() const {
    if (output.empty() && json.empty()) throw InvalidArgumentError("give -o OUT (a landmark file) or --json FILE, or both");
    checkOutputsAreNotInputs({output, json}, {subject_mesh, atlas_mesh, atlas_landmarks});
    const TriangleMesh subject = readMesh(subject_mesh, optionalUnit(mesh_units));
    const TriangleMesh atlas = readMesh(atlas_mesh, optionalUnit(atlas_mesh_units));
    printWarnings(subject.warnings);
    printWarnings(atlas.warnings);
    const LandmarkSet landmarks = readLandmarks(atlas_landmarks, std::nullopt, optionalUnit(units));
    const LandmarkTransfer transfer =
        transferLandmarks(transferRequest(atlas, landmarks, subject, reflection, model, side_labels));
    std::vector<std::pair<std::filesystem::path, std::string>> files;
    const LandmarkSet placed = transfer.landmarkSet("transferred from " + atlas_landmarks);
    if (!output.empty()) files.emplace_back(output, formatLandmarks(placed, landmarkFormatFromPath(output)));
    if (!json.empty()) files.emplace_back(json, landmarkTransferJson(transfer));
    writeFilesAtomically(files);  // all or nothing
    const GlobalAlignment& a = transfer.alignment;
    std::cout << fmt::format(
        "transferred {} landmarks of {} onto {} ({}, {}): s = {:.4f}, mean surface distance {:.2f} mm; the runner-up "
        "pose fits {:.1f}x worse ({} poses tried)\n",
        transfer.landmarks.size(), atlas_landmarks, subject_mesh, modelKindName(transfer.model),
        transfer.mirrored ? "mirrored" : "proper", a.transform.scale, a.after.mean, a.decisiveness(), a.candidates);
    for (const TransferredLandmark& t : transfer.landmarks) {
      std::cout << fmt::format("  {:<24} ({:9.3f}, {:9.3f}, {:9.3f}) mm  predicted error {:.2f} mm{}\n", t.name,
                               t.position.x(), t.position.y(), t.position.z(), t.error.value,
                               t.error.extrapolated ? " (extrapolated)" : "");
    }
    for (const std::string& note : transfer.notes) std::cout << "note: " << note << "\n";
    printWarnings(transfer.warnings);
    for (const std::string& path : {output, json}) {
      if (!path.empty()) std::cout << "wrote " << path << "\n";
    }
  }
};

/// `landmarks check`'s arguments into @p check.
CLI::App* addCheckCommand(CLI::App& group, CheckCommand& check, const CLI::Validator& formats) {
  CLI::App* check_cmd = group.add_subcommand("check", "Distance of each landmark to the mesh surface");
  check_cmd->add_option("MESH", check.mesh, "Bone mesh")->required()->check(CLI::ExistingFile);
  check_cmd->add_option("LANDMARKS", check.landmarks, "Landmark file")->required()->check(CLI::ExistingFile);
  check_cmd->add_option("--mesh-units", check.mesh_units, "Unit of the mesh file (default mm)");
  check_cmd->add_option("--units", check.units, "Unit of the landmark file when it does not say (default mm)");
  check_cmd->add_option("--format", check.format, "Landmark file format (default: from the extension)")
      ->check(formats);
  check_cmd->add_option("--max-distance", check.threshold, "Warn about landmarks farther than this (mm)")
      ->check(finiteNumber(0.0))
      ->default_str("2");
  check_cmd->add_option("--snap", check.snap, "Write the landmarks moved onto the surface to this file");
  check_cmd->add_flag("--against-transfer", check.against_transfer,
                      "Compare each landmark with the atlas's transferred onto MESH by the surfaces (a mis-pick finder)");
  check_cmd->add_option("--atlas-mesh", check.atlas_mesh, "With --against-transfer: the atlas's bone mesh")
      ->check(CLI::ExistingFile);
  check_cmd->add_option("--atlas-landmarks", check.atlas_landmarks, "With --against-transfer: the atlas's landmarks")
      ->check(CLI::ExistingFile);
  check_cmd->add_option("--atlas-mesh-units", check.atlas_mesh_units, "Unit of the atlas mesh (default mm)");
  check_cmd->add_option("--reflection", check.reflection, "With --against-transfer: forbid (default), allow or force")
      ->check(CLI::IsMember({"forbid", "allow", "force"}));
  return check_cmd;
}

/// `landmarks transfer`'s arguments into @p transfer.
CLI::App* addTransferCommand(CLI::App& group, TransferCommand& transfer) {
  CLI::App* transfer_cmd = group.add_subcommand(
      "transfer", "Place an atlas's landmarks on a subject's bone from the two meshes alone (no frame, no landmark)");
  transfer_cmd->add_option("SUBJECT_MESH", transfer.subject_mesh, "The subject's bone mesh")
      ->required()
      ->check(CLI::ExistingFile);
  transfer_cmd->add_option("--atlas-mesh", transfer.atlas_mesh, "The atlas's bone mesh")
      ->required()
      ->check(CLI::ExistingFile);
  transfer_cmd->add_option("--atlas-landmarks", transfer.atlas_landmarks, "The atlas's landmarks on that mesh")
      ->required()
      ->check(CLI::ExistingFile);
  transfer_cmd->add_option("-o,--output", transfer.output, "Landmark file to write (.csv, .mrk.json, .fcsv, .pp)");
  transfer_cmd->add_option("--json", transfer.json, "Each landmark with its predicted error, and the pose, as JSON");
  transfer_cmd->add_option("--reflection", transfer.reflection, "forbid (default), allow or force a mirror")
      ->check(CLI::IsMember({"forbid", "allow", "force"}));
  transfer_cmd->add_option("--model", transfer.model, "tps-surface (default) or similarity")
      ->check(CLI::IsMember({"similarity", "tps-surface"}));
  transfer_cmd->add_option("--mesh-units", transfer.mesh_units, "Unit of the subject mesh (default mm)");
  transfer_cmd->add_option("--atlas-mesh-units", transfer.atlas_mesh_units, "Unit of the atlas mesh (default mm)");
  transfer_cmd->add_option("--units", transfer.units, "Unit of the atlas landmarks when the file does not say");
  transfer_cmd->add_option("--side-labels", transfer.side_labels,
                           "Name tokens swapped on a mirror, as a:b pairs (default r:l,right:left)");
  return transfer_cmd;
}

}  // namespace

Action addLandmarksCommands(CLI::App& app) {
  CLI::App* group = app.add_subcommand("landmarks", "Check landmarks against a mesh and convert landmark files");
  group->require_subcommand(1);

  const auto formats = CLI::IsMember({"csv", "mrk.json", "fcsv", "pp"}, CLI::ignore_case);
  auto check = std::make_shared<CheckCommand>();
  CLI::App* check_cmd = addCheckCommand(*group, *check, formats);

  auto convert = std::make_shared<ConvertCommand>();
  CLI::App* convert_cmd = group->add_subcommand("convert", "Convert between .csv, .mrk.json, .fcsv and .pp");
  convert_cmd->add_option("IN", convert->input, "Landmark file to read")->required()->check(CLI::ExistingFile);
  convert_cmd->add_option("OUT", convert->output, "Landmark file to write")->required();
  convert_cmd->add_option("--from", convert->from, "Input format (default: from the extension)")->check(formats);
  convert_cmd->add_option("--to", convert->to, "Output format (default: from the extension)")->check(formats);
  convert_cmd->add_option("--units", convert->units, "Unit of the input when it does not say (default mm)");
  convert_cmd->add_option("--output-units", convert->output_units, "Unit to write (default: the input's)");

  auto transform = std::make_shared<TransformCommand>();
  CLI::App* transform_cmd = group->add_subcommand(
      "transform", "Map landmarks with a fit JSON, optionally adding noise (for known-truth studies)");
  transform_cmd->add_option("IN", transform->input, "Landmark file")->required()->check(CLI::ExistingFile);
  transform_cmd->add_option("--fit", transform->fit, "Fit JSON (scale, rotation, translation)")
      ->required()
      ->check(CLI::ExistingFile);
  transform_cmd->add_option("-o,--output", transform->output, "Landmark file to write")->required();
  transform_cmd->add_option("--units", transform->units, "Unit of the input when it does not say (default mm)");
  transform_cmd->add_option("--output-units", transform->output_units, "Unit to write (default: the input's)");
  transform_cmd->add_option("--noise", transform->noise, "Gaussian noise, standard deviation per axis in mm")
      ->check(finiteNumber(0.0));
  transform_cmd->add_option("--seed", transform->seed, "Seed of the noise");

  auto derive = std::make_shared<DeriveCommand>();
  CLI::App* derive_cmd =
      group->add_subcommand("derive", "Locate landmarks on a mesh by the rules named in a derivation file (TOML)");
  derive_cmd->add_option("DERIVATION", derive->derivation, "Derivation file: mesh, rules, frame, output")
      ->required()
      ->check(CLI::ExistingFile);
  derive_cmd->add_option("-o,--output", derive->output, "Write here instead of the file's own output");

  auto transfer = std::make_shared<TransferCommand>();
  CLI::App* transfer_cmd = addTransferCommand(*group, *transfer);
  return [check_cmd, check, convert_cmd, convert, derive_cmd, derive, transform_cmd, transform, transfer_cmd, transfer] {
    if (transfer_cmd->parsed()) transfer->run();
    if (transform_cmd->parsed()) transform->run();
    if (check_cmd->parsed()) check->run();
    if (convert_cmd->parsed()) convert->run();
    if (derive_cmd->parsed()) derive->run();
  };
}

}  // namespace osteoscale::cli
