#pragma once
/// @file models.h
/// The map from the specimen's bone frame to the subject's, beyond the similarity of
/// fit.h (docs/models.md): an affine map (12 dof), the 3D thin-plate spline with a
/// regularisation lambda, and a thin-plate spline driven by surface correspondences. One
/// value type maps points and gives the predicted error at a mapped point; each model has
/// its exact leave-one-out, and selectModel() chooses among them by it.

#include "osteoscale/crossval/crossval.h"
#include "osteoscale/fit/fit.h"
#include "osteoscale/landmarks/landmarks.h"

#include <Eigen/Core>

#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace osteoscale {

/// In order of complexity: selectModel() prefers the earlier unless a later one is
/// clearly better.
enum class ModelKind { Similarity, Affine, Tps, TpsSurface };

/// "similarity", "affine", "tps", "tps-surface".
std::string_view modelKindName(ModelKind kind) noexcept;
/// @throws InvalidArgumentError naming the accepted values.
ModelKind parseModelKind(std::string_view text);

/// A fitted map, specimen frame -> subject frame, in mm.
struct PointModel {
  ModelKind kind = ModelKind::Similarity;
  SimilarityTransform similarity;  ///< Similarity (also the start of the others)
  FiducialConfiguration fiducials;  ///< Similarity: its landmarks' configuration, for the TRE
  /// Affine: y = L x + t stored as [L | t]. Tps and TpsSurface: the spline's affine part.
  Eigen::Matrix<double, 3, 4> affine = Eigen::Matrix<double, 3, 4>::Identity();
  Eigen::Matrix3Xd centres;       ///< TPS control points (specimen frame), mm
  Eigen::Matrix3Xd coefficients;  ///< TPS kernel weights, one column per centre
  double lambda = 0.0;            ///< TPS regularisation, in the kernel's unit (mm)
  /// The error model (docs/models.md, "Predicted error"): affine and TPS maps are linear
  /// in the target points, T(p) = sum_j h_j(p) y_j, with h(p) = influence^T b(p) and b(p)
  /// the basis at p ([p; 1] for affine; [U(|p - c_k|)...; p; 1] for TPS). Empty for the
  /// similarity (FWM's TRE) and for tps-surface, whose hundreds of surface pairs make
  /// the map's own noise negligible beside a point's discrepancy.
  Eigen::MatrixXd influence;
  Eigen::VectorXd noise;  ///< per driving point: its relative noise variance, mean(1/w^2) = 1

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const;
  Eigen::Matrix3Xd apply(const Eigen::Matrix3Xd& x) const;
  /// s R, L, or the spline's affine L: its determinant says whether the map mirrors.
  Eigen::Matrix3d linearPart() const;
  double determinant() const { return linearPart().determinant(); }
  bool mirrored() const { return determinant() < 0.0; }
  /// (TRE / FLE)^2 at specimen point @p x: what the map's noise adds to a point's own
  /// discrepancy (docs/math.md, "Predicted error"). 0 for tps-surface.
  double treFactor2(const Eigen::Vector3d& x) const;

  static PointModel fromSimilarity(const FitResult& fit);
  /// Recomputes the influence of an affine or landmark-spline model from its centres,
  /// noise and lambda: what a model read back from its parameters (a fit JSON) needs for
  /// its predicted errors.
  void restoreInfluence();
};

/// The least-squares affine map of the landmarks with weight > 0.
/// @throws TooFewLandmarksError (fewer than 4), RankDeficientError (coplanar or
///         collinear landmarks, or a condition number over 1e8), and InvalidArgumentError
///         when the map mirrors and @p reflection is Forbid, or does not and it is Force.
PointModel fitAffine(const LandmarkPairs& pairs, ReflectionMode reflection);

