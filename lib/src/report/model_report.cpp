// A model's JSON in a fit file, and back (docs/outputs.md): the chosen model's name and
// parameters, every candidate's leave-one-out, and the table `fit` prints.

#include "report/json_documents.h"

#include "osteoscale/core/error.h"

#include "json_numbers.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include <cmath>

namespace osteoscale {

namespace {

nlohmann::json rows(const Eigen::MatrixXd& m) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    out.push_back(row);
  }
  return out;
}

/// A matrix of @p columns per row from rows of numbers, each finite.
Eigen::MatrixXd matrixField(const nlohmann::json& object, const std::string& key, Eigen::Index columns,
                            const std::string& origin, const std::string& where) {
  const auto found = object.find(key);
  if (found == object.end() || !found->is_array()) {
    throw ParseError(origin, 0, fmt::format("the fit's '{}' has no '{}' array", where, key));
  }
  Eigen::MatrixXd m(static_cast<Eigen::Index>(found->size()), columns);
  for (std::size_t r = 0; r < found->size(); ++r) {
    const nlohmann::json& row = (*found)[r];
    if (!row.is_array() || row.size() != static_cast<std::size_t>(columns)) {
      throw ParseError(origin, 0, fmt::format("{}.{}[{}] must hold {} numbers", where, key, r, columns));
    }
    for (Eigen::Index c = 0; c < columns; ++c) {
      const nlohmann::json& v = row[static_cast<std::size_t>(c)];
      if (!v.is_number() || !std::isfinite(v.get<double>())) {
        throw ParseError(origin, 0, fmt::format("{}.{}[{}][{}] must be a finite number, not {}", where, key, r, c, v.dump()));
      }
      m(static_cast<Eigen::Index>(r), c) = v.get<double>();
    }
  }
  return m;
}

Eigen::VectorXd noiseField(const nlohmann::json& object, Eigen::Index count, const std::string& origin,
                           const std::string& where) {
  const Eigen::MatrixXd noise = matrixField(object, "noise", 1, origin, where);
  if (noise.rows() != count || !(noise.minCoeff() > 0.0)) {
    throw ParseError(origin, 0, fmt::format("{}.noise must hold {} positive numbers, one per point", where, count));
  }
  return noise.col(0);
}

}  // namespace

void addModelSelection(nlohmann::json& fit_json, const ModelSelection& selection) {
  const ModelCandidate& chosen = selection.choice();
  const PointModel& m = chosen.model;
  fit_json["model"] = std::string(modelKindName(m.kind));
  fit_json["model_rule"] = selection.rule;
  nlohmann::json table = nlohmann::json::array();
  for (const ModelCandidate& c : selection.candidates) {
    nlohmann::json row = {{"model", std::string(modelKindName(c.kind))}, {"available", c.available},
                          {"chosen", c.chosen}};
    if (c.available) {
      row["loo_median"] = report_detail::number(c.loo_median);
      row["loo_max"] = report_detail::number(c.loo_max);
      row["loo_mean"] = report_detail::number(c.loo_mean);
      row["surface_map_error"] = report_detail::number(c.surface_map_error);
      row["prediction_fle"] = report_detail::number(c.crossval.fle);
    } else {
      row["reason"] = c.reason;
    }
    table.push_back(row);
  }
  fit_json["models"] = table;
  fit_json["linear_determinant"] = m.determinant();
  if (m.kind == ModelKind::Affine) {
    fit_json["affine"] = {{"matrix", rows(m.affine)}, {"points", rows(m.centres.transpose())},
                          {"noise", rows(m.noise)}};
  } else if (m.kind == ModelKind::Tps || m.kind == ModelKind::TpsSurface) {
    fit_json["tps"] = {{"kernel", "U(r) = r"},
                       {"driven_by", m.kind == ModelKind::Tps ? "landmarks" : "surface"},
                       {"lambda", m.lambda},
                       {"affine", rows(m.affine)},
                       {"centres", rows(m.centres.transpose())},
                       {"coefficients", rows(m.coefficients.transpose())},
                       {"noise", rows(m.noise)}};
  }
  fit_json["error_model"]["prediction_fle"] = report_detail::number(chosen.crossval.fle);
  fit_json["error_model"]["prediction_fle_source"] = chosen.crossval.fle_source;
  fit_json["error_model"]["prediction_model"] = std::string(modelKindName(m.kind));
}

