#include "osteoscale/core/version.h"
#include "report/json_documents.h"
#include "core/json_input.h"

#include "json_numbers.h"

#include "osteoscale/core/atomic_file.h"
#include "osteoscale/fit/error_prediction.h"
#include "osteoscale/report/model_report.h"

#include <fmt/format.h>

#include <cmath>
#include <limits>

#include <algorithm>
#include <limits>

namespace osteoscale {

namespace {

using report_detail::matrix3;
using report_detail::number;
using report_detail::vector3;

nlohmann::json transformJson(const SimilarityTransform& t) {
  return {{"scale", number(t.scale)}, {"rotation", matrix3(t.rotation)}, {"translation", vector3(t.translation)}};
}

nlohmann::json landmarkJson(const FitResult& fit, Eigen::Index i) {
  const LandmarkResidual r = fit.landmark(i);
  return {{"name", r.name}, {"weight", number(r.weight)}, {"residual", vector3(r.residual)}, {"distance", number(r.distance)}};
}

}  // namespace

nlohmann::json fitToJson(const FitResult& fit, const FitProvenance& provenance) {
  nlohmann::json j = fitToJsonWithoutLandmarks(fit, provenance);
  nlohmann::json landmarks = nlohmann::json::array();
  for (Eigen::Index i = 0; i < fit.landmarkCount(); ++i) landmarks.push_back(landmarkJson(fit, i));
  j["landmarks"] = std::move(landmarks);
  return j;
}

std::string formatFitJson(const nlohmann::json& json, const FitResult& fit, const LandmarkSurfaceFields& surface) {
  const std::size_t checked = surface.discrepancy != nullptr && surface.inconsistent != nullptr
                                  ? std::min(surface.discrepancy->size(), surface.inconsistent->size())
                                  : 0;
  // landmarkJson()'s object, with the surface's fields where given, as nlohmann lays it
  // out 2 levels deep: its keys in order, members at 6 spaces, the residual at 8.
  const auto landmark = [&](std::size_t i, report_detail::JsonTextWriter& out) {
    const LandmarkResidual r = fit.landmark(static_cast<Eigen::Index>(i));
    out.raw("{\n      \"distance\": ");
    out.number(r.distance);
    if (i < checked) out.raw((*surface.inconsistent)[i] ? ",\n      \"inconsistent\": true" : ",\n      \"inconsistent\": false");
    out.raw(",\n      \"name\": ");
    out.string(r.name);
    out.raw(",\n      \"residual\": [\n        ");
    out.number(r.residual.x());
    out.raw(",\n        ");
    out.number(r.residual.y());
    out.raw(",\n        ");
    out.number(r.residual.z());
    out.raw("\n      ]");
    if (i < checked) {
      out.raw(",\n      \"surface_discrepancy\": ");
      out.number((*surface.discrepancy)[i]);
    }
    out.raw(",\n      \"weight\": ");
    out.number(r.weight);
    out.raw("\n    }");
  };
  return report_detail::formatJsonWithArray(json, "landmarks", static_cast<std::size_t>(fit.landmarkCount()),
                                            landmark) +
         "\n";
}

nlohmann::json fitToJsonWithoutLandmarks(const FitResult& fit, const FitProvenance& provenance) {
  nlohmann::json j;
  j["unit"] = "mm";
  j["version"] = version();
  j["source"] = provenance.source_file;
  j["target"] = provenance.target_file;
  j["mode"] = fitModeName(fit.options.mode);
  j["reflection"] = reflectionModeName(fit.options.reflection);
  j["scale"] = number(fit.transform.scale);
  j["rotation"] = matrix3(fit.transform.rotation);
  j["translation"] = vector3(fit.transform.translation);
  j["determinant"] = number(fit.transform.determinant());
  j["mirrored"] = fit.mirrored;
  j["reflection_corrected"] = fit.reflection_corrected;
  j["mirror_plane"] = fit.mirror_plane ? nlohmann::json(mirrorPlaneName(*fit.mirror_plane)) : nlohmann::json(nullptr);
  j["singular_values"] = vector3(fit.singularValues());
  j["rms"] = number(fit.rms);
  j["helical_angles_deg"] = vector3(fit.helical_angles_deg);
  j["used_landmarks"] = fit.usedLandmarks();
  j["inverse"] = transformJson(fit.transform.inverse());
  if (fit.handedness) {
    const HandednessDecision& h = *fit.handedness;
    j["handedness"] = {{"mirror_chosen", h.mirror_chosen},
                       {"proper_rms", number(h.proper_rms)},
                       {"mirror_rms", number(h.mirror_rms)},
                       {"margin", number(h.margin())},
                       {"ratio", number(h.ratio())}};
  } else {
    j["handedness"] = nullptr;
  }
  j["unmatched"] = fit.unmatched;
  // What `osteoscale scale` needs to predict the error at atlas points (FWM 1998).
  const FiducialConfiguration fiducials = FiducialConfiguration::fromSourceMoments(fit.moments);
  j["error_model"] = {{"landmarks", fiducials.count},
                      {"centroid", vector3(fiducials.centroid)},
                      {"axes", matrix3(fiducials.axes)},
                      {"variances", vector3(fiducials.variances)},
                      {"fle", number(estimateFle(fit.rms, fit.usedLandmarks(), fit.options.mode))}};
  j["warnings"] = warningsToJson(fit.warnings);
  return j;
}

namespace {

double finiteNumber(const nlohmann::json& value, const std::string& origin, const std::string& field) {
  if (!value.is_number()) {
    throw ParseError(origin, 0, fmt::format("fit field '{}' must be a number, not {}", field, value.dump()));
  }
  const double number = value.get<double>();
  if (!std::isfinite(number)) throw ParseError(origin, 0, fmt::format("fit field '{}' is not finite", field));
  return number;
}

const nlohmann::json& member(const nlohmann::json& object, const char* key, const std::string& origin) {
  const auto found = object.find(key);
  if (found == object.end()) throw ParseError(origin, 0, fmt::format("the fit has no '{}' field", key));
  return *found;
}

}  // namespace

SimilarityTransform transformFromFitJson(const nlohmann::json& fit, const std::string& origin) {
  if (!fit.is_object()) throw ParseError(origin, 0, "a fit file must hold a JSON object");
  if (fit.contains("unit") && fit["unit"] != "mm") {
    throw ParseError(origin, 0, fmt::format("the fit's unit is {}, but osteoscale fits are in mm", fit["unit"].dump()));
  }
  SimilarityTransform t;
  t.scale = finiteNumber(member(fit, "scale", origin), origin, "scale");
  if (!(t.scale > 0.0)) throw ParseError(origin, 0, fmt::format("the fit's scale {} is not positive", t.scale));
  // No bone scales by a million: such a scale is a corrupt file or a units mix-up, and
  // mapping with it would overflow the outputs.
  if (!(t.scale >= 1e-6 && t.scale <= 1e6)) {
    throw ParseError(origin, 0, fmt::format("the fit's scale {:.6g} lies outside [1e-6, 1e6]: not a fit of bones", t.scale));
  }
  const nlohmann::json& rotation = member(fit, "rotation", origin);
  const nlohmann::json& translation = member(fit, "translation", origin);
  if (!rotation.is_array() || rotation.size() != 3) {
    throw ParseError(origin, 0, "the fit's 'rotation' must be 3 rows of 3 numbers");
  }
  for (int r = 0; r < 3; ++r) {
    const nlohmann::json& row = rotation[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 3) throw ParseError(origin, 0, "the fit's 'rotation' must be 3 rows of 3 numbers");
    for (int c = 0; c < 3; ++c) {
      t.rotation(r, c) = finiteNumber(row[static_cast<std::size_t>(c)], origin, fmt::format("rotation[{}][{}]", r, c));
    }
  }
  if (!translation.is_array() || translation.size() != 3) {
    throw ParseError(origin, 0, "the fit's 'translation' must be 3 numbers");
  }
  for (int k = 0; k < 3; ++k) {
    t.translation(k) = finiteNumber(translation[static_cast<std::size_t>(k)], origin, fmt::format("translation[{}]", k));
  }
  if (!(t.translation.cwiseAbs().maxCoeff() <= 1e9)) {
    throw ParseError(origin, 0, fmt::format("the fit's translation ({:.6g}, {:.6g}, {:.6g}) mm reaches beyond 1000 km: "
                                            "not a fit of bones",
                                            t.translation(0), t.translation(1), t.translation(2)));
  }
  const double orthogonality = (t.rotation.transpose() * t.rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality > 1e-6) {
    throw ParseError(origin, 0,
                     fmt::format("the fit's rotation is not orthogonal (|R^T R - I| = {:.3g})", orthogonality));
  }
  return t;
}

namespace {

nlohmann::json parseJsonFile(const std::string& path) {
  return parseJsonInput(readFile(path), path);
}

Eigen::Vector3d vectorField(const nlohmann::json& object, const char* key, const std::string& origin) {
  const nlohmann::json& value = member(object, key, origin);
  if (!value.is_array() || value.size() != 3) throw ParseError(origin, 0, fmt::format("'{}' must be 3 numbers", key));
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) v(k) = finiteNumber(value[static_cast<std::size_t>(k)], origin, fmt::format("{}[{}]", key, k));
  return v;
}

}  // namespace

