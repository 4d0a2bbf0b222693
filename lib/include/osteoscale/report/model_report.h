#pragma once
/// @file model_report.h
/// The models of the specimen -> subject map (models.h) in a fit's outputs: its JSON,
/// read back by `scale`, `mesh transform` and `landmarks transform`, and its text.

#include "osteoscale/models/models.h"

#include <nlohmann/json.hpp>

#include <string>

namespace osteoscale {

/// Adds to a fit's JSON: `model` (the chosen one's name), `models` [{model, loo_median,
/// loo_max, loo_mean, chosen, available, reason}], `model_rule`, and the chosen model's
/// parameters: `affine` {matrix 3 x 4} or `tps` {centres, coefficients, affine, lambda,
/// driven_by}; and its leave-one-out FLE as `error_model.prediction_fle`.
void addModelSelection(nlohmann::json& fit_json, const ModelSelection& selection);

/// The model a fit JSON names (`model`; absent means similarity), with @p similarity
/// from its transform. @throws ParseError naming @p origin and the key.
PointModel pointModelFromFitJson(const nlohmann::json& fit, const SimilarityTransform& similarity,
                                 const std::string& origin);

/// The table `fit` prints: each model's leave-one-out median and max, and the choice.
std::string formatModelSelection(const ModelSelection& selection);

}  // namespace osteoscale
