// Leave-one-out cross-validation (Challis 1995, Application 2 and Table 1), in O(n) by
// downdating the moment sums (notes/math.md), and by naive refits for reference.

#include "osteoscale/crossval.h"
#include "osteoscale/error_prediction.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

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

/// Fills the fold's derived numbers from its prediction.
void completeFold(CrossValidationFold& fold) {
  fold.error = fold.predicted - fold.measured;
  fold.distance = fold.error.norm();
  for (int k = 0; k < 3; ++k) {
    fold.relative_difference(k) = fold.measured(k) != 0.0 ? std::abs(fold.error(k) / fold.measured(k))
                                                           : std::numeric_limits<double>::quiet_NaN();
  }
}

/// The quantities summarised over the folds, in the order of fold values below.
constexpr int kQuantities = 8;  // distance, predicted TRE, relative difference x y z, |error| x y z

/// The largest of n >= 1 values, with four partial maxima: one chain of n dependent
/// comparisons costs more than the selection it follows.
double maxOf(const double* values, std::size_t n) {
  double max4[4] = {values[0], values[0], values[0], values[0]};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (int k = 0; k < 4; ++k) max4[k] = values[i + k] > max4[k] ? values[i + k] : max4[k];
  }
  for (; i < n; ++i) max4[0] = values[i] > max4[0] ? values[i] : max4[0];
  return std::max(std::max(max4[0], max4[1]), std::max(max4[2], max4[3]));
}

/// Mean, median, max and RMS of the finite ones of the n values at @p values, which are
/// reordered: one pass moves the finite values to the front and sums them, their squares
/// and their maximum (four partial results each, so that none is one serial chain), then
/// the median is found by selection, O(n).
FoldStatistics statisticsOf(double* values, std::size_t n) {
  const double lowest = -std::numeric_limits<double>::infinity();
  double sum4[4] = {0, 0, 0, 0}, squares4[4] = {0, 0, 0, 0}, max4[4] = {lowest, lowest, lowest, lowest};
  std::size_t finite = 0;
  const auto take = [&](double v, int k) {
    const bool is_finite = std::isfinite(v);
    values[finite] = v;
    finite += is_finite ? 1 : 0;
    const double u = is_finite ? v : 0.0;
    sum4[k] += u;
    squares4[k] += u * u;
    max4[k] = is_finite && v > max4[k] ? v : max4[k];
  };
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (int k = 0; k < 4; ++k) take(values[i + k], k);
  }
  for (; i < n; ++i) take(values[i], 0);
  if (finite == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan, nan};
  }
  const double sum = (sum4[0] + sum4[1]) + (sum4[2] + sum4[3]);
  const double sum_squares = (squares4[0] + squares4[1]) + (squares4[2] + squares4[3]);
  const double max = std::max(std::max(max4[0], max4[1]), std::max(max4[2], max4[3]));
  double* middle = values + finite / 2;
  std::nth_element(values, middle, values + finite);
  double median = *middle;
  // Even count: the other middle value is the largest of the lower half.
  if (finite % 2 == 0) median = 0.5 * (median + maxOf(values, finite / 2));
  FoldStatistics stats;
  stats.mean = sum / static_cast<double>(finite);
  stats.median = median;
  stats.max = max;
  stats.rms = std::sqrt(sum_squares / static_cast<double>(finite));
  return stats;
}

/// Flags outliers and fills the summary.
void summarize(CrossValidationResult& result) {
  CrossValidationSummary& summary = result.summary;
  const std::vector<CrossValidationFold>& folds = result.folds;
  summary.folds = static_cast<Eigen::Index>(folds.size());
  // One pass over the fold records gathers every quantity of the non-degenerate folds, by
  // quantity (NaN for a degenerate fold); then each quantity's finite values are summarised
  // in turn, in place.
  const std::size_t n = folds.size();
  std::vector<double> gathered(kQuantities * n);
  for (std::size_t i = 0; i < n; ++i) {
    const CrossValidationFold& fold = folds[i];
    summary.degenerate_folds += fold.degenerate ? 1 : 0;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double value[kQuantities] = {fold.distance,
                                       fold.predicted_tre,
                                       fold.relative_difference(0),
                                       fold.relative_difference(1),
                                       fold.relative_difference(2),
                                       std::abs(fold.error(0)),
                                       std::abs(fold.error(1)),
                                       std::abs(fold.error(2))};
    for (int q = 0; q < kQuantities; ++q) gathered[q * n + i] = fold.degenerate ? nan : value[q];
  }
  FoldStatistics* statistics[kQuantities] = {&summary.distance,
                                             &summary.predicted_tre,
                                             &summary.relative_difference[0],
                                             &summary.relative_difference[1],
                                             &summary.relative_difference[2],
                                             &summary.absolute_error[0],
                                             &summary.absolute_error[1],
                                             &summary.absolute_error[2]};
  for (int q = 0; q < kQuantities; ++q) *statistics[q] = statisticsOf(gathered.data() + q * n, n);
  const double threshold =
      std::max(result.options.flag_factor * summary.distance.median, result.options.flag_min_distance);
  for (CrossValidationFold& fold : result.folds) {
    fold.flagged = !fold.degenerate && fold.distance > threshold;
    if (fold.flagged) ++summary.flagged_folds;
  }
}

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
                double predicted_tre) {
  fold.predicted = predicted;
  fold.fold_rms = fold_rms;
  fold.mirrored = mirrored;
  fold.predicted_tre = predicted_tre;
  completeFold(fold);
}

}  // namespace

