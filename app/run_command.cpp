#include "commands.h"

#include "osteoscale/pipeline/pipeline.h"
#include "osteoscale/pipeline/study.h"

#include <fmt/format.h>

#include <iostream>
#include <memory>

namespace osteoscale::cli {

namespace {

struct RunCommand {
  std::string study;
  std::string output;
  bool no_render = false;
  bool timings = false;
  int width = 1600;
  int height = 900;
  std::vector<std::string> argv;

  void run() const {
    RunOptions options;
    if (!output.empty()) options.output = output;
    options.render = !no_render;
    options.image_size = {width, height};
    options.command = argv;
    const RunResult result = runStudy(readStudy(study), options);
    std::cout << result.summary;
    std::cout << fmt::format("wrote {} (report.html, report.md, summary.txt, fits/, crossval/, atlas/, images/, exports/{})\n",
                             result.output.lexically_normal().string(), result.wrote_model ? ", model/" : "");
    if (timings) {
      double total = 0.0;
      for (const auto& [stage, seconds] : result.timings) {
        std::cout << fmt::format("  {:<9} {:8.3f} s\n", stage, seconds);
        total += seconds;
        if (stage != "render") continue;
        for (const auto& [part, part_seconds] : result.render_timings) {
          std::cout << fmt::format("    {:<30} {:8.3f} s\n", part, part_seconds);
        }
      }
      std::cout << fmt::format("  {:<9} {:8.3f} s\n", "total", total);
    }
  }
};

}  // namespace

Action addRunCommand(CLI::App& app) {
  auto command = std::make_shared<RunCommand>();
  CLI::App* sub = app.add_subcommand("run", "Run a study: fits, cross-validation, the scaled atlas, images and a report");
  sub->add_option("STUDY", command->study, "Study file (.toml or .json)")->required()->check(CLI::ExistingFile);
  sub->add_option("-o,--output", command->output, "Output folder (default: the study's own)");
  sub->add_flag("--no-render", command->no_render, "Skip the summary images");
  sub->add_flag("--timings", command->timings, "Print the wall time of each stage");
  sub->add_option("--width", command->width, "Image width in pixels")->check(CLI::Range(16, 8192));
  sub->add_option("--height", command->height, "Image height in pixels")->check(CLI::Range(16, 8192));
  return [sub, command]() {
    if (!sub->parsed()) return;
    command->argv = {"osteoscale", "run", command->study};
    if (!command->output.empty()) command->argv.insert(command->argv.end(), {"--output", command->output});
    if (command->no_render) command->argv.push_back("--no-render");
    command->run();
  };
}

}  // namespace osteoscale::cli
