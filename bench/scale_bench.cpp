// Linear-time goals at sizes a user can meet (issue: hostile input): landmark tables of a
// million rows matched by name and fitted, and a thousand landmarks measured against a
// mesh of four million triangles. One iteration each is seconds, so they run once.

#include "osteoscale/core/statistics.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"
#include "osteoscale/meshio/mesh.h"
#include "osteoscale/meshio/mesh_io.h"
#include "osteoscale/registration/registration.h"

#include "bench_data.h"

#include <benchmark/benchmark.h>
#include <vtkIterativeClosestPointTransform.h>
#include <vtkLandmarkTransform.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkCellArray.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkPolyData.h>
#include <vtkSTLReader.h>

#include <cstdlib>
#include <filesystem>
#include <unistd.h>
#include <fmt/format.h>

#include <cmath>
#include <random>
#include <string>

namespace {

void BM_MatchAndFitMillionRows(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const std::string source = bench::landmarkTable(n, false, 1), target = bench::landmarkTable(n, true, 2);
  for (auto _ : state) {
    const osteoscale::LandmarkSet a = osteoscale::parseLandmarksCsv(source, "source.csv");
    const osteoscale::LandmarkSet b = osteoscale::parseLandmarksCsv(target, "target.csv");
    const osteoscale::FitResult fit = osteoscale::fitSimilarity(osteoscale::matchLandmarks(a, b));
    benchmark::DoNotOptimize(fit.transform.scale);
  }
}

/// A closed UV sphere of radius 40 mm with about 2 rings x segments triangles.
osteoscale::TriangleMesh uvSphere(int rings, int segments) {
  osteoscale::TriangleMesh mesh;
  mesh.origin = "uv sphere";
  mesh.vertices.resize(3, static_cast<Eigen::Index>(rings - 1) * segments + 2);
  Eigen::Index v = 0;
  mesh.vertices.col(v++) = Eigen::Vector3d(0, 0, 40);
  for (int r = 1; r < rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2.0 * M_PI * s / segments;
      mesh.vertices.col(v++) = 40.0 * Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                                     std::cos(theta));
    }
  }
  mesh.vertices.col(v) = Eigen::Vector3d(0, 0, -40);
  const int bottom = static_cast<int>(v);
  std::vector<Eigen::Vector3i> faces;
  const auto at = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) faces.emplace_back(0, at(1, s), at(1, s + 1));
  for (int r = 1; r < rings - 1; ++r) {
    for (int s = 0; s < segments; ++s) {
      faces.emplace_back(at(r, s), at(r + 1, s), at(r + 1, s + 1));
      faces.emplace_back(at(r, s), at(r + 1, s + 1), at(r, s + 1));
    }
  }
  for (int s = 0; s < segments; ++s) faces.emplace_back(bottom, at(rings - 1, s + 1), at(rings - 1, s));
  mesh.faces.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t f = 0; f < faces.size(); ++f) mesh.faces.col(static_cast<Eigen::Index>(f)) = faces[f];
  return mesh;
}

void BM_CheckLandmarksOnLargeMesh(benchmark::State& state) {
  const osteoscale::TriangleMesh mesh = uvSphere(1000, 2000);  // 4.0 million triangles
  osteoscale::LandmarkSet set;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  for (int i = 0; i < state.range(0); ++i) {
    osteoscale::Landmark landmark;
    landmark.name = fmt::format("lm{}", i);
    const auto d = osteoscale::randomDraws<3>(normal, rng);  // one order whatever the compiler
    landmark.position = 42.0 * Eigen::Vector3d(d[0], d[1], d[2]).normalized();
    set.landmarks.push_back(landmark);
  }
  for (auto _ : state) {
    const auto distances = osteoscale::landmarkSurfaceDistances(mesh, set, 2.0);
    benchmark::DoNotOptimize(distances.data());
  }
  state.counters["triangles"] = static_cast<double>(mesh.faceCount());
}

/// A 2-million-triangle binary STL (97 MB, the size of a CT segmentation), written once.
const std::string& largeStl() {
  static const std::string path = [] {
    const std::string file = (std::filesystem::temp_directory_path() /
                              ("osteoscale-bench-" + std::to_string(::getpid()) + ".stl")).string();
    osteoscale::writeMesh(file, uvSphere(708, 1413));  // 1.998 million triangles
    std::atexit([] { std::filesystem::remove(largeStl()); });
    return file;
  }();
  return path;
}

// Reading and welding a large STL: osteoscale's reader (vtkSTLReader without merging, then
// its own exact weld, and the defect counts) against vtkSTLReader's own merging.
void BM_ReadLargeStl(benchmark::State& state) {
  const std::string& file = largeStl();
  for (auto _ : state) {
    const osteoscale::TriangleMesh mesh = osteoscale::readMesh(file);
    benchmark::DoNotOptimize(mesh.vertices.data());
    state.counters["triangles"] = static_cast<double>(mesh.faceCount());
    state.counters["vertices"] = static_cast<double>(mesh.vertexCount());
  }
}

void BM_VtkStlReader(benchmark::State& state) {
  const std::string& file = largeStl();
  for (auto _ : state) {
    vtkNew<vtkSTLReader> reader;
    reader->SetFileName(file.c_str());
    reader->MergingOn();
    reader->Update();
    benchmark::DoNotOptimize(reader->GetOutput());
    state.counters["triangles"] = static_cast<double>(reader->GetOutput()->GetNumberOfCells());
    state.counters["vertices"] = static_cast<double>(reader->GetOutput()->GetNumberOfPoints());
  }
}

