#pragma once
/// @file fit.h
/// The least-squares similarity fit y = s R x + v of Challis (1995), J. Biomech.
/// 28(6):733-737, doi:10.1016/0021-9290(94)00116-L, weighted, with the slips of the
/// paper corrected (the scale divides by sigma_x^2, eq. 27; the weighted C is centred,
/// eq. 32) and the degenerate cases reported instead of guessed. Equivalent to
/// Umeyama (1991), IEEE TPAMI 13(4):376-380, with reflections an explicit choice.
///
/// Naming: x is the source (specimen) frame, y the target (subject) frame; a
/// SimilarityTransform maps source coordinates into the target frame.

#include "osteoscale/core/warning.h"
#include "osteoscale/core/error.h"
#include "osteoscale/landmarks/landmarks.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

/// Whether the scale is estimated.
enum class FitMode {
  Similarity,  ///< s free (osteometric scaling).
  Rigid,       ///< s = 1 (attitude, same-size bodies).
};

/// What to do about det R = -1.
enum class ReflectionMode {
  Forbid,  ///< det R = +1; the eq. 24 correction is applied when needed and reported.
  Allow,   ///< det R = -1 when it fits better; needs >= 4 non-coplanar landmarks.
  Force,   ///< Reflect the source across a plane, then fit a proper rotation: det R = -1.
};

/// A coordinate plane of the source frame: X is the plane x = 0 (x is negated), etc.
enum class MirrorPlane { X, Y, Z };

/// Options of a fit.
struct FitOptions {
  FitMode mode = FitMode::Similarity;
  ReflectionMode reflection = ReflectionMode::Forbid;
  /// Force: the plane the source is reflected across. Allow, when a mirror is chosen:
  /// the plane used to split R into a proper part for the helical angles, R = R_p M.
  MirrorPlane mirror_plane = MirrorPlane::X;
  /// Relative tolerance on singular values and principal variances: collinear when
  /// sigma2/sigma1 is below it; coplanar (handedness undecidable) when sigma3/sigma1 is.
  double degeneracy_tolerance = 1e-9;
  /// Allow mode: warn that handedness is weakly determined when the losing candidate's
  /// RMS residual is less than this multiple of the winner's.
  double handedness_warning_ratio = 2.0;
};

/// y = s R x + v.
struct SimilarityTransform {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< Orthogonal; det +1 or -1.
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   ///< mm

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
  /// Maps every column of @p points.
  Eigen::Matrix3Xd apply(const Eigen::Matrix3Xd& points) const;
  /// Maps every column of @p points into @p out (resized if needed; may be @p points
  /// itself): one pass over the data.
  void applyTo(const Eigen::Matrix3Xd& points, Eigen::Matrix3Xd& out) const;
  /// x = (1/s) R^T (y - v).
  SimilarityTransform inverse() const;
  double determinant() const { return rotation.determinant(); }
};

/// The weighted, centred moments of a point correspondence (eqs. 30, 31 and the
/// centred eq. 32): everything the fit needs, so a fit costs one pass over the data
/// and a 3 x 3 SVD, and leave-one-out can downdate them.
struct CentredMoments {
  Eigen::Index count = 0;        ///< landmarks with w_i > 0
  double total_weight = 0.0;     ///< W = sum w_i^2
  Eigen::Vector3d source_mean = Eigen::Vector3d::Zero();  ///< xbar, eq. 30
  Eigen::Vector3d target_mean = Eigen::Vector3d::Zero();  ///< ybar, eq. 31
  /// C = sum w_i^2 (y_i - ybar)(x_i - xbar)^T / W, eq. 32 centred as eq. 19.
  Eigen::Matrix3d cross_dispersion = Eigen::Matrix3d::Zero();
  /// sum w_i^2 (x_i - xbar)(x_i - xbar)^T / W; its trace is sigma_x^2.
  Eigen::Matrix3d source_scatter = Eigen::Matrix3d::Zero();
  /// sum w_i^2 (y_i - ybar)(y_i - ybar)^T / W; its trace is sigma_y^2.
  Eigen::Matrix3d target_scatter = Eigen::Matrix3d::Zero();
};

