#include "osteoscale/fit/error_prediction.h"

#include "osteoscale/core/statistics.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

namespace osteoscale {

FiducialConfiguration FiducialConfiguration::fromSourceMoments(const CentredMoments& moments) {
  FiducialConfiguration config;
  config.count = moments.count;
  config.centroid = moments.source_mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(moments.source_scatter);
  config.axes = solver.eigenvectors();
  config.variances = solver.eigenvalues().cwiseMax(0.0);
  return config;
}

double FiducialConfiguration::predictTre(const Eigen::Vector3d& point, double fle) const {
  const Eigen::Vector3d offset = axes.transpose() * (point - centroid);  // in principal coordinates
  double ratio_sum = 0.0;
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3;
    const int j = (k + 2) % 3;
    // Squared distances from axis k: of the target, d_k^2; mean of the fiducials, f_k^2.
    const double d2 = offset(i) * offset(i) + offset(j) * offset(j);
    const double f2 = variances(i) + variances(j);
    ratio_sum += f2 > 0.0 ? d2 / f2 : std::numeric_limits<double>::infinity();
  }
  return std::sqrt(fle * fle / static_cast<double>(count) * (1.0 + ratio_sum / 3.0));
}

namespace {

/// 1 - p / (3N): FRE^2 = factor FLE^2 (estimateFle).
double freFactor(Eigen::Index n, FitMode mode) {
  const double parameters = mode == FitMode::Rigid ? 6.0 : 7.0;
  return 1.0 - parameters / (3.0 * static_cast<double>(n));
}

}  // namespace

/// sum_k d_k^2 / f_k^2 = tr(M^-1) |p|^2 - p^T M^-1 p with M = tr(S) I - S (header).
double axisRatioSum(const CentredMoments& moments, const Eigen::Vector3d& point) {
  const Eigen::Matrix3d& S = moments.source_scatter;
  const double trace = S(0, 0) + S(1, 1) + S(2, 2);
  // M and its cofactors (M^-1 = cofactor / det), on scalars.
  const double m00 = trace - S(0, 0), m11 = trace - S(1, 1), m22 = trace - S(2, 2);
  const double m01 = -S(0, 1), m02 = -S(0, 2), m12 = -S(1, 2);
  const double k00 = m11 * m22 - m12 * m12, k11 = m00 * m22 - m02 * m02, k22 = m00 * m11 - m01 * m01;
  const double k01 = m02 * m12 - m01 * m22, k02 = m01 * m12 - m02 * m11, k12 = m01 * m02 - m00 * m12;
  const double det = m00 * k00 + m01 * k01 + m02 * k02;
  if (!(det > 0.0)) return std::numeric_limits<double>::infinity();
  const double p0 = point(0) - moments.source_mean(0), p1 = point(1) - moments.source_mean(1),
               p2 = point(2) - moments.source_mean(2);
  const double quadratic =
      k00 * p0 * p0 + k11 * p1 * p1 + k22 * p2 * p2 + 2.0 * (k01 * p0 * p1 + k02 * p0 * p2 + k12 * p1 * p2);
  return ((k00 + k11 + k22) * (p0 * p0 + p1 * p1 + p2 * p2) - quadratic) / det;
}