PointModel pointModelFromFitJson(const nlohmann::json& fit, const SimilarityTransform& similarity,
                                 const std::string& origin) {
  PointModel m;
  m.similarity = similarity;
  m.affine.leftCols<3>() = similarity.scale * similarity.rotation;
  m.affine.col(3) = similarity.translation;
  const auto named = fit.find("model");
  if (named == fit.end()) return m;
  if (!named->is_string()) throw ParseError(origin, 0, "the fit's 'model' must be a string");
  try {
    m.kind = parseModelKind(named->get<std::string>());
  } catch (const InvalidArgumentError& e) {
    throw ParseError(origin, 0, e.what());
  }
  if (m.kind == ModelKind::Similarity) return m;
  const char* key = m.kind == ModelKind::Affine ? "affine" : "tps";
  const auto params = fit.find(key);
  if (params == fit.end() || !params->is_object()) {
    throw ParseError(origin, 0, fmt::format("the fit's model is {} but it has no '{}' object", named->dump(), key));
  }
  const Eigen::MatrixXd affine = matrixField(*params, m.kind == ModelKind::Affine ? "matrix" : "affine", 4, origin, key);
  if (affine.rows() != 3) throw ParseError(origin, 0, fmt::format("{}.{} must have 3 rows of 4", key, m.kind == ModelKind::Affine ? "matrix" : "affine"));
  m.affine = affine;
  const char* points_key = m.kind == ModelKind::Affine ? "points" : "centres";
  m.centres = matrixField(*params, points_key, 3, origin, key).transpose();
  m.noise = noiseField(*params, m.centres.cols(), origin, key);
  if (m.kind == ModelKind::Affine) {
    if (m.centres.cols() < 4) throw ParseError(origin, 0, "affine.points must hold at least 4 points");
    m.restoreInfluence();
    return m;
  }
  const Eigen::MatrixXd coefficients = matrixField(*params, "coefficients", 3, origin, key);
  if (coefficients.rows() != m.centres.cols()) {
    throw ParseError(origin, 0, fmt::format("tps.coefficients must hold one row per centre ({}), not {}",
                                            m.centres.cols(), coefficients.rows()));
  }
  m.coefficients = coefficients.transpose();
  const auto lambda = params->find("lambda");
  if (lambda == params->end() || !lambda->is_number() || !(lambda->get<double>() >= 0.0) ||
      !std::isfinite(lambda->get<double>())) {
    throw ParseError(origin, 0, "tps.lambda must be a finite number >= 0");
  }
  m.lambda = lambda->get<double>();
  const std::string driven = params->value("driven_by", std::string("landmarks"));
  if ((driven == "surface") != (m.kind == ModelKind::TpsSurface)) {
    throw ParseError(origin, 0, fmt::format("tps.driven_by is '{}', which does not fit the model {}", driven, named->dump()));
  }
  if (m.kind == ModelKind::Tps) {
    if (m.centres.cols() < 5) throw ParseError(origin, 0, "tps.centres must hold at least 5 points");
    m.restoreInfluence();
  }
  return m;
}

std::string formatModelSelection(const ModelSelection& selection) {
  const bool surfaces = std::any_of(selection.candidates.begin(), selection.candidates.end(),
                                    [](const ModelCandidate& c) { return std::isfinite(c.surface_map_error); });
  std::string out = fmt::format("models   leave-one-out distance per model ({}):\n",
                                !selection.automatic ? "as requested"
                                : surfaces           ? "auto: chosen by leave-one-out, then by the surfaces"
                                                     : "auto: chosen by leave-one-out");
  out += fmt::format("         {:<12} {:>10} {:>10} {:>10}{}\n", "model", "median", "mean", "max",
                     surfaces ? "  map error over the surface (median)" : "");
  for (const ModelCandidate& c : selection.candidates) {
    if (!c.available) {
      out += fmt::format("         {:<12} {}\n", modelKindName(c.kind), "not available: " + c.reason);
      continue;
    }
    out += fmt::format("         {:<12} {:>7.2f} mm {:>7.2f} mm {:>7.2f} mm{}{}\n", modelKindName(c.kind), c.loo_median,
                       c.loo_mean, c.loo_max, surfaces ? fmt::format("  {:>7.2f} mm", c.surface_map_error) : "",
                       c.chosen ? "  <- chosen" : "");
  }
  out += "         " + selection.rule + "\n";
  const PointModel& m = selection.choice().model;
  if (m.kind == ModelKind::Tps || m.kind == ModelKind::TpsSurface) {
    out += fmt::format("         thin-plate spline: {} centres, lambda {:.4g} mm (chosen by leave-one-out)\n",
                       m.centres.cols(), m.lambda);
  }
  if (m.kind != ModelKind::Similarity) {
    out += fmt::format("         det of the linear part {:+.4f}{}\n", m.determinant(), m.mirrored() ? " (mirror)" : "");
  }
  return out;
}

}  // namespace osteoscale
