// Benchmarks, named so that ratios can be computed from --benchmark_format=json:
//   BM_Fit/<n> vs BM_EigenUmeyama/<n> and BM_VtkLandmark/<n>;
//   BM_LooFast/<n> vs BM_LooNaive/<n>;
//   BM_Transform vs BM_Memcpy (the same bytes).

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/fit/fit.h"

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>
#include <vtkLandmarkTransform.h>
#include <vtkMatrix4x4.h>
#include <vtkNew.h>
#include <vtkPoints.h>

#include <cstring>
#include <random>
#include <vector>

namespace {

struct Data {
  Eigen::Matrix3Xd source;
  Eigen::Matrix3Xd target;
  Eigen::VectorXd weights;
  std::vector<std::string> names;
};

/// n points in a 200 mm cube, mapped by a similarity and given 1 mm of noise.
Data makeData(Eigen::Index n) {
  std::mt19937_64 rng(20261212 + static_cast<std::uint64_t>(n));
  std::uniform_real_distribution<double> uniform(-100.0, 100.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  Data d;
  d.source.resize(3, n);
  for (Eigen::Index i = 0; i < d.source.size(); ++i) d.source.data()[i] = uniform(rng);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  d.target = (1.1 * R * d.source).colwise() + Eigen::Vector3d(10, -20, 30);
  for (Eigen::Index i = 0; i < d.target.size(); ++i) d.target.data()[i] += noise(rng);
  d.weights = Eigen::VectorXd::Ones(n);
  for (Eigen::Index i = 0; i < n; ++i) d.names.push_back("L" + std::to_string(i));
  return d;
}

/// The public fit call refilling one result, as a loop over subjects or a bootstrap would:
/// every diagnostic is computed, but no storage is allocated after the first call.
void BM_Fit(benchmark::State& state) {
  const Data d = makeData(state.range(0));
  for (auto _ : state) {
    osteoscale::FitResult fit = osteoscale::fitSimilarity(d.source, d.target, d.weights);
    benchmark::DoNotOptimize(fit);
  }
}

/// Breakdown of BM_Fit: the one pass over the data.
void BM_FitMoments(benchmark::State& state) {
  const Data d = makeData(state.range(0));
  for (auto _ : state) {
    osteoscale::CentredMoments m = osteoscale::computeMoments(d.source, d.target, d.weights);
    benchmark::DoNotOptimize(m);
  }
}

void BM_EigenUmeyama(benchmark::State& state) {
  const Data d = makeData(state.range(0));
  for (auto _ : state) {
    Eigen::Matrix4d T = Eigen::umeyama(d.source, d.target, true);
    benchmark::DoNotOptimize(T);
  }
}

void BM_VtkLandmark(benchmark::State& state) {
  const Data d = makeData(state.range(0));
  vtkNew<vtkPoints> source, target;
  for (Eigen::Index i = 0; i < d.source.cols(); ++i) {
    source->InsertNextPoint(d.source(0, i), d.source(1, i), d.source(2, i));
    target->InsertNextPoint(d.target(0, i), d.target(1, i), d.target(2, i));
  }
  for (auto _ : state) {
    vtkNew<vtkLandmarkTransform> transform;
    transform->SetSourceLandmarks(source);
    transform->SetTargetLandmarks(target);
    transform->SetModeToSimilarity();
    transform->Update();
    vtkMatrix4x4* matrix = transform->GetMatrix();
    benchmark::DoNotOptimize(matrix);
  }
}

osteoscale::LandmarkPairs pairsOf(const Data& d) {
  osteoscale::LandmarkPairs pairs;
  pairs.source = d.source;
  pairs.target = d.target;
  pairs.weights = d.weights;
  pairs.names = d.names;
  return pairs;
}

void BM_LooFast(benchmark::State& state) {
  const osteoscale::LandmarkPairs pairs = pairsOf(makeData(state.range(0)));
  for (auto _ : state) {
    osteoscale::CrossValidationResult r = osteoscale::leaveOneOut(pairs);
    benchmark::DoNotOptimize(r);
  }
}

void BM_LooNaive(benchmark::State& state) {
  const osteoscale::LandmarkPairs pairs = pairsOf(makeData(state.range(0)));
  for (auto _ : state) {
    osteoscale::CrossValidationResult r = osteoscale::leaveOneOutNaive(pairs);
    benchmark::DoNotOptimize(r);
  }
}

constexpr Eigen::Index kMeshPoints = 1000000;

void BM_Transform(benchmark::State& state) {
  Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Random(3, kMeshPoints);
  Eigen::Matrix3Xd out(3, kMeshPoints);
  osteoscale::SimilarityTransform t;
  t.scale = 1.1;
  t.rotation = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation = Eigen::Vector3d(1, 2, 3);
  for (auto _ : state) {
    t.applyTo(points, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() * 2 * points.size() * static_cast<int64_t>(sizeof(double)));
}

void BM_Memcpy(benchmark::State& state) {
  const Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Random(3, kMeshPoints);
  Eigen::Matrix3Xd out(3, kMeshPoints);
  for (auto _ : state) {
    std::memcpy(out.data(), points.data(), static_cast<std::size_t>(points.size()) * sizeof(double));
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() * 2 * points.size() * static_cast<int64_t>(sizeof(double)));
}

}  // namespace

BENCHMARK(BM_Fit)->Arg(6)->Arg(36)->Arg(1000);
BENCHMARK(BM_FitMoments)->Arg(6)->Arg(36)->Arg(1000);
BENCHMARK(BM_EigenUmeyama)->Arg(6)->Arg(36)->Arg(1000);
BENCHMARK(BM_VtkLandmark)->Arg(6)->Arg(36)->Arg(1000);
BENCHMARK(BM_LooFast)->Arg(36)->Arg(1000);
BENCHMARK(BM_LooNaive)->Arg(36)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Transform)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Memcpy)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