/// The 3D thin-plate spline, kernel U(r) = r, with its affine part and regularisation
/// @p lambda >= 0 (0 interpolates). The errors of fitAffine(), and TooFewLandmarksError
/// for fewer than 5 landmarks.
PointModel fitThinPlateSpline(const LandmarkPairs& pairs, double lambda, ReflectionMode reflection);

/// The lambdas tried: 0, and 10^-4 .. 10^3 times the mean distance between centres (the
/// mean kernel value), 4 per decade.
std::vector<double> lambdaGrid(const Eigen::Matrix3Xd& centres);

/// fitThinPlateSpline() with lambda chosen on lambdaGrid() by exact leave-one-out: the
/// smallest sum of squared leave-one-out distances (docs/models.md, "Choosing lambda").
PointModel fitThinPlateSplineChoosingLambda(const LandmarkPairs& pairs, ReflectionMode reflection);

/// Leave-one-out of a model. Similarity: leaveOneOut(). Affine and TPS are linear
/// smoothers, so each fold is closed-form: e_i = r_i / (1 - H_ii) for the affine map,
/// e_i = c_i / (M^-1)_ii for the spline (docs/models.md); the spline's lambda is chosen
/// again inside each fold, without the left-out landmark. tps-surface: the landmarks do
/// not drive it, so each fold is @p surface_model's own prediction of that landmark.
/// Folds, predicted errors and flags follow summarizeFolds().
/// With @p tps_lambda the spline's lambda is fixed instead, and its folds closed-form too.
/// Folds of the closed forms carry no fold_rms (NaN) and the full map's handedness.
CrossValidationResult leaveOneOutModel(const LandmarkPairs& pairs, ModelKind kind, const CrossValidationOptions& options,
                                       const PointModel* surface_model = nullptr,
                                       std::optional<double> tps_lambda = std::nullopt);

/// The same by refitting each fold (lambda fixed at @p tps_lambda for the spline): the
/// reference for tests.
CrossValidationResult leaveOneOutModelNaive(const LandmarkPairs& pairs, ModelKind kind,
                                            const CrossValidationOptions& options, double tps_lambda = 0.0);

/// One model's row of the choice.
struct ModelCandidate {
  ModelKind kind = ModelKind::Similarity;
  bool available = false;
  std::string reason;  ///< why it is not available
  PointModel model;
  CrossValidationResult crossval;
  double loo_median = 0.0;
  double loo_max = 0.0;
  double loo_mean = 0.0;
  /// With both meshes: the median error of this model's map over the specimen's surface,
  /// as the surfaces measure it (map_error.h); NaN without meshes.
  double surface_map_error = std::numeric_limits<double>::quiet_NaN();
  bool chosen = false;
};

struct ModelSelection {
  std::vector<ModelCandidate> candidates;  ///< in ModelKind order
  std::size_t chosen = 0;
  bool automatic = false;
  std::string rule;  ///< why the chosen one, in a sentence
  const ModelCandidate& choice() const { return candidates[chosen]; }
};

struct ModelSelectionOptions {
  /// std::nullopt: `auto`, every model the landmarks allow, chosen by leave-one-out.
  std::optional<ModelKind> model;
  CrossValidationOptions crossval;
  /// Dense pairs for tps-surface (surfaceCorrespondences() of registration.h): specimen
  /// surface points and their closest subject points. Without them tps-surface is not
  /// available.
  const LandmarkPairs* surface_pairs = nullptr;
};

/// Fits the requested model, or in `auto` every model the landmarks allow, with the
/// leave-one-out of each. @p similarity is the similarity fit to use (the landmark fit,
/// or its surface refinement). `auto` starts from the simplest model and moves to a more
/// complex one only when that one's paired leave-one-out distances are lower by more than
/// 3 standard errors (docs/models.md, "Choosing a model").
/// @throws the errors of the requested model's fit, when one is requested.
ModelSelection selectModel(const LandmarkPairs& pairs, const FitResult& similarity, const ModelSelectionOptions& options);

}  // namespace osteoscale