CrossValidationResult leaveOneOut(const LandmarkPairs& pairs, const CrossValidationOptions& options) {
  // One pass over the data, which also checks it.
  const CentredMoments full = requireFolds(pairs);
  const Eigen::Matrix3Xd& x = pairs.source;
  const Eigen::Matrix3Xd& y = pairs.target;
  const Eigen::VectorXd& w = pairs.weights;
  const Eigen::Index n = x.cols();

  // The full set's solution starts each fold's iteration: a fold's moments differ from
  // it by O(1/n), so Newton starts within O(1/n^2) of the fold's root.
  std::optional<MomentSolution> full_solution;
  try {
    CentredMoments centred = full;
    centred.source_mean.setZero();
    centred.target_mean.setZero();
    full_solution = solveFromMoments(centred, options.fit, "all landmarks");
  } catch (const FitError&) {
    // No hint: every fold starts cold (and reports its own degeneracy).
  }
  const MomentSolution* near = full_solution ? &*full_solution : nullptr;

  CrossValidationResult result;
  result.options = options;
  result.folds.reserve(static_cast<std::size_t>(full.count));
  // The folds of a chunk of landmarks at once, each from the full set's moments less the
  // landmark's terms (O(1), notes/math.md), four per AVX2 step where the CPU has them; a
  // fold the batch declines is solved alone, which also names what makes it degenerate.
  // Chunks keep the buffers small: no page faults from large temporaries on every call,
  // and little to initialise.
  constexpr std::size_t kChunk = 16;
  const std::size_t chunk = std::min<std::size_t>(kChunk, static_cast<std::size_t>(full.count));
  std::vector<Eigen::Index> fold_columns(chunk);
  std::vector<HeldOutPrediction> batch(chunk);
  std::size_t pending = 0;
  const auto solveChunk = [&] {
    if (near) {
      predictHeldOut(x, y, w, full, *near, options.fit, fold_columns.data(), pending, batch.data());
    } else {
      for (std::size_t k = 0; k < pending; ++k) batch[k].solved = false;
    }
    for (std::size_t k = 0; k < pending; ++k) {
      const Eigen::Index j = fold_columns[k];
      CrossValidationFold& fold = result.folds.emplace_back();
      fold.name = pairs.names[static_cast<std::size_t>(j)];
      fold.measured = y.col(j);
      const HeldOutPrediction& held_out = batch[k];
      if (held_out.solved) {
        recordFold(fold, held_out.predicted, held_out.rms, held_out.mirrored, held_out.predicted_tre);
        continue;
      }
      runFold(fold, [&] {
        const Eigen::Vector3d xj = x.col(j) - full.source_mean;
        const CentredMoments m = downdatedMoments(full, xj, y.col(j) - full.target_mean, w(j) * w(j));
        const MomentSolution alone = solveFromMoments(m, options.fit, "the remaining landmarks", near);
        const double rms = alone.rms_from_moments;
        recordFold(fold, alone.transform.apply(xj) + full.target_mean, rms, alone.mirrored,
                   predictTreFromFre(m, xj, rms, options.fit.mode));
      });
    }
    pending = 0;
  };
  for (Eigen::Index j = 0; j < n; ++j) {
    if (w(j) == 0.0) continue;  // a missing landmark is neither a fold nor used
    fold_columns[pending++] = j;
    if (pending == chunk) solveChunk();
  }
  solveChunk();
  summarize(result);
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
                 predictTreFromFre(fit.moments, xj, fit.rms, options.fit.mode));
    });
    result.folds.push_back(std::move(fold));
  }
  summarize(result);
  return result;
}

}  // namespace osteoscale
