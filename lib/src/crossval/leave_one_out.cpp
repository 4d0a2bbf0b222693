// Leave-one-out cross-validation (Challis 1995, Application 2 and Table 1), in O(n) by
// downdating the moment sums (docs/math.md, "Leave-one-out"), and by naive refits for
// reference.

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/core/statistics.h"
#include "osteoscale/fit/error_prediction.h"

#include "fit/moment_solver.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace osteoscale {

namespace {

/// The checked moments of all landmarks, which must leave every fold at least 3.
CentredMoments requireFolds(const LandmarkPairs& pairs) {
  CentredMoments moments = computeCheckedMoments(pairs.source, pairs.target, pairs.weights, pairs.names);
  const Eigen::Index n = moments.count;
  if (n < 4) {
    throw TooFewLandmarksError(fmt::format(
        "leave-one-out needs at least 4 landmarks with weight > 0 (each fold fits the others), but there are {}", n));
  }
  return moments;
}

}  // namespace

void completeFold(CrossValidationFold& fold) {
  fold.error = fold.predicted - fold.measured;
  fold.distance = fold.error.norm();
  for (int k = 0; k < 3; ++k) {
    fold.relative_difference(k) = fold.measured(k) != 0.0 ? std::abs(fold.error(k) / fold.measured(k))
                                                           : std::numeric_limits<double>::quiet_NaN();
  }
}

namespace {

/// Mean, median, max and RMS of the finite ones of @p values, to which @p values is cut
/// down and which it reorders (the median by selection, O(n)).
FoldStatistics statisticsOf(std::vector<double>& values) {
  values.erase(std::remove_if(values.begin(), values.end(), [](double v) { return !std::isfinite(v); }), values.end());
  const auto end = values.end();
  const std::size_t n = values.size();
  if (n == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan, nan};
  }
  FoldStatistics stats;
  double sum = 0.0, squares = 0.0;
  for (auto v = values.begin(); v != end; ++v) sum += *v, squares += *v * *v;
  stats.mean = sum / static_cast<double>(n);
  stats.rms = std::sqrt(squares / static_cast<double>(n));
  stats.max = *std::max_element(values.begin(), end);
  stats.median = medianInPlace(values);
  return stats;
}

/// One warning per flagged fold and per degenerate one, in fold order.
std::vector<Warning> foldWarnings(const CrossValidationResult& result) {
  std::vector<Warning> warnings;
  for (const CrossValidationFold& fold : result.folds) {
    if (fold.flagged) {
      warnings.emplace_back(
          WarningCode::CrossvalLandmarkFlagged,
          fmt::format("landmark '{}' is predicted {:.1f} mm from where it was measured, {:.1f} x its predicted error "
                      "of {:.1f} mm (a set with no misplaced landmark has one beyond {:.2f} x in 5 % of cases): "
                      "likely misplaced or mislabelled",
                      fold.name, fold.distance, fold.error_ratio, fold.predicted_error,
                      result.summary.flag_error_ratio));
    }
    if (fold.degenerate) warnings.emplace_back(WarningCode::CrossvalFoldDegenerate, fold.degenerate_reason);
  }
  return warnings;
}

}  // namespace

void summarizeFolds(CrossValidationResult& result) {
  CrossValidationSummary& summary = result.summary;
  const std::vector<CrossValidationFold>& folds = result.folds;
  summary.folds = static_cast<Eigen::Index>(folds.size());
  // Each quantity over the non-degenerate folds (NaN marks a degenerate one), in one buffer.
  std::vector<double> values(folds.size());
  const auto over = [&](auto quantity) {
    values.resize(folds.size());  // statisticsOf() keeps only the finite ones
    for (std::size_t i = 0; i < folds.size(); ++i) {
      values[i] = folds[i].degenerate ? std::numeric_limits<double>::quiet_NaN() : quantity(folds[i]);
    }
    return statisticsOf(values);
  };
  for (const CrossValidationFold& fold : folds) summary.degenerate_folds += fold.degenerate ? 1 : 0;
  summary.distance = over([](const CrossValidationFold& f) { return f.distance; });
  summary.predicted_tre = over([](const CrossValidationFold& f) { return f.predicted_tre; });
  // Each fold's predicted error from the other folds only: its own distance must not
  // predict itself (docs/math.md, "Predicted error").
  std::vector<double> distances, factors;
  for (const CrossValidationFold& f : folds) {
    distances.push_back(f.degenerate ? std::numeric_limits<double>::quiet_NaN() : f.distance);
    factors.push_back(f.tre_factor2);
  }
  const std::optional<double> given = result.options.fle;
  result.fle = given ? *given : crossValidatedFle(distances, factors);
  result.fle_source = given ? "given" : "leave-one-out";
  const std::vector<double> fold_fles =
      given ? std::vector<double>(folds.size(), *given) : crossValidatedFleWithoutEach(distances, factors);
  for (std::size_t j = 0; j < result.folds.size(); ++j) {
    CrossValidationFold& f = result.folds[j];
    f.predicted_error = f.degenerate ? std::numeric_limits<double>::quiet_NaN()
                                     : fold_fles[j] * std::sqrt(predictionFactor2(f.tre_factor2));
  }
  summary.predicted_error = over([](const CrossValidationFold& f) { return f.predicted_error; });
  for (int k = 0; k < 3; ++k) {
    summary.relative_difference[k] = over([k](const CrossValidationFold& f) { return f.relative_difference(k); });
    summary.absolute_error[k] = over([k](const CrossValidationFold& f) { return std::abs(f.error(k)); });
  }
  // Against each fold's own predicted error, at a ratio calibrated to 5 % false flags
  // per set (docs/math.md, "Flagged landmarks"); the median rule only when asked for.
  summary.flag_error_ratio = looFlagRatio(static_cast<std::size_t>(summary.folds - summary.degenerate_folds));
  const double median_threshold = result.options.flag_factor > 0.0
                                      ? result.options.flag_factor * summary.distance.median
                                      : std::numeric_limits<double>::infinity();
  for (CrossValidationFold& fold : result.folds) {
    fold.error_ratio = fold.degenerate ? std::numeric_limits<double>::quiet_NaN() : fold.distance / fold.predicted_error;
    const bool beyond = fold.error_ratio > summary.flag_error_ratio || fold.distance > median_threshold;
    fold.flagged = !fold.degenerate && beyond && fold.distance > result.options.flag_min_distance;
    if (fold.flagged) ++summary.flagged_folds;
  }
  result.warnings = foldWarnings(result);
}