std::string formatJson(const nlohmann::json& json) { return report_detail::dumpJson(json) + "\n"; }

namespace {

/// Rounded so that 1500 samples stay readable: positions to a micrometre, squared
/// disagreements to 1e-4 mm^2, far below what they predict.
double rounded(double value, double step) { return std::round(value / step) * step; }

nlohmann::json fieldJson(const Eigen::Matrix<double, 3, 4>& field) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    rows.push_back({number(field(r, 0)), number(field(r, 1)), number(field(r, 2)), number(field(r, 3))});
  }
  return rows;
}

Eigen::Matrix<double, 3, 4> fieldFromJson(const nlohmann::json& rows, const std::string& origin) {
  if (!rows.is_array() || rows.size() != 3) throw ParseError(origin, 0, "error_model.surface fields must be 3 rows of 4 numbers");
  Eigen::Matrix<double, 3, 4> field;
  for (int r = 0; r < 3; ++r) {
    const nlohmann::json& row = rows[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 4) throw ParseError(origin, 0, "error_model.surface fields must be 3 rows of 4 numbers");
    for (int c = 0; c < 4; ++c) field(r, c) = finiteNumber(row[static_cast<std::size_t>(c)], origin, "error_model.surface");
  }
  return field;
}

}  // namespace

void addSurfaceErrorModel(nlohmann::json& fit_json, const SurfaceErrorModel& model) {
  if (model.empty() || !fit_json.contains("error_model") || !fit_json["error_model"].is_object()) return;
  nlohmann::json jackknife = nlohmann::json::array();
  for (const auto& field : model.jackknife) jackknife.push_back(fieldJson(field));
  nlohmann::json samples = nlohmann::json::array();
  for (Eigen::Index i = 0; i < model.samples.cols(); ++i) {
    nlohmann::json sample = {rounded(model.samples(0, i), 1e-3), rounded(model.samples(1, i), 1e-3),
                             rounded(model.samples(2, i), 1e-3),
                             std::isfinite(model.local2(i)) ? nlohmann::json(rounded(model.local2(i), 1e-4)) : nlohmann::json(nullptr)};
    samples.push_back(sample);
  }
  fit_json["error_model"]["surface"] = {
      {"about", "the map's error at a point from the two surfaces (docs/math.md): |u(x)|^2 + jackknife spread^2 + "
                "local^2, averaged about x; samples are [x, y, z, local^2]"},
      {"origin", vector3(model.origin)},
      {"field", fieldJson(model.field)},
      {"jackknife", jackknife},
      {"kernel", number(model.kernel)},
      {"tangential_only", model.tangential_only},
      {"samples", samples}};
}

