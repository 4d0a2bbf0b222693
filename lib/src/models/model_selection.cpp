// Leave-one-out for every model, and the choice among them (docs/models.md, "Choosing a
// model").

#include "osteoscale/models/models.h"
#include "osteoscale/fit/error_prediction.h"

#include "osteoscale/core/error.h"

#include "linear_smoothers.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <map>

namespace osteoscale {

namespace {

using models_detail::DrivingSet;

constexpr double kNotComputed = std::numeric_limits<double>::quiet_NaN();  // a degenerate fold's figures

/// Above this many landmarks the spline's lambda is chosen once, on all of them, instead
/// of again inside each fold: the nested choice costs O(grid n^4).
constexpr Eigen::Index kNestedLambdaLimit = 60;

/// How clear a gain must be: the mean paired fold difference over this many standard
/// errors. Leave-one-out folds share all but two landmarks, so their differences are
/// correlated and the naive standard error is too small. On a similarity truth (10
/// landmarks, 1 mm noise, 6 x 100 draws) one standard error let auto cost the
/// attachments 1-14 % on average (1-3 wrong picks in 100, each far worse), two 0-14 %,
/// three nothing, while the bent truth of the tests was still never left to the
/// similarity (docs/models.md, "Choosing a model").
constexpr double kStandardErrors = 3.0;

CrossValidationFold foldFor(const DrivingSet& set, Eigen::Index i) {
  CrossValidationFold fold;
  fold.name = set.names[static_cast<std::size_t>(i)];
  fold.measured = set.target.col(i);
  return fold;
}

/// The set without point @p i. Its noise keeps the full set's scale, so that a fold's
/// lambda and its predicted error mean what the full set's do.
DrivingSet without(const DrivingSet& set, Eigen::Index i) {
  const Eigen::Index n = set.source.cols();
  Eigen::Matrix3Xd source(3, n - 1), target(3, n - 1);
  Eigen::VectorXd noise(n - 1);
  std::vector<std::string> names;
  for (Eigen::Index j = 0, k = 0; j < n; ++j) {
    if (j == i) continue;
    source.col(k) = set.source.col(j);
    target.col(k) = set.target.col(j);
    noise(k++) = set.noise(j);
    names.push_back(set.names[static_cast<std::size_t>(j)]);
  }
  DrivingSet out = models_detail::drivingSet(source, target, noise);
  out.names = std::move(names);
  return out;
}

/// A fold predicted by @p fold_model, fitted without it.
void recordRefitFold(CrossValidationFold& fold, const PointModel& fold_model, const DrivingSet& others,
                     const Eigen::Vector3d& x) {
  fold.predicted = fold_model.apply(x);
  fold.tre_factor2 = fold_model.treFactor2(x);
  fold.mirrored = fold_model.mirrored();
  fold.fold_rms = std::sqrt((fold_model.apply(others.source) - others.target).colwise().squaredNorm().mean());
  completeFold(fold);
}

/// The closed-form folds of a linear smoother.
void closedFormFolds(CrossValidationResult& result, const DrivingSet& set,
                     const std::vector<models_detail::LeaveOneOutPrediction>& predictions, bool mirrored) {
  for (Eigen::Index i = 0; i < set.source.cols(); ++i) {
    CrossValidationFold& fold = result.folds.emplace_back(foldFor(set, i));
    const models_detail::LeaveOneOutPrediction& prediction = predictions[static_cast<std::size_t>(i)];
    if (!prediction.determined) {
      fold.degenerate = true;
      fold.degenerate_reason =
          fmt::format("the fold without '{}': the other landmarks do not determine the map", fold.name);
      continue;
    }
    fold.predicted = prediction.predicted;
    fold.tre_factor2 = prediction.tre_factor2;
    fold.mirrored = mirrored;
    fold.fold_rms = kNotComputed;
    completeFold(fold);
  }
}

/// Each fold's predicted TRE: the part of its predicted error that the map's noise
/// accounts for, FLE sqrt(q^2) against FLE sqrt(1 + q^2).
void completeModelResult(CrossValidationResult& result) {
  summarizeFolds(result);
  for (CrossValidationFold& f : result.folds) {
    f.predicted_tre = f.degenerate ? kNotComputed : f.predicted_error * std::sqrt(f.tre_factor2 / (1.0 + f.tre_factor2));
  }
  summarizeFolds(result);  // again, for the summary of predicted_tre
}

}  // namespace

CrossValidationResult leaveOneOutModel(const LandmarkPairs& pairs, ModelKind kind, const CrossValidationOptions& options,
                                       const PointModel* surface_model, std::optional<double> tps_lambda) {
  if (kind == ModelKind::Similarity) return leaveOneOut(pairs, options);
  CrossValidationResult result;
  result.options = options;
  const DrivingSet set = models_detail::drivingSet(pairs);
  const Eigen::Index n = set.source.cols();
  if (kind == ModelKind::TpsSurface) {
    if (surface_model == nullptr) throw InvalidArgumentError("tps-surface leave-one-out needs the surface-driven model");
    if (n < 4) throw TooFewLandmarksError(fmt::format("leave-one-out needs at least 4 landmarks, but there are {}", n));
    // The landmarks do not drive the surface spline: each is predicted by it as it is.
    for (Eigen::Index i = 0; i < n; ++i) {
      CrossValidationFold& fold = result.folds.emplace_back(foldFor(set, i));
      fold.predicted = surface_model->apply(Eigen::Vector3d(set.source.col(i)));
      fold.tre_factor2 = 0.0;
      fold.mirrored = surface_model->mirrored();
      fold.fold_rms = kNotComputed;
      completeFold(fold);
    }
    completeModelResult(result);
    return result;
  }
  const bool affine = kind == ModelKind::Affine;
  models_detail::requireAffineSpan(set, affine ? 5 : 6, affine ? "affine leave-one-out" : "tps leave-one-out");
  if (affine) {
    const PointModel full = models_detail::affineModel(set, models_detail::affineMapOnly(set));
    closedFormFolds(result, set, models_detail::affineLeaveOneOut(set), full.mirrored());
  } else if (tps_lambda || n > kNestedLambdaLimit) {
    const double lambda = tps_lambda ? *tps_lambda : models_detail::splineChoosingLambda(set, kind).lambda;
    const models_detail::Smoother smoother = models_detail::splineSmoother(set, lambda);
    const PointModel full = models_detail::splineModel(set, smoother, lambda, kind);
    closedFormFolds(result, set, models_detail::leaveOneOutOf(set, smoother), full.mirrored());
  } else {
    // The spline's lambda chosen again without the left-out landmark, so that its own
    // distance does not tune the fold that measures it.
    for (Eigen::Index i = 0; i < n; ++i) {
      CrossValidationFold& fold = result.folds.emplace_back(foldFor(set, i));
      const DrivingSet others = without(set, i);
      try {
        models_detail::requireAffineSpan(others, 5, "tps");
        recordRefitFold(fold, models_detail::splineChoosingLambda(others, kind), others, set.source.col(i));
      } catch (const FitError& e) {
        fold.degenerate = true;
        fold.degenerate_reason = fmt::format("the fold without '{}': {}", fold.name, e.what());
      }
    }
  }
  completeModelResult(result);
  return result;
}

CrossValidationResult leaveOneOutModelNaive(const LandmarkPairs& pairs, ModelKind kind,
                                            const CrossValidationOptions& options, double tps_lambda) {
  if (kind == ModelKind::Similarity) return leaveOneOutNaive(pairs, options);
  if (kind == ModelKind::TpsSurface) throw InvalidArgumentError("tps-surface has no refits: its landmarks do not drive it");
  CrossValidationResult result;
  result.options = options;
  const DrivingSet set = models_detail::drivingSet(pairs);
  for (Eigen::Index i = 0; i < set.source.cols(); ++i) {
    CrossValidationFold& fold = result.folds.emplace_back(foldFor(set, i));
    const DrivingSet others = without(set, i);
    try {
      if (kind == ModelKind::Affine) {
        models_detail::requireAffineSpan(others, 4, "affine");
        recordRefitFold(fold, models_detail::affineModel(others, models_detail::affineMapOnly(others)), others,
                        set.source.col(i));
      } else {
        models_detail::requireAffineSpan(others, 5, "tps");
        recordRefitFold(fold,
                        models_detail::splineModel(others, models_detail::splineSmoother(others, tps_lambda), tps_lambda,
                                                   kind),
                        others, set.source.col(i));
      }
    } catch (const FitError& e) {
      fold.degenerate = true;
      fold.degenerate_reason = fmt::format("the fold without '{}': {}", fold.name, e.what());
    }
  }
  completeModelResult(result);
  return result;
}

namespace {

PointModel fitModel(ModelKind kind, const LandmarkPairs& pairs, const FitResult& similarity,
                    const ModelSelectionOptions& options) {
  const ReflectionMode reflection = similarity.options.reflection;
  switch (kind) {
    case ModelKind::Similarity:
      return PointModel::fromSimilarity(similarity);
    case ModelKind::Affine:
      return fitAffine(pairs, reflection);
    case ModelKind::Tps:
      return fitThinPlateSplineChoosingLambda(pairs, reflection);
    case ModelKind::TpsSurface: {
      if (options.surface_pairs == nullptr) {
        throw InvalidArgumentError(
            "tps-surface needs the surface correspondences of a refinement: give both meshes and --refine surface");
      }
      const DrivingSet set = models_detail::drivingSet(*options.surface_pairs);
      models_detail::requireAffineSpan(set, 5, "tps-surface");
      PointModel model = models_detail::splineChoosingLambda(set, ModelKind::TpsSurface);
      models_detail::checkHandedness(model, reflection);
      return model;
    }
  }
  throw InvalidArgumentError("unknown model");
}

/// The paired fold differences d_simple - d_best over the folds both have.
std::vector<double> pairedDifferences(const CrossValidationResult& simple, const CrossValidationResult& best) {
  std::map<std::string, double> best_distance;
  for (const CrossValidationFold& f : best.folds) {
    if (!f.degenerate) best_distance[f.name] = f.distance;
  }
  std::vector<double> out;
  for (const CrossValidationFold& f : simple.folds) {
    const auto found = best_distance.find(f.name);
    if (!f.degenerate && found != best_distance.end()) out.push_back(f.distance - found->second);
  }
  return out;
}

}  // namespace

ModelSelection selectModel(const LandmarkPairs& pairs, const FitResult& similarity, const ModelSelectionOptions& options) {
  ModelSelection selection;
  selection.automatic = !options.model.has_value();
  CrossValidationOptions crossval = options.crossval;
  crossval.fit = similarity.options;
  for (int k = 0; k < 4; ++k) {
    const auto kind = static_cast<ModelKind>(k);
    if (options.model && *options.model != kind) continue;
    ModelCandidate& c = selection.candidates.emplace_back();
    c.kind = kind;
    try {
      c.model = fitModel(kind, pairs, similarity, options);
    } catch (const Error& e) {
      if (options.model) throw;
      c.reason = e.what();
      continue;
    }
    c.available = true;
    try {
      c.crossval = leaveOneOutModel(pairs, kind, crossval, &c.model);
      c.loo_median = c.crossval.summary.distance.median;
      c.loo_max = c.crossval.summary.distance.max;
      c.loo_mean = c.crossval.summary.distance.mean;
    } catch (const Error& e) {
      // Too few landmarks for a fold: the model maps, but nothing measures it.
      c.crossval = CrossValidationResult{};
      c.crossval.fle = kNotComputed;
      c.loo_median = c.loo_max = c.loo_mean = kNotComputed;
      c.reason = e.what();
      if (!options.model) c.available = false;
    }
  }
  if (options.model) {
    selection.chosen = 0;
    selection.candidates[0].chosen = true;
    selection.rule = fmt::format("model {} as requested", modelKindName(*options.model));
    return selection;
  }
  // From the simplest model up: a more complex one replaces the current choice only when
  // it is clearly better than it, its paired fold distances lower on average by more
  // than kStandardErrors standard errors. With 8-12 landmarks the medians are noisy, so
  // a lower median alone does not move the choice.
  std::size_t current = selection.candidates.size();
  for (std::size_t i = 0; i < selection.candidates.size(); ++i) {
    const ModelCandidate& c = selection.candidates[i];
    if (!c.available || !std::isfinite(c.loo_median)) continue;
    if (current == selection.candidates.size()) {
      current = i;
      selection.rule = fmt::format("auto: from {} (leave-one-out median {:.2f} mm)", modelKindName(c.kind), c.loo_median);
      continue;
    }
    const ModelCandidate& held = selection.candidates[current];
    const std::vector<double> d = pairedDifferences(held.crossval, c.crossval);  // > 0 where c is better
    if (d.size() < 2) continue;
    double mean = 0.0, square = 0.0;
    for (const double v : d) mean += v / static_cast<double>(d.size());
    for (const double v : d) square += (v - mean) * (v - mean);
    const double se = std::sqrt(square / static_cast<double>(d.size() - 1) / static_cast<double>(d.size()));
    const bool clearly = mean > kStandardErrors * se;
    selection.rule += fmt::format("; {} (median {:.2f} mm) {} {}: its folds {:.2f} mm {} on average ({} 3 x SE "
                                  "{:.2f} mm)",
                                  modelKindName(c.kind), c.loo_median, clearly ? "replaces" : "does not clearly beat",
                                  modelKindName(held.kind), std::abs(mean), mean >= 0.0 ? "lower" : "higher",
                                  clearly ? ">" : "not >", se);
    if (clearly) current = i;
  }
  if (current == selection.candidates.size()) {
    throw InvalidArgumentError("no model can be fitted and cross-validated on these landmarks: " +
                               selection.candidates.front().reason);
  }
  selection.chosen = current;
  selection.rule += fmt::format("; {} is chosen", modelKindName(selection.candidates[current].kind));
  selection.candidates[selection.chosen].chosen = true;
  return selection;
}

}  // namespace osteoscale