double treFactorPerFre2(Eigen::Index n, FitMode mode) {
  const double factor = freFactor(n, mode);
  if (!(factor > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return 1.0 / (factor * static_cast<double>(n));
}

double predictTre(const CentredMoments& moments, const Eigen::Vector3d& point, double fle) {
  const double ratio_sum = axisRatioSum(moments, point);
  return std::sqrt(fle * fle / static_cast<double>(moments.count) * (1.0 + ratio_sum / 3.0));
}

double predictTreFromFre(const CentredMoments& moments, const Eigen::Vector3d& point, double fre, FitMode mode) {
  return std::sqrt(fre * fre * treFactorPerFre2(moments.count, mode) * (1.0 + axisRatioSum(moments, point) / 3.0));
}

double estimateFle(double fre, Eigen::Index n, FitMode mode) {
  const double factor = freFactor(n, mode);
  if (!(factor > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  return fre / std::sqrt(factor);
}

double treFactor2(const CentredMoments& moments, const Eigen::Vector3d& point) {
  return (1.0 + axisRatioSum(moments, point) / 3.0) / static_cast<double>(moments.count);
}

namespace {

// The median of chi-square(3) over its mean, 3: 2.36597 / 3.
constexpr double kChi3MedianOverMean = 0.788657;

/// Each fold's d^2 / (1 + q^2), the estimate of FLE^2 it gives; non-finite where the fold
/// gives none (a degenerate fold, or a missing entry).
std::vector<double> fleSquaredEstimates(const std::vector<double>& distances, const std::vector<double>& tre_factor2s) {
  std::vector<double> estimates(distances.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t i = 0; i < distances.size() && i < tre_factor2s.size(); ++i) {
    estimates[i] = distances[i] * distances[i] / predictionFactor2(tre_factor2s[i]);
  }
  return estimates;
}

double fleFromMedian(double median) { return std::sqrt(median / kChi3MedianOverMean); }

}  // namespace

double crossValidatedFle(const std::vector<double>& distances, const std::vector<double>& tre_factor2s) {
  std::vector<double> scaled = fleSquaredEstimates(distances, tre_factor2s);
  return fleFromMedian(medianInPlace(scaled));
}

std::vector<double> crossValidatedFleWithoutEach(const std::vector<double>& distances,
                                                 const std::vector<double>& tre_factor2s) {
  const std::vector<double> estimates = fleSquaredEstimates(distances, tre_factor2s);
  std::vector<double> sorted;
  sorted.reserve(estimates.size());
  for (double v : estimates) {
    if (std::isfinite(v)) sorted.push_back(v);
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double all = crossValidatedFle(distances, tre_factor2s);  // a fold that gives no estimate leaves it
  std::vector<double> without(estimates.size(), all);
  const std::size_t n = sorted.size();
  if (n == 0) return without;
  // With one finite estimate s_r left out of the sorted s_0..s_{n-1}, the remaining
  // m = n - 1 have t_k = s_k below r and s_{k+1} from r on, and their median is t_h, or
  // (t_{h-1} + t_h) / 2 for even m, with h = m / 2. So it needs only s_{h-1}, s_h and
  // s_{h+1}, found by one selection; the side of s_h that s_r lies on picks among them (a
  // value equal to s_h may be taken as s_h itself: the remaining multiset is the same).
  const std::size_t m = n - 1;
  const std::size_t h = m / 2;
  const auto at = sorted.begin() + static_cast<std::ptrdiff_t>(h);
  std::nth_element(sorted.begin(), at, sorted.end());
  const double middle = *at;
  const double below = h > 0 ? *std::max_element(sorted.begin(), at) : nan;
  const double above = h + 1 < n ? *std::min_element(at + 1, sorted.end()) : nan;
  for (std::size_t j = 0; j < estimates.size(); ++j) {
    const double v = estimates[j];
    if (!std::isfinite(v)) continue;
    if (m == 0) {
      without[j] = nan;
      continue;
    }
    // t_h and t_{h-1} with s_r removed: r > h, r = h, or r < h.
    const double upper = v > middle ? middle : above;
    const double lower = v < middle ? middle : below;
    // As crossValidatedFle computes it: 0.5 * (t_h + t_{h-1}) for an even count.
    without[j] = fleFromMedian(m % 2 == 0 ? 0.5 * (upper + lower) : upper);
  }
  return without;
}

double looFlagRatio(std::size_t folds) {
  if (folds < 4) return std::numeric_limits<double>::quiet_NaN();
  // (n, the 95th percentile of max_j d_j / e_j among n folds with no misplaced landmark),
  // the larger of a long bone's and a compact configuration, from 4,000 sets (1,000 from
  // n = 100): scripts/loo-flag-thresholds.py, made non-decreasing (8 to 20 measured 2.38,
  // 2.37, 2.36). Interpolated in log n; held above 1,000.
  static constexpr std::array<std::pair<double, double>, 10> kTable{{{4, 1.96},
                                                                     {5, 2.05},
                                                                     {6, 2.29},
                                                                     {8, 2.38},
                                                                     {12, 2.38},
                                                                     {20, 2.38},
                                                                     {36, 2.40},
                                                                     {100, 2.50},
                                                                     {300, 2.64},
                                                                     {1000, 2.76}}};
  return interpolateInLogN(kTable, static_cast<double>(folds));
}

}  // namespace osteoscale