/// The principal axes of a (weighted) fiducial configuration, from its moments: what the
/// predicted TRE at an unmeasured point depends on (error_prediction.h, docs/math.md).
struct FiducialConfiguration {
  Eigen::Index count = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();       ///< columns: unit principal axes
  Eigen::Vector3d variances = Eigen::Vector3d::Zero();      ///< along each axis

  /// From the source side of @p moments.
  static FiducialConfiguration fromSourceMoments(const CentredMoments& moments);

  /// RMS TRE predicted at @p point (same frame as the configuration), for RMS FLE @p fle.
  double predictTre(const Eigen::Vector3d& point, double fle) const;
};

/// Computes the moments in one pass about the first landmark with w > 0, then centres
/// them (docs/math.md, "Moments"): the shift keeps full precision for coordinates far
/// from the origin. Columns with weight 0 are skipped, so their coordinates may even be
/// non-finite. Unchecked: see computeCheckedMoments().
CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights);

/// In Allow mode: the best proper and the best mirrored candidate compared.
struct HandednessDecision {
  bool mirror_chosen = false;
  double proper_rms = 0.0;  ///< weighted RMS residual of the best det +1 fit, mm
  double mirror_rms = 0.0;  ///< weighted RMS residual of the best det -1 fit, mm
  /// |proper_rms - mirror_rms|, mm.
  double margin() const;
  /// The loser's RMS over the winner's (infinite for an exact fit).
  double ratio() const;
};

/// One landmark's residual after the fit: s R x + v - y (a view of FitResult's columns).
struct LandmarkResidual {
  std::string name;
  double weight = 1.0;
  Eigen::Vector3d residual = Eigen::Vector3d::Zero();  ///< mm; NaN when a missing landmark has no coordinates
  double distance = 0.0;                                ///< |residual|, mm
};

/// Everything a fit reports.
struct FitResult {
  FitOptions options;
  SimilarityTransform transform;  ///< source -> target; its inverse() maps back
  bool reflection_corrected = false;
  bool mirrored = false;
  /// Force: the plane reflected across. Allow with a mirror chosen: the plane of the
  /// split R = R_p M used for the helical angles. Otherwise empty.
  std::optional<MirrorPlane> mirror_plane;
  bool used_svd = false;  ///< the rotation came from the SVD rather than the fast solver
  double rms = 0.0;  ///< weighted RMS residual over the landmarks with w > 0, mm
  /// Every landmark given, in input order, as columns: s R x + v - y, mm; NaN where a
  /// missing landmark has no coordinates.
  Eigen::Matrix3Xd residuals;
  Eigen::VectorXd weights;    ///< as given
  /// As given; empty when the fit was called without names ("#1", "#2", ... then).
  std::vector<std::string> names;
  /// Helical vector theta n of R (of its proper part R_p for a mirror), degrees.
  Eigen::Vector3d helical_angles_deg = Eigen::Vector3d::Zero();
  std::optional<HandednessDecision> handedness;
  std::vector<std::string> unmatched;  ///< names on one side only (filled by the LandmarkPairs overload)
  /// Of the landmarks with w > 0 (their count, W = sum w^2), for error prediction.
  CentredMoments moments;
  std::vector<Warning> warnings;  ///< each with its code and severity, the message a full sentence

  /// Singular values of C, descending (eq. 20), by the SVD on request: the fast solver
  /// does not need them, and most callers never ask.
  Eigen::Vector3d singularValues() const;

  Eigen::Index landmarkCount() const { return residuals.cols(); }
  /// Landmarks with w > 0.
  Eigen::Index usedLandmarks() const { return moments.count; }
  /// |residual| of landmark i, mm.
  double distance(Eigen::Index i) const { return residuals.col(i).norm(); }
  /// The name given, or "#i" (1-based) when the fit had none.
  std::string landmarkName(Eigen::Index i) const;
  LandmarkResidual landmark(Eigen::Index i) const;
};