namespace {

/// Runs one fold's solve; a degenerate remaining configuration marks the fold instead of
/// ending the cross-validation.
template <typename Solve>
void runFold(CrossValidationFold& fold, Solve solve) {
  try {
    solve();
  } catch (const FitError& e) {
    fold.degenerate = true;
    // The fold is named here, on failure only, rather than formatted into every solve.
    fold.degenerate_reason = fmt::format("the fold without '{}': {}", fold.name, e.what());
  }
}

/// A fold's record from what its fit predicts for the left-out landmark: its position,
/// the fit's RMS residual, its handedness and the TRE predicted there; then what follows.
void recordFold(CrossValidationFold& fold, const Eigen::Vector3d& predicted, double fold_rms, bool mirrored,
                double predicted_tre, double tre_factor2) {
  fold.predicted = predicted;
  fold.fold_rms = fold_rms;
  fold.mirrored = mirrored;
  fold.predicted_tre = predicted_tre;
  fold.tre_factor2 = tre_factor2;
  completeFold(fold);
}

}  // namespace

CentredMoments downdatedMoments(const CentredMoments& full, const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                                double w2) {
  // About the full centroid the first sums vanish and the second sums are W times the
  // centred moments, so xbar' = -w^2 x / W' and C' = (W/W') C - a y x^T with
  // a = (w^2/W')(1 + w^2/W'); the same for both scatters (docs/math.md, "Leave-one-out").
  CentredMoments m;
  m.count = full.count - 1;
  m.total_weight = full.total_weight - w2;
  const double f = w2 / m.total_weight;
  const double a = f * (1.0 + f);
  const double scale = full.total_weight / m.total_weight;  // W / W'
  m.source_mean = -f * x;
  m.target_mean = -f * y;
  m.cross_dispersion = scale * full.cross_dispersion - a * y * x.transpose();
  m.source_scatter = scale * full.source_scatter - a * x * x.transpose();
  m.target_scatter = scale * full.target_scatter - a * y * y.transpose();
  return m;
}

CrossValidationResult leaveOneOut(const LandmarkPairs& pairs, const CrossValidationOptions& options) {
  // One pass over the data, which also checks it.
  const CentredMoments full = requireFolds(pairs);
  const Eigen::Matrix3Xd& x = pairs.source;
  const Eigen::Matrix3Xd& y = pairs.target;
  const Eigen::VectorXd& w = pairs.weights;

  CrossValidationResult result;
  result.options = options;
  result.folds.reserve(static_cast<std::size_t>(full.count));
  for (Eigen::Index j = 0; j < x.cols(); ++j) {
    if (w(j) == 0.0) continue;  // a missing landmark is neither a fold nor used
    CrossValidationFold& fold = result.folds.emplace_back();
    fold.name = pairs.names[static_cast<std::size_t>(j)];
    fold.measured = y.col(j);
    runFold(fold, [&] {
      // Each fold from the full set's moments less landmark j's terms: O(1).
      const Eigen::Vector3d xj = x.col(j) - full.source_mean;
      const CentredMoments m = downdatedMoments(full, xj, y.col(j) - full.target_mean, w(j) * w(j));
      const detail::MomentSolution alone = detail::solveFromMoments(m, options.fit, "the remaining landmarks");
      const double rms = alone.rms_from_moments;
      recordFold(fold, alone.transform.apply(xj) + full.target_mean, rms, alone.mirrored,
                 predictTreFromFre(m, xj, rms, options.fit.mode), treFactor2(m, xj));
    });
  }
  summarizeFolds(result);
  return result;
}

CrossValidationResult leaveOneOutNaive(const LandmarkPairs& pairs, const CrossValidationOptions& options) {
  requireFolds(pairs);
  const Eigen::Index n = pairs.source.cols();
  CrossValidationResult result;
  result.options = options;
  result.folds.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index j = 0; j < n; ++j) {
    if (pairs.weights(j) == 0.0) continue;
    CrossValidationFold fold;
    fold.name = pairs.names[static_cast<std::size_t>(j)];
    fold.measured = pairs.target.col(j);
    Eigen::VectorXd weights = pairs.weights;
    weights(j) = 0.0;
    runFold(fold, [&] {
      const FitResult fit = fitSimilarity(pairs.source, pairs.target, weights, options.fit, pairs.names);
      const Eigen::Vector3d xj = pairs.source.col(j);
      recordFold(fold, fit.transform.apply(xj), fit.rms, fit.mirrored,
                 predictTreFromFre(fit.moments, xj, fit.rms, options.fit.mode), treFactor2(fit.moments, xj));
    });
    result.folds.push_back(std::move(fold));
  }
  summarizeFolds(result);
  return result;
}

}  // namespace osteoscale
