#pragma once
/// @file crossval.h
/// Leave-one-out cross-validation of a fit (Allen 1974, as in Challis 1995, Table 1):
/// each landmark is left out in turn, predicted from a fit to the others, and compared
/// with its measured position. All folds cost O(n) together: the sums of the full set
/// are downdated by the left-out landmark's terms, and each fold is a 3 x 3 solve.

#include "osteoscale/core/warning.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace osteoscale {

struct CrossValidationOptions {
  FitOptions fit;             ///< the same options for every fold; Allow decides afresh per fold
  /// A fold is flagged when its distance exceeds looFlagRatio(n) x its predicted error
  /// (error_prediction.h; docs/math.md, "Flagged landmarks"). With flag_factor > 0, also
  /// when it exceeds flag_factor x the median distance: the earlier rule,
  /// which ignores each fold's leverage and whose false flags grow with n. 0: off.
  double flag_factor = 0.0;
  /// ... and in either case this many mm: errors below landmark-picking precision are
  /// never called misplaced, however small the predicted error.
  double flag_min_distance = 1.0;
  /// The user's RMS discrepancy per point, mm (`--fle`), when known; otherwise it is
  /// measured from the folds themselves (crossValidatedFle()).
  std::optional<double> fle;
};

/// One fold: landmark @c name left out and predicted.
struct CrossValidationFold {
  std::string name;
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();   ///< y_j, mm
  Eigen::Vector3d predicted = Eigen::Vector3d::Zero();  ///< y^_j = s R x_j + v from the other landmarks
  Eigen::Vector3d error = Eigen::Vector3d::Zero();      ///< y^_j - y_j
  /// |(y - y^)/y| per axis, as in Table 1; NaN where y is 0. Depends on the origin.
  Eigen::Vector3d relative_difference = Eigen::Vector3d::Zero();
  double distance = 0.0;       ///< |y^_j - y_j|, mm; does not depend on the origin
  double predicted_tre = 0.0;  ///< TRE predicted at x_j from the remaining configuration, mm (FWM, FLE from the fold's residual)
  double tre_factor2 = 0.0;    ///< (TRE / FLE)^2 at x_j for the remaining configuration
  /// The distance this fold should show, RMS, mm: FLE sqrt(1 + tre_factor2), with the FLE
  /// from the other folds' distances (or the user's): what leave-one-out confirms
  /// (docs/math.md, "Predicted error").
  double predicted_error = 0.0;
  /// distance / predicted_error: about 1 for a landmark placed as well as the others, and
  /// beyond CrossValidationSummary::flag_error_ratio for a flagged one.
  double error_ratio = 0.0;
  double fold_rms = 0.0;       ///< RMS residual of the fold's own fit, mm
  bool mirrored = false;       ///< the fold's fit has det R = -1
  /// distance > flag_error_ratio x predicted_error (or > flag_factor x the median) and
  /// > flag_min_distance: likely misplaced or mislabelled
  bool flagged = false;
  bool degenerate = false;     ///< the remaining landmarks admit no unique fit
  std::string degenerate_reason;
};

/// Statistics of one quantity over the non-degenerate folds.
struct FoldStatistics {
  double mean = 0.0;
  double median = 0.0;
  double max = 0.0;
  double rms = 0.0;
};

struct CrossValidationSummary {
  Eigen::Index folds = 0;             ///< landmarks with weight > 0
  Eigen::Index degenerate_folds = 0;
  Eigen::Index flagged_folds = 0;
  /// looFlagRatio() of the non-degenerate folds: the error_ratio beyond which a fold is
  /// flagged; NaN with fewer than 4.
  double flag_error_ratio = 0.0;
  FoldStatistics distance;
  FoldStatistics predicted_tre;
  FoldStatistics predicted_error;
  FoldStatistics relative_difference[3];  ///< x, y, z; the mean is Table 1's "Mean" row
  FoldStatistics absolute_error[3];       ///< |y^ - y| per axis, mm
};

struct CrossValidationResult {
  CrossValidationOptions options;
  /// The FLE that predicted errors of this fit use, mm, and where it came from:
  /// "leave-one-out" (from all folds) or "given".
  double fle = 0.0;
  std::string fle_source;
  std::vector<CrossValidationFold> folds;  ///< one per landmark with weight > 0, in input order
  CrossValidationSummary summary;
  /// One per flagged fold (WarningCode::CrossvalLandmarkFlagged) and per degenerate one
  /// (WarningCode::CrossvalFoldDegenerate), in fold order.
  std::vector<Warning> warnings;
};

/// Leave-one-out in O(n) by downdating the sums (docs/math.md, "Leave-one-out"). Points
/// are first centred on the full-set centroid, so the subtraction keeps its precision.
/// @throws the input errors of fitSimilarity() (sizes, weights, non-finite coordinates)
///         and TooFewLandmarksError when fewer than 4 landmarks have weight > 0.
CrossValidationResult leaveOneOut(const LandmarkPairs& pairs, const CrossValidationOptions& options = {});

/// The moments of all landmarks but one, from those of the full set in O(1) by
/// subtracting its terms, about the full set's centroid (docs/math.md, "Leave-one-out").
/// @param full  the moments of all landmarks (computeCheckedMoments())
/// @param x, y  the landmark left out, relative to full.source_mean and full.target_mean
/// @param w2    its w^2 (> 0)
/// @return the others' moments, their means relative to the full set's.
CentredMoments downdatedMoments(const CentredMoments& full, const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                                double w2);

/// Fills a fold's error, distance and relative differences from its measured and
/// predicted positions: for folds of other models (models.h).
void completeFold(CrossValidationFold& fold);

/// Completes a result whose folds hold their predictions and tre_factor2: each fold's
/// predicted error from the other folds' distances (or the given FLE), the flags, and the
/// summary. What leaveOneOut() does after its folds, for the other models (models.h).
void summarizeFolds(CrossValidationResult& result);

/// The same by n full refits with fitSimilarity(): the reference for tests and benchmarks.
CrossValidationResult leaveOneOutNaive(const LandmarkPairs& pairs, const CrossValidationOptions& options = {});

}  // namespace osteoscale
