// Challis (1995), Application 1: attitude accuracy against the number of markers.

#include "osteoscale/simulation/simulation.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/fit/helical.h"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <random>
#include <thread>

namespace osteoscale {

Eigen::Matrix3Xd cubeMarkers(double side) {
  const double h = side / 2.0;
  // Each face: its normal axis and sign, and two in-plane axes.
  struct Face {
    int normal;
    double sign;
    int u, v;
  };
  const Face faces[6] = {{0, 1, 1, 2}, {0, -1, 1, 2}, {1, 1, 2, 0}, {1, -1, 2, 0}, {2, 1, 0, 1}, {2, -1, 0, 1}};
  const double us[2] = {-side / 4.0, side / 4.0};
  const double vs[3] = {-side / 3.0, 0.0, side / 3.0};
  Eigen::Matrix3Xd markers(3, 36);
  for (int i = 0; i < 36; ++i) {
    const Face& face = faces[i % 6];
    const int slot = i / 6;  // 0..5 on that face
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    p(face.normal) = face.sign * h;
    p(face.u) = us[slot % 2];
    p(face.v) = vs[slot / 2];
    markers.col(i) = p;
  }
  return markers;
}

namespace {

/// A random attitude: helical angle components uniform in (-pi, pi), redrawn until the
/// total angle is below pi, so that the criterion angles are those the extraction returns.
Eigen::Vector3d randomHelical(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> component(-M_PI, M_PI);
  while (true) {
    const auto draws = randomDraws<3>(component, rng);
    const Eigen::Vector3d theta_n(draws[0], draws[1], draws[2]);
    if (theta_n.norm() < M_PI) return theta_n;
  }
}

struct TrialResult {
  std::vector<double> relative_difference_sum;  // per marker count, over the 3 angles
  std::vector<int> relative_difference_count;
  std::vector<double> angle_error_squared;      // rad^2
  std::vector<int> corrections;
};

}  // namespace

std::vector<AttitudeAccuracy> simulateAttitude(const AttitudeSimulationOptions& options) {
  if (options.min_markers < 3 || options.max_markers > 36 || options.min_markers > options.max_markers) {
    throw InvalidArgumentError(fmt::format("markers {}-{}: the cube carries 36, and a fit needs 3", options.min_markers,
                                           options.max_markers));
  }
  if (options.trials < 1) throw InvalidArgumentError(fmt::format("trials must be at least 1, not {}", options.trials));
  if (!(options.noise >= 0.0) || !std::isfinite(options.noise)) {
    throw InvalidArgumentError(fmt::format("noise must be finite and >= 0, not {}", options.noise));
  }
  const Eigen::Matrix3Xd cube = cubeMarkers(options.cube_side);
  const int counts = options.max_markers - options.min_markers + 1;
  FitOptions rigid;
  rigid.mode = FitMode::Rigid;
  rigid.reflection = ReflectionMode::Forbid;

  std::vector<TrialResult> results(static_cast<std::size_t>(options.trials));
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  const auto worker = [&]() {
    for (int trial = next++; trial < options.trials; trial = next++) {
      std::seed_seq seeds{static_cast<std::uint32_t>(options.seed), static_cast<std::uint32_t>(options.seed >> 32),
                          static_cast<std::uint32_t>(trial)};
      std::mt19937_64 rng(seeds);
      const Eigen::Vector3d criterion = randomHelical(rng);
      const Eigen::Matrix3d R = rotationFromHelical(criterion);
      std::normal_distribution<double> noise(0.0, options.noise);
      Eigen::Matrix3Xd x = cube, y = R * cube;
      for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] += noise(rng);
      for (Eigen::Index i = 0; i < y.size(); ++i) y.data()[i] += noise(rng);
      TrialResult& r = results[static_cast<std::size_t>(trial)];
      r.relative_difference_sum.assign(static_cast<std::size_t>(counts), 0.0);
      r.relative_difference_count.assign(static_cast<std::size_t>(counts), 0);
      r.angle_error_squared.assign(static_cast<std::size_t>(counts), 0.0);
      r.corrections.assign(static_cast<std::size_t>(counts), 0);
      for (int k = options.min_markers; k <= options.max_markers; ++k) {
        const auto c = static_cast<std::size_t>(k - options.min_markers);
        const FitResult fit = fitSimilarity(x.leftCols(k), y.leftCols(k), Eigen::VectorXd::Ones(k), rigid);
        const Eigen::Vector3d estimated = helicalVector(fit.transform.rotation);
        for (int a = 0; a < 3; ++a) {
          if (criterion(a) == 0.0) continue;
          r.relative_difference_sum[c] += std::abs((criterion(a) - estimated(a)) / criterion(a));  // eq. (33)
          ++r.relative_difference_count[c];
        }
        const double error_angle = helicalVector(fit.transform.rotation * R.transpose()).norm();
        r.angle_error_squared[c] = error_angle * error_angle;
        r.corrections[c] = fit.reflection_corrected ? 1 : 0;
      }
      const int finished = ++done;
      if (options.progress) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        options.progress(finished, options.trials);
      }
    }
  };
  const int threads = options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& thread : pool) thread.join();

  // Sum in trial order, so the totals do not depend on which thread ran which trial.
  std::vector<AttitudeAccuracy> accuracy;
  for (int k = options.min_markers; k <= options.max_markers; ++k) {
    const auto c = static_cast<std::size_t>(k - options.min_markers);
    AttitudeAccuracy a;
    a.markers = k;
    a.trials = options.trials;
    double relative = 0.0, squared = 0.0;
    int relative_count = 0;
    for (const TrialResult& r : results) {
      relative += r.relative_difference_sum[c];
      relative_count += r.relative_difference_count[c];
      squared += r.angle_error_squared[c];
      a.reflection_corrections += r.corrections[c];
    }
    a.ardiff = relative / relative_count;
    a.rms_angle_error_deg = std::sqrt(squared / options.trials) * 180.0 / M_PI;
    accuracy.push_back(a);
  }
  return accuracy;
}

}  // namespace osteoscale
