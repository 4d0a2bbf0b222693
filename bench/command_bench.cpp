// Whole commands as a user runs them, each a process of its own, timed from outside with
// its own peak memory (its maximum resident set as /usr/bin/time reports it: wait4's
// ru_maxrss of a child forked from this process would count this process's memory too):
//   BM_FitCommandMillionRows: `osteoscale fit` on two tables of 10^6 named rows, the fit
//     JSON written (goal: under 5 s here);
//   BM_RefineCtResolution / BM_Open3dIcpCtResolution: `osteoscale fit --refine surface`
//     on the Visible Human tibia pair subdivided to CT resolution (2.26 and 2.32 million
//     triangles), with its exact distances before and after, against Open3D's
//     point-to-plane ICP (bench/open3d_icp.py) from the same landmark-fit start, for as
//     many iterations (goal: 6 s and 1 GB). Open3D's time is its ICP alone; the whole
//     process, reading included, is a counter. Open3D comes from Debian's python3-open3d
//     (scripts/install-bench-deps.sh); without it that case is skipped and says so.

#include "bench_data.h"

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>
#include <vtkAdaptiveSubdivisionFilter.h>
#include <vtkMassProperties.h>
#include <vtkNew.h>
#include <vtkSTLReader.h>
#include <vtkSTLWriter.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#ifdef OSTEOSCALE_EXE  // the tool is built (OSTEOSCALE_BUILD_APP)

namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const fs::path path = [] {
    const fs::path p = fs::temp_directory_path() / ("osteoscale-command-bench-" + std::to_string(::getpid()));
    fs::create_directories(p);
    std::atexit([] { fs::remove_all(scratch()); });
    return p;
  }();
  return path;
}

struct ProcessRun {
  double seconds = 0.0;
  double peak_mb = 0.0;
  int status = -1;
};