SurfaceErrorModel surfaceErrorModelFromJson(const nlohmann::json& surface, const std::string& origin) {
  SurfaceErrorModel model;
  model.origin = vectorField(surface, "origin", origin);
  model.field = fieldFromJson(member(surface, "field", origin), origin);
  for (const nlohmann::json& field : member(surface, "jackknife", origin)) model.jackknife.push_back(fieldFromJson(field, origin));
  model.kernel = finiteNumber(member(surface, "kernel", origin), origin, "error_model.surface.kernel");
  if (!(model.kernel > 0.0)) throw ParseError(origin, 0, "error_model.surface.kernel must be positive");
  model.tangential_only = member(surface, "tangential_only", origin).get<bool>();
  const nlohmann::json& samples = member(surface, "samples", origin);
  const std::size_t width = 4;
  if (!samples.is_array() || samples.empty()) throw ParseError(origin, 0, "error_model.surface.samples must be a non-empty array");
  const auto n = static_cast<Eigen::Index>(samples.size());
  model.samples.resize(3, n);
  model.local2.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const nlohmann::json& sample = samples[static_cast<std::size_t>(i)];
    if (!sample.is_array() || sample.size() != width) {
      throw ParseError(origin, 0, fmt::format("error_model.surface.samples[{}] must hold {} numbers", i, width));
    }
    for (int r = 0; r < 3; ++r) model.samples(r, i) = finiteNumber(sample[static_cast<std::size_t>(r)], origin, "error_model.surface.samples");
    model.local2(i) = sample[3].is_null() ? std::numeric_limits<double>::quiet_NaN()
                                          : finiteNumber(sample[3], origin, "error_model.surface.samples");
  }
  return model;
}

