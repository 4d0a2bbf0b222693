// A cohort without images (issue goal: >= 20 subjects/s on 2 cores): the simulated
// two-bone cohort of `simulate cohort`, run by runBatch() with one and two jobs. The
// counter subjects_per_s is the figure; each iteration recomputes every subject (force).

#include "osteoscale/cohort/batch.h"

#include <benchmark/benchmark.h>

#include <filesystem>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;

const fs::path& simulatedCohort() {
  static const fs::path folder = [] {
    const fs::path f = fs::temp_directory_path() / ("osteoscale-bench-cohort-" + std::to_string(::getpid()));
    osteoscale::CohortSimulation simulation;
    simulation.subjects = 50;
    simulation.seed = 5;
    simulation.specimens = OSTEOSCALE_SPECIMENS;
    simulation.output = f;
    osteoscale::simulateCohort(simulation);
    return f;
  }();
  return folder;
}

void BM_BatchNoRender(benchmark::State& state) {
  const fs::path& cohort = simulatedCohort();
  const osteoscale::StudyTemplate study_template(cohort / "template.toml");
  const osteoscale::Manifest manifest = osteoscale::readManifest(cohort / "manifest.csv");
  osteoscale::BatchOptions options;
  options.output = cohort / "out";
  options.render = false;
  options.force = true;
  options.jobs = static_cast<unsigned>(state.range(0));
  for (auto _ : state) {
    const osteoscale::BatchResult result = osteoscale::runBatch(study_template, manifest, options);
    benchmark::DoNotOptimize(result.subjects.data());
  }
  state.counters["subjects_per_s"] =
      benchmark::Counter(static_cast<double>(manifest.rows.size()) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_BatchNoRender)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->Iterations(2)->UseRealTime();
