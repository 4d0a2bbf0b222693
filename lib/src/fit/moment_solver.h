#pragma once
// The fit from its moments, for the fit itself and for leave-one-out's folds (crossval/),
// which solve downdated moments without another pass over the data. Private to the
// library: not installed. The equations are those of docs/math.md.

#include "osteoscale/fit/fit.h"

#include <optional>
#include <string_view>

namespace osteoscale::detail {

/// How the 3 x 3 step (the rotation from C) is solved.
enum class RotationSolver {
  /// Horn's quaternion eigenproblem on Theobald's QCP quartic where the dominant eigenvalue
  /// is well separated, so the result is exact to rounding; the SVD wherever it is not.
  Fast,
  /// Always the SVD of eq. (20): the reference the fast path is tested against.
  ReferenceSvd,
};

/// The transform and decisions that follow from the moments alone.
struct MomentSolution {
  SimilarityTransform transform;
  bool used_svd = false;              ///< the SVD decided
  bool reflection_corrected = false;  ///< eq. 24 turned a det -1 optimum into det +1
  bool mirrored = false;              ///< det R = -1
  double rms_from_moments = 0.0;      ///< sqrt(E_min / W), mm (docs/math.md, "Residual")
  /// The fast path's quaternion of R, or of its proper part R_p = R M for a mirror (not
  /// normalised); none from the SVD.
  std::optional<Eigen::Quaterniond> proper_quaternion;
  std::optional<HandednessDecision> handedness;  ///< Allow mode only
  std::optional<SimilarityTransform> rival;      ///< Allow mode: the best of the other handedness
};

/// Solves the fit from moments (eqs. 20, 24, 27 corrected, 28).
/// @param context  names the landmarks in error messages, e.g. "the remaining landmarks".
/// @throws TooFewLandmarksError, CoincidentPointsError, CollinearPointsError,
///         RankDeficientError, HandednessUndecidableError
MomentSolution solveFromMoments(const CentredMoments& moments, const FitOptions& options,
                                std::string_view context = "the landmarks",
                                RotationSolver solver = RotationSolver::Fast);

/// fitSimilarity() with a chosen 3 x 3 solver: the seam the tests hold the fast path to
/// the SVD with.
FitResult fitSimilarityWith(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                            const Eigen::VectorXd& weights, const FitOptions& options,
                            const std::vector<std::string>& names, RotationSolver solver);

}  // namespace osteoscale::detail