/// Fits y = s R x + v to corresponding columns of @p source and @p target.
/// @param source   3 x N, source (specimen) frame, mm
/// @param target   3 x N, target (subject) frame, mm
/// @param weights  N weights w_i >= 0 (the objective weighs by w_i^2; 0 = missing)
/// @param names    N landmark names for messages and residuals, or empty ("#1", "#2", ...)
/// @throws InvalidArgumentError for mismatched sizes; InvalidWeightError,
///         NonFiniteCoordinateError and the errors of solveFromMoments().
FitResult fitSimilarity(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                        const Eigen::VectorXd& weights, const FitOptions& options = {},
                        const std::vector<std::string>& names = {});

/// Checks what fitSimilarity() checks before it fits: equal sizes, weights finite and
/// >= 0, finite coordinates wherever w > 0.
/// @throws InvalidArgumentError, InvalidWeightError, NonFiniteCoordinateError
void validateFitInputs(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                       const Eigen::VectorXd& weights, const std::vector<std::string>& names = {});

/// Checks only the sizes: @throws InvalidArgumentError naming them.
void validateFitSizes(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                      const Eigen::VectorXd& weights, const std::vector<std::string>& names = {});

/// computeMoments() with the checks of validateFitInputs(): a non-finite coordinate
/// (w > 0) or weight makes the sums non-finite, and only then is the data searched for
/// the landmark to name.
/// @throws the errors of validateFitInputs(), and InvalidArgumentError when finite
///         coordinates or weights are too large (or weights too small) to square.
CentredMoments computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                     const Eigen::VectorXd& weights, const std::vector<std::string>& names = {});

/// Fits matched landmarks; FitResult::unmatched lists the names left out.
FitResult fitSimilarity(const LandmarkPairs& pairs, const FitOptions& options = {});

/// Parses "forbid", "allow", "force". @throws InvalidArgumentError
ReflectionMode parseReflectionMode(std::string_view text);
/// Parses "x", "y", "z". @throws InvalidArgumentError
MirrorPlane parseMirrorPlane(std::string_view text);
std::string_view reflectionModeName(ReflectionMode mode) noexcept;
std::string_view mirrorPlaneName(MirrorPlane plane) noexcept;
std::string_view fitModeName(FitMode mode) noexcept;
/// Parses "similarity", "rigid". @throws InvalidArgumentError
FitMode parseFitMode(std::string_view text);

/// diag(-1, 1, 1), diag(1, -1, 1) or diag(1, 1, -1).
Eigen::Matrix3d reflectionMatrix(MirrorPlane plane);

/// Base of the errors a fit raises on input it cannot fit.
class FitError : public Error {
 public:
  using Error::Error;
};
/// Fewer than 3 landmarks with w > 0.
class TooFewLandmarksError : public FitError {
 public:
  using FitError::FitError;
};
/// All landmarks with w > 0 at one point, in the source or the target.
class CoincidentPointsError : public FitError {
 public:
  using FitError::FitError;
};
/// Landmarks on a line: the rotation about it is free.
class CollinearPointsError : public FitError {
 public:
  using FitError::FitError;
};
/// C has rank < 2 although neither frame is collinear: the correspondence holds no rotation.
class RankDeficientError : public FitError {
 public:
  using FitError::FitError;
};
/// A NaN or infinite coordinate of a landmark with w > 0.
class NonFiniteCoordinateError : public FitError {
 public:
  using FitError::FitError;
};
/// A negative or non-finite weight.
class InvalidWeightError : public FitError {
 public:
  using FitError::FitError;
};
/// Allow mode with coplanar landmarks: a mirror and a rotation fit equally well.
class HandednessUndecidableError : public FitError {
 public:
  using FitError::FitError;
};

}  // namespace osteoscale