// Surface refinement on the Visible Human pair (right tibia onto left, the mirror fixed,
// 29,730 and 29,730 vertices), against VTK's vtkIterativeClosestPointTransform in
// similarity mode from the same start (the landmark fit), for as many iterations as ours
// took and as many source points as ours samples. The counters give both final symmetric
// mean distances, by the same exact measure.
struct VhfPair {
  osteoscale::TriangleMesh right = osteoscale::readMesh(std::string(OSTEOSCALE_SPECIMENS) +
                                                        "/vhf-right/VHF_Right_Bone_Tibia_smooth.stl");
  osteoscale::TriangleMesh left = osteoscale::readMesh(std::string(OSTEOSCALE_SPECIMENS) +
                                                       "/vhf-left/VHF_Left_Bone_Tibia_smooth.stl");
  osteoscale::LandmarkPairs pairs = osteoscale::matchLandmarks(
      osteoscale::readLandmarks(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-right/tibia_r.landmarks.csv"),
      osteoscale::readLandmarks(std::string(OSTEOSCALE_SPECIMENS) + "/vhf-left/tibia_l.landmarks.csv"));
  osteoscale::FitOptions options = [] {
    osteoscale::FitOptions o;
    o.reflection = osteoscale::ReflectionMode::Force;
    o.mirror_plane = osteoscale::MirrorPlane::X;
    return o;
  }();
};

const VhfPair& vhfPair() {
  static const VhfPair pair;
  return pair;
}

int refinementIterations = 0;

void BM_RefineSurface(benchmark::State& state) {
  const VhfPair& p = vhfPair();
  for (auto _ : state) {
    const osteoscale::SurfaceRefinement r = osteoscale::refineBySurface(p.pairs, p.right, p.left, p.options);
    refinementIterations = r.iterations;
    state.counters["iterations"] = r.iterations;
    state.counters["mean_before_mm"] = r.before.mean;
    state.counters["mean_after_mm"] = r.after.mean;
  }
}

// The exact symmetric mean distance alone (every vertex of each mesh to the other
// surface, as the refinement reports before and after), from the landmark-fit start:
// its share of BM_RefineSurface.
void BM_SymmetricSurfaceDistance(benchmark::State& state) {
  const VhfPair& p = vhfPair();
  const osteoscale::TriangleMesh started =
      osteoscale::transformMesh(p.right, osteoscale::fitSimilarity(p.pairs, p.options).transform);
  for (auto _ : state) {
    const osteoscale::SurfaceDistance d = osteoscale::symmetricSurfaceDistance(started, p.left);
    state.counters["mean_mm"] = d.mean;
  }
}

void BM_VtkIcp(benchmark::State& state) {
  const VhfPair& p = vhfPair();
  const osteoscale::FitResult start = osteoscale::fitSimilarity(p.pairs, p.options);
  const osteoscale::TriangleMesh started = osteoscale::transformMesh(p.right, start.transform);
  // The meshes with their triangles: VTK's ICP finds closest points on the target's
  // cells (vtkCellLocator), so a bare point cloud would leave it nothing to match.
  const auto polyData = [](const osteoscale::TriangleMesh& mesh) {
    vtkNew<vtkPoints> points;
    for (Eigen::Index v = 0; v < mesh.vertexCount(); ++v) {
      points->InsertNextPoint(mesh.vertices(0, v), mesh.vertices(1, v), mesh.vertices(2, v));
    }
    vtkNew<vtkCellArray> triangles;
    for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
      const vtkIdType corners[3] = {mesh.faces(0, f), mesh.faces(1, f), mesh.faces(2, f)};
      triangles->InsertNextCell(3, corners);
    }
    auto data = vtkSmartPointer<vtkPolyData>::New();
    data->SetPoints(points);
    data->SetPolys(triangles);
    return data;
  };
  const vtkSmartPointer<vtkPolyData> source = polyData(started), target = polyData(p.left);
  const int iterations = refinementIterations > 0 ? refinementIterations : 80;
  for (auto _ : state) {
    vtkNew<vtkIterativeClosestPointTransform> icp;
    icp->SetSource(source);
    icp->SetTarget(target);
    icp->GetLandmarkTransform()->SetModeToSimilarity();
    icp->SetMaximumNumberOfIterations(iterations);
    icp->SetMaximumNumberOfLandmarks(6000);
    icp->CheckMeanDistanceOff();
    icp->Update();
    benchmark::DoNotOptimize(icp->GetMatrix());
    state.PauseTiming();
    osteoscale::TriangleMesh mapped = started;
    vtkMatrix4x4* m = icp->GetMatrix();
    for (Eigen::Index v = 0; v < mapped.vertexCount(); ++v) {
      double in[4] = {started.vertices(0, v), started.vertices(1, v), started.vertices(2, v), 1.0}, out[4];
      m->MultiplyPoint(in, out);
      mapped.vertices.col(v) = Eigen::Vector3d(out[0], out[1], out[2]);
    }
    state.counters["iterations"] = iterations;
    state.counters["mean_after_mm"] = osteoscale::symmetricSurfaceDistance(mapped, p.left).mean;
    state.ResumeTiming();
  }
}

}  // namespace

BENCHMARK(BM_RefineSurface)->Unit(benchmark::kSecond)->Iterations(5)->UseRealTime();
BENCHMARK(BM_VtkIcp)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_SymmetricSurfaceDistance)->Unit(benchmark::kMillisecond)->Iterations(5)->UseRealTime();
BENCHMARK(BM_ReadLargeStl)->Unit(benchmark::kSecond)->Iterations(3);
BENCHMARK(BM_VtkStlReader)->Unit(benchmark::kSecond)->Iterations(3);
BENCHMARK(BM_MatchAndFitMillionRows)->Arg(1000000)->Unit(benchmark::kSecond)->Iterations(1);
BENCHMARK(BM_CheckLandmarksOnLargeMesh)->Arg(1000)->Unit(benchmark::kSecond)->Iterations(1);