/// Runs @p argv with stdout to @p stdout_file (or /dev/null), waits, and reports its wall
/// time and its own peak resident memory. The command runs under /usr/bin/time (Debian's
/// `time`), which forks it from its own small process: a child forked from this one starts
/// with this process's resident set, the benchmark's data included, in its ru_maxrss.
ProcessRun runProcess(const std::vector<std::string>& argv, const fs::path& stdout_file = "/dev/null") {
  const fs::path peak_file = scratch() / "peak_kb.txt";
  std::vector<std::string> timed{"/usr/bin/time", "-f", "%M", "-o", peak_file.string()};
  timed.insert(timed.end(), argv.begin(), argv.end());
  const auto start = std::chrono::steady_clock::now();
  const pid_t child = ::fork();
  if (child == 0) {
    if (std::freopen(stdout_file.c_str(), "w", stdout) == nullptr) std::_Exit(126);
    std::vector<char*> args;
    for (const std::string& a : timed) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    ::execv(args[0], args.data());
    std::_Exit(127);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  ProcessRun run;
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  // The last line is the peak in kB (a failed command's status line comes before it).
  std::ifstream peak(peak_file);
  std::string line, last;
  while (std::getline(peak, line)) {
    if (!line.empty()) last = line;
  }
  run.peak_mb = last.empty() ? -1.0 : std::stod(last) / 1024.0;
  return run;
}

/// The run's peak memory and exit; its time is the iteration's unless @p seconds is given.
void report(benchmark::State& state, const ProcessRun& run, double seconds = -1.0) {
  state.SetIterationTime(seconds >= 0.0 ? seconds : run.seconds);
  state.counters["peak_MB"] = run.peak_mb;
  if (run.status != 0) state.SkipWithError(("the command exited with " + std::to_string(run.status)).c_str());
}

void BM_FitCommandMillionRows(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const fs::path source = scratch() / "million_source.csv", target = scratch() / "million_target.csv";
  if (!fs::exists(target)) {
    std::ofstream(source) << bench::landmarkTable(n, false, 1);
    std::ofstream(target) << bench::landmarkTable(n, true, 2, 0.5);
  }
  for (auto _ : state) {
    report(state, runProcess({OSTEOSCALE_EXE, "fit", source.string(), target.string(), "--json",
                              (scratch() / "million_fit.json").string()}));
  }
  state.counters["rows"] = static_cast<double>(n);
}

/// The Visible Human tibia @p stl subdivided until every triangle is under 2.0 times the
/// area a mesh of @p triangles triangles would have (flat: the surface is unchanged, only
/// finer), written once as a binary STL.
fs::path subdivided(const std::string& stl, const std::string& name, double triangles) {
  const fs::path out = scratch() / name;
  if (fs::exists(out)) return out;
  vtkNew<vtkSTLReader> reader;
  reader->SetFileName(stl.c_str());
  reader->Update();
  vtkNew<vtkMassProperties> mass;
  mass->SetInputData(reader->GetOutput());
  mass->Update();
  vtkNew<vtkAdaptiveSubdivisionFilter> subdivide;
  subdivide->SetInputData(reader->GetOutput());
  subdivide->SetMaximumEdgeLength(1e9);
  subdivide->SetMaximumTriangleArea(2.0 * mass->GetSurfaceArea() / triangles);
  subdivide->SetMaximumNumberOfPasses(100);
  vtkNew<vtkSTLWriter> writer;
  writer->SetInputConnection(subdivide->GetOutputPort());
  writer->SetFileTypeToBinary();
  writer->SetFileName(out.c_str());
  writer->Write();
  return out;
}

/// CT resolution: 2.26 and 2.32 million triangles for the two tibiae.
fs::path ctResolution(const std::string& stl, const std::string& name) { return subdivided(stl, name, 1.9e6); }

/// The triangles of a binary STL, from its size.
double stlTriangles(const fs::path& stl) { return static_cast<double>(fs::file_size(stl) - 84) / 50.0; }

struct CtPair {
  fs::path right, left, start_json;
  std::string right_landmarks = std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/tibia_r.landmarks.csv";
  std::string left_landmarks = std::string(OSTEOSCALE_SPECIMENS) + "/vhf-left/tibia_l.landmarks.csv";
  int iterations = 25;
};

const CtPair& ctPair() {
  static const CtPair pair = [] {
    CtPair p;
    p.right = ctResolution(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl", "right_ct.stl");
    p.left = ctResolution(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-left/VHF_Left_Bone_Tibia_smooth.stl", "left_ct.stl");
    // The landmark fit: the start both refinements take.
    p.start_json = scratch() / "ct_start.json";
    runProcess({OSTEOSCALE_EXE, "fit", p.right_landmarks, p.left_landmarks, "--reflection", "force", "--json",
                p.start_json.string()});
    return p;
  }();
  return pair;
}

void BM_RefineCtResolution(benchmark::State& state) {
  const CtPair& p = ctPair();
  const fs::path json = scratch() / "ct_refined.json";
  for (auto _ : state) {
    report(state, runProcess({OSTEOSCALE_EXE, "fit", p.right_landmarks, p.left_landmarks, "--reflection", "force",
                              "--source-mesh", p.right.string(), "--target-mesh", p.left.string(), "--refine",
                              "surface", "--json", json.string()}));
  }
  std::ifstream in(json);
  const nlohmann::json fit = nlohmann::json::parse(in, nullptr, false);
  if (!fit.is_discarded() && fit.contains("surface")) {
    state.counters["mean_before_mm"] = fit["surface"]["before"]["mean"].get<double>();
    state.counters["mean_after_mm"] = fit["surface"]["after"]["mean"].get<double>();
    state.counters["iterations"] = fit["surface"]["iterations"].get<double>();
  }
}

void BM_Open3dIcpCtResolution(benchmark::State& state) {
  if (runProcess({OSTEOSCALE_PYTHON, "-c", "import open3d"}).status != 0) {
    state.SkipWithError("Open3D is not installed: bash scripts/install-bench-deps.sh");
    for (auto _ : state) {
    }
    return;
  }
  const CtPair& p = ctPair();
  const fs::path out = scratch() / "open3d.txt";
  for (auto _ : state) {
    const ProcessRun run = runProcess({OSTEOSCALE_PYTHON, OSTEOSCALE_BENCH_DIR "/open3d_icp.py", p.right.string(),
                                       p.left.string(), p.start_json.string(), std::to_string(p.iterations)},
                                      out);
    std::ifstream in(out);
    std::string key;
    double value = 0.0;
    while (in >> key >> value) state.counters[key] = value;  // the script's own figures
    // The time is its ICP alone, in the peer's favour: its reading and welding of the
    // meshes (slower than the ICP) is the counter whole_process_s.
    state.counters["whole_process_s"] = run.seconds;
    report(state, run, state.counters["icp_s"]);
  }
}

/// `osteoscale landmarks transfer` as a user runs it: the right Visible Human tibia's
/// landmarks onto the left tibia, from the two meshes alone (global alignment, mirror
/// allowed, affine ICP, surface-driven spline, error model), with the CSV and JSON
/// written. Arg 0 takes the meshes as bundled (60k triangles); otherwise both are
/// subdivided to at least that many. Goal (issue 33): under 2 s at 100k triangles;
/// CT resolution within 24 GB.
void BM_TransferCommand(benchmark::State& state) {
  const std::string right_stl = std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl";
  const std::string left_stl = std::string(OSTEOSCALE_SPECIMENS) + "/vhf-left/VHF_Left_Bone_Tibia_smooth.stl";
  const auto wanted = static_cast<double>(state.range(0));
  fs::path atlas = right_stl, subject = left_stl;
  if (wanted >= 1.9e6) {
    atlas = ctPair().right;
    subject = ctPair().left;
  } else if (wanted > 0.0) {
    // 2.0 times the area of a mesh of 1.1 x the triangles wanted: at least that many here.
    atlas = subdivided(right_stl, "right_transfer.stl", 1.1 * wanted);
    subject = subdivided(left_stl, "left_transfer.stl", 1.1 * wanted);
  }
  for (auto _ : state) {
    report(state, runProcess({OSTEOSCALE_EXE, "landmarks", "transfer", subject.string(), "--atlas-mesh", atlas.string(),
                              "--atlas-landmarks", std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/tibia_r.landmarks.csv",
                              "--reflection", "allow", "-o", (scratch() / "transferred.csv").string(), "--json",
                              (scratch() / "transferred.json").string()}));
  }
  state.counters["atlas_triangles"] = stlTriangles(atlas);
  state.counters["subject_triangles"] = stlTriangles(subject);
}

}  // namespace

BENCHMARK(BM_TransferCommand)->Arg(0)->Arg(100000)->Arg(1900000)->Unit(benchmark::kSecond)->Iterations(3)->UseManualTime();
BENCHMARK(BM_FitCommandMillionRows)->Arg(1000000)->Unit(benchmark::kSecond)->Iterations(3)->UseManualTime();
BENCHMARK(BM_RefineCtResolution)->Unit(benchmark::kSecond)->Iterations(3)->UseManualTime();
BENCHMARK(BM_Open3dIcpCtResolution)->Unit(benchmark::kSecond)->Iterations(3)->UseManualTime();

#endif  // OSTEOSCALE_EXE
