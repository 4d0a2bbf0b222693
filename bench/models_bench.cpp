// The thin-plate spline (docs/models.md): its fit with lambda chosen by exact
// leave-one-out, for 8, 36 and 200 landmarks, and its application to a million points
// with 200 centres, on every core. Peers have no regularised 3D spline with an error
// model to run side by side; vtkThinPlateSplineTransform interpolates only, so it is the
// peer of the application (BM_VtkTpsApply, same centres, same points).

#include "osteoscale/core/statistics.h"
#include "osteoscale/models/models.h"

#include <Eigen/Geometry>
#include <benchmark/benchmark.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkThinPlateSplineTransform.h>

#include <random>

namespace {

/// @p n landmarks in a tibia-sized box, under an anisotropic map and a bend, with 0.5 mm
/// of noise.
osteoscale::LandmarkPairs bentPairs(Eigen::Index n) {
  std::mt19937_64 rng(2016 + static_cast<std::uint64_t>(n));
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::normal_distribution<double> noise(0.0, 0.5);
  osteoscale::LandmarkPairs p;
  p.source.resize(3, n);
  p.target.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto d = osteoscale::randomDraws<3>(u, rng), e = osteoscale::randomDraws<3>(noise, rng);
    const Eigen::Vector3d x(80 * d[0], 70 * d[1], 340 * d[2]);
    const double t = x.z() / 170.0;
    p.source.col(i) = x;
    p.target.col(i) = Eigen::Vector3d(1.1 * x.x() + 0.1 * x.z() + 8 * t * t + e[0], 0.94 * x.y() + e[1],
                                      1.04 * x.z() + 4 * t * t * t + e[2]);
    p.names.push_back("p" + std::to_string(i));
  }
  p.weights = Eigen::VectorXd::Ones(n);
  return p;
}

Eigen::Matrix3Xd meshSizedCloud(Eigen::Index n) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  Eigen::Matrix3Xd x(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto d = osteoscale::randomDraws<3>(u, rng);
    x.col(i) = Eigen::Vector3d(80 * d[0], 70 * d[1], 340 * d[2]);
  }
  return x;
}

void BM_TpsFit(benchmark::State& state) {
  const osteoscale::LandmarkPairs pairs = bentPairs(state.range(0));
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        osteoscale::fitThinPlateSplineChoosingLambda(pairs, osteoscale::ReflectionMode::Forbid).coefficients.data());
  }
}

void BM_TpsApply(benchmark::State& state) {
  const osteoscale::PointModel model = osteoscale::fitThinPlateSpline(bentPairs(200), 1.0, osteoscale::ReflectionMode::Forbid);
  const Eigen::Matrix3Xd points = meshSizedCloud(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(model.apply(points).data());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_VtkTpsApply(benchmark::State& state) {
  const osteoscale::LandmarkPairs pairs = bentPairs(200);
  vtkNew<vtkPoints> source, target;
  for (Eigen::Index i = 0; i < pairs.source.cols(); ++i) {
    source->InsertNextPoint(pairs.source.col(i).data());
    target->InsertNextPoint(pairs.target.col(i).data());
  }
  vtkNew<vtkThinPlateSplineTransform> tps;
  tps->SetSourceLandmarks(source);
  tps->SetTargetLandmarks(target);
  tps->SetBasisToR();  // U(r) = r, the 3D kernel osteoscale uses
  tps->Update();
  const Eigen::Matrix3Xd points = meshSizedCloud(state.range(0));
  Eigen::Matrix3Xd out(3, points.cols());
  for (auto _ : state) {
    for (Eigen::Index i = 0; i < points.cols(); ++i) tps->InternalTransformPoint(points.col(i).data(), out.col(i).data());
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

}  // namespace

BENCHMARK(BM_TpsFit)->Arg(8)->Arg(36)->Arg(200)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TpsApply)->Arg(1000000)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
BENCHMARK(BM_VtkTpsApply)->Arg(1000000)->Unit(benchmark::kSecond)->Iterations(3)->UseRealTime();