SimilarityTransform readFitJson(const std::string& path) { return transformFromFitJson(parseJsonFile(path), path); }

BoneMapping readBoneMapping(const std::string& path) { return parseBoneMapping(readFile(path), path); }

BoneMapping parseBoneMapping(std::string_view text, const std::string& path) {
  const nlohmann::json fit = parseJsonInput(text, path);
  BoneMapping mapping;
  mapping.transform = transformFromFitJson(fit, path);
  mapping.model = pointModelFromFitJson(fit, mapping.transform, path);
  mapping.mirrored = mapping.model.mirrored();
  mapping.rms = fit.contains("rms") ? finiteNumber(fit["rms"], path, "rms") : std::numeric_limits<double>::quiet_NaN();
  if (!fit.contains("error_model") || fit["error_model"].is_null()) {
    // A transform without landmarks behind it (e.g. a known truth): no error prediction.
    mapping.fle = std::numeric_limits<double>::quiet_NaN();
    mapping.fiducials.count = 1;
    mapping.model.fiducials = mapping.fiducials;
    return mapping;
  }
  const nlohmann::json& model = member(fit, "error_model", path);
  const nlohmann::json& count = member(model, "landmarks", path);
  if (!count.is_number_integer() || count.get<long>() < 3) {
    throw ParseError(path, 0, "error_model.landmarks must be an integer >= 3");
  }
  mapping.fiducials.count = count.get<Eigen::Index>();
  mapping.fiducials.centroid = vectorField(model, "centroid", path);
  mapping.fiducials.variances = vectorField(model, "variances", path);
  const nlohmann::json& axes = member(model, "axes", path);
  if (!axes.is_array() || axes.size() != 3) throw ParseError(path, 0, "error_model.axes must be 3 rows of 3 numbers");
  for (int r = 0; r < 3; ++r) {
    const nlohmann::json& row = axes[static_cast<std::size_t>(r)];
    if (!row.is_array() || row.size() != 3) throw ParseError(path, 0, "error_model.axes must be 3 rows of 3 numbers");
    for (int c = 0; c < 3; ++c) {
      mapping.fiducials.axes(r, c) = finiteNumber(row[static_cast<std::size_t>(c)], path, "error_model.axes");
    }
  }
  const nlohmann::json& fle = member(model, "fle", path);
  mapping.fle = fle.is_null() ? std::numeric_limits<double>::quiet_NaN() : finiteNumber(fle, path, "error_model.fle");
  if (model.contains("prediction_fle") && !model["prediction_fle"].is_null()) {
    mapping.error_fle = finiteNumber(model["prediction_fle"], path, "error_model.prediction_fle");
    if (!(mapping.error_fle >= 0.0)) throw ParseError(path, 0, "error_model.prediction_fle must not be negative");
    mapping.error_fle_source = model.contains("prediction_fle_source") && model["prediction_fle_source"].is_string()
                                   ? model["prediction_fle_source"].get<std::string>()
                                   : std::string("given");
  }
  if (model.contains("surface") && !model["surface"].is_null()) {
    mapping.surface_error = surfaceErrorModelFromJson(model["surface"], path);
  }
  mapping.model.fiducials = mapping.fiducials;
  return mapping;
}

PointModel readPointModel(const std::string& path) { return parsePointModel(readFile(path), path); }

PointModel parsePointModel(std::string_view text, const std::string& origin) {
  const nlohmann::json fit = parseJsonInput(text, origin);
  return pointModelFromFitJson(fit, transformFromFitJson(fit, origin), origin);
}

std::string formatFitJson(const FitResult& fit, const FitProvenance& provenance) {
  return formatFitJson(fitToJsonWithoutLandmarks(fit, provenance), fit);
}

}  // namespace osteoscale
