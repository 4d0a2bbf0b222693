#include "commands.h"

#include "osteoscale/cohort/batch.h"
#include "fit_options.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/render/render.h"
#include "osteoscale/simulation/simulation.h"

#include <fmt/format.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <unistd.h>

namespace osteoscale::cli {

namespace {

struct SimulateAttitudeCommand {
  std::string markers = "3-36";
  int trials = 100;
  double noise = 0.0015;  // m, as in the paper
  std::uint64_t seed = 1995;
  int threads = 0;
  std::string csv;
  std::string plot;

  void run() const {
    AttitudeSimulationOptions options;
    const auto dash = markers.find('-');
    try {
      options.min_markers = std::stoi(markers.substr(0, dash));
      options.max_markers = dash == std::string::npos ? options.min_markers : std::stoi(markers.substr(dash + 1));
    } catch (const std::exception&) {
      throw InvalidArgumentError(fmt::format("--markers '{}': expected a range such as 3-36", markers));
    }
    options.trials = trials;
    options.noise = noise * 1000.0;  // the simulation works in mm, as the rest of osteoscale
    options.seed = seed;
    options.threads = threads;
    checkOutputsAreNotInputs({csv, plot}, {});
    // A progress bar on a terminal only: scripts and logs get the results alone.
    if (::isatty(STDERR_FILENO) != 0) {
      options.progress = [](int done, int total) {
        const int width = 40;
        const int filled = width * done / total;
        std::fprintf(stderr, "\r[%s%s] %d/%d trials", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                     std::string(static_cast<std::size_t>(width - filled), ' ').c_str(), done, total);
        if (done == total) std::fputc('\n', stderr);
        std::fflush(stderr);
      };
    }
    const std::vector<AttitudeAccuracy> results = simulateAttitude(options);
    std::string table = "markers,ardiff,rms_angle_error_deg,reflection_corrections,trials\n";
    for (const AttitudeAccuracy& a : results) {
      table += fmt::format("{},{:.6g},{:.6g},{},{}\n", a.markers, a.ardiff, a.rms_angle_error_deg,
                           a.reflection_corrections, a.trials);
    }
    std::vector<std::pair<std::filesystem::path, std::string>> outputs;  // all or nothing
    if (!csv.empty()) outputs.emplace_back(csv, table);
    if (!plot.empty()) {
      LineChart chart;
      chart.title = fmt::format("Attitude accuracy vs markers ({} trials, noise {:g} m; cf. Challis 1995 Fig. 2)", trials,
                                noise);
      chart.x_title = "number of markers";
      chart.y_title = "ARDIFF of the helical angles (eq. 33)";
      LineChart::Series series;
      series.name = "ARDIFF";
      for (const AttitudeAccuracy& a : results) {
        series.x.push_back(a.markers);
        series.y.push_back(a.ardiff);
      }
      chart.series.push_back(series);
      outputs.emplace_back(plot, lineChartPng(chart, {1200, 800}));
    }
    writeFilesAtomically(outputs);
    std::cout << fmt::format("{:>7} {:>10} {:>12} {:>12}\n", "markers", "ARDIFF", "RMS err deg", "eq.24 fixes");
    for (const AttitudeAccuracy& a : results) {
      std::cout << fmt::format("{:>7} {:>10.5f} {:>12.4f} {:>12}\n", a.markers, a.ardiff, a.rms_angle_error_deg,
                               a.reflection_corrections);
    }
    if (!csv.empty()) std::cout << "wrote " << csv << "\n";
    if (!plot.empty()) std::cout << "wrote " << plot << "\n";
  }
};

}  // namespace

Action addSimulateCommands(CLI::App& app) {
  CLI::App* group = app.add_subcommand("simulate", "Reproduce the paper's simulations");
  group->require_subcommand(1);
  auto attitude = std::make_shared<SimulateAttitudeCommand>();
  CLI::App* sub = group->add_subcommand(
      "attitude", "Application 1: attitude accuracy of a 0.5 m cube against the number of markers (Fig. 2)");
  sub->add_option("--markers", attitude->markers, "Range of marker counts, within 3-36")->default_str("3-36");
  sub->add_option("--trials", attitude->trials, "Random attitudes per marker count")->check(CLI::PositiveNumber)->default_str("100");
  sub->add_option("--noise", attitude->noise, "Noise standard deviation per coordinate, in metres")
      ->check(finiteNumber(0.0))
      ->default_str("0.0015");
  sub->add_option("--seed", attitude->seed, "Random seed: the same seed gives the same results")->default_str("1995");
  sub->add_option("--threads", attitude->threads, "Worker threads (default: all cores)")->check(CLI::NonNegativeNumber);
  sub->add_option("--csv", attitude->csv, "Write markers,ardiff,rms_angle_error_deg,reflection_corrections,trials");
  sub->add_option("--plot", attitude->plot, "Draw ARDIFF against the number of markers (PNG)");
  auto cohort = std::make_shared<CohortSimulation>();
  CLI::App* cohort_sub = group->add_subcommand(
      "cohort", "A cohort with a known truth for `batch`: gait2392's tibia and femur under random similarities and bends");
  cohort_sub->add_option("--subjects", cohort->subjects, "Subjects")->check(CLI::Range(1, 100000))->default_str("20");
  cohort_sub->add_option("--seed", cohort->seed, "Random seed: the same seed gives the same cohort")->default_str("1");
  cohort_sub->add_option("--noise", cohort->landmark_noise, "Landmark noise per axis, mm")
      ->check(finiteNumber(0.0))
      ->default_str("1");
  cohort_sub->add_option("--bow", cohort->max_bow, "Largest bend of every other subject's bones, as a fraction of length")
      ->check(CLI::Range(0.0, 0.2))
      ->default_str("0.03");
  cohort_sub->add_option("--specimens", cohort->specimens, "The bundled specimens folder")->default_str("specimens");
  cohort_sub->add_option("-o,--output", cohort->output, "Output folder: manifest.csv, template.toml, truth.json, subjects/")
      ->required();
  return [sub, attitude, cohort_sub, cohort]() {
    if (sub->parsed()) attitude->run();
    if (cohort_sub->parsed()) {
      simulateCohort(*cohort);
      std::cout << fmt::format("wrote {}: {} subjects (manifest.csv, template.toml, truth.json, subjects/); run: osteoscale "
                               "batch {}/template.toml {}/manifest.csv --output OUT\n",
                               cohort->output.string(), cohort->subjects, cohort->output.string(), cohort->output.string());
    }
  };
}

}  // namespace osteoscale::cli
