#include "commands.h"

#include "osteoscale/atomic_file.h"
#include "osteoscale/landmark_rules.h"
#include "osteoscale/mesh_io.h"
#include "osteoscale/summary_scenes.h"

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
    const LandmarkSet landmarks = readLandmarks(d.output, std::nullopt, d.output_unit);
    const double low = part == "distal" ? 0.0 : (part == "proximal" ? 0.75 : 0.0);
    const double high = part == "proximal" ? 1.0 : (part == "distal" ? 0.25 : 1.0);
    renderScene(landmarkScene(mesh, landmarks, derivationFrame(d, mesh),
                              fmt::format("Landmarks of {} ({})", d.mesh.filename().string(), part), low, high),
                {width, height}, output);
    std::cout << fmt::format("wrote {} ({} x {})\n", output, width, height);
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
  return [landmarks_cmd, landmarks]() {
    if (landmarks_cmd->parsed()) landmarks->run();
  };
}

}  // namespace osteoscale::cli
