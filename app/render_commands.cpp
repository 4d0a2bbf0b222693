#include "commands.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/meshio/landmark_rules.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/pipeline/study.h"
#include "osteoscale/render/summary_scenes.h"

#include <fmt/format.h>

#include <iostream>
#include <memory>

namespace osteoscale::cli {

namespace {

struct RenderLandmarksCommand {
  std::string derivation;
  std::string output;
  int width = 1800;
  int height = 900;
  std::string part = "whole";

  void run() const {
    const LandmarkDerivation d = readLandmarkDerivation(derivation);
    checkOutputsAreNotInputs({output}, {derivation, d.mesh, d.output});
    const TriangleMesh mesh = readMesh(d.mesh, d.mesh_unit);
    printWarnings(mesh.warnings);
    const LandmarkSet landmarks = readLandmarks(d.output, std::nullopt, d.output_unit);
    const double low = part == "distal" ? 0.0 : (part == "proximal" ? 0.75 : 0.0);
    const double high = part == "proximal" ? 1.0 : (part == "distal" ? 0.25 : 1.0);
    renderScene(landmarkScene(mesh, landmarks, derivationFrame(d, mesh),
                              fmt::format("Landmarks of {} ({})", d.mesh.filename().string(), part), low, high),
                {width, height}, output);
    std::cout << fmt::format("wrote {} ({} x {})\n", output, width, height);
  }
};

struct RenderStudyCommand {
  std::string study;
  std::string bone;
  std::string image = "overlay";
  std::string output;
  int width = 1600;
  int height = 900;

  void run() const {
    const SummaryImage kind = image == "attachments" ? SummaryImage::Attachments
                              : image == "crossval"  ? SummaryImage::CrossValidation
                                                     : SummaryImage::Overlay;
    renderStudyImage(readStudy(study), bone, kind, {width, height}, output);
    std::cout << fmt::format("wrote {} ({} of {}, {} x {})\n", output, image, bone, width, height);
  }
};

}  // namespace

Action addRenderCommands(CLI::App& app) {
  CLI::App* group = app.add_subcommand("render", "Draw summary images off-screen (PNG)");
  group->require_subcommand(1);
  auto landmarks = std::make_shared<RenderLandmarksCommand>();
  CLI::App* landmarks_cmd =
      group->add_subcommand("landmarks", "A bone with its derived landmarks, in anterior, lateral and posterior views");
  landmarks_cmd->add_option("DERIVATION", landmarks->derivation, "Derivation file (mesh, frame, landmark output)")
      ->required()
      ->check(CLI::ExistingFile);
  landmarks_cmd->add_option("-o,--output", landmarks->output, "PNG to write")->required();
  landmarks_cmd->add_option("--part", landmarks->part, "whole (default), proximal (top quarter) or distal (bottom quarter)")
      ->check(CLI::IsMember({"whole", "proximal", "distal"}));
  landmarks_cmd->add_option("--width", landmarks->width, "Image width in pixels")->check(CLI::Range(16, 8192));
  landmarks_cmd->add_option("--height", landmarks->height, "Image height in pixels")->check(CLI::Range(16, 8192));
  auto study = std::make_shared<RenderStudyCommand>();
  CLI::App* study_cmd = group->add_subcommand("study", "One summary image of one bone of a study");
  study_cmd->add_option("STUDY", study->study, "Study file (.toml or .json)")->required()->check(CLI::ExistingFile);
  study_cmd->add_option("--bone", study->bone, "The bone (atlas body name)")->required();
  study_cmd->add_option("--image", study->image, "overlay (default), attachments or crossval")
      ->check(CLI::IsMember({"overlay", "attachments", "crossval"}));
  study_cmd->add_option("-o,--output", study->output, "PNG to write")->required();
  study_cmd->add_option("--width", study->width, "Image width in pixels")->check(CLI::Range(16, 8192));
  study_cmd->add_option("--height", study->height, "Image height in pixels")->check(CLI::Range(16, 8192));
  return [landmarks_cmd, landmarks, study_cmd, study]() {
    if (landmarks_cmd->parsed()) landmarks->run();
    if (study_cmd->parsed()) study->run();
  };
}

}  // namespace osteoscale::cli
