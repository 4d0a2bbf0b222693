#include "osteoscale/report.h"

#include "json_numbers.h"

namespace osteoscale {

namespace {

using report_detail::matrix3;
using report_detail::number;
using report_detail::vector3;

nlohmann::json transformJson(const SimilarityTransform& t) {
  return {{"scale", number(t.scale)}, {"rotation", matrix3(t.rotation)}, {"translation", vector3(t.translation)}};
}

}  // namespace

nlohmann::json fitToJson(const FitResult& fit, const FitProvenance& provenance) {
  nlohmann::json j;
  j["unit"] = "mm";
  j["source"] = provenance.source_file;
  j["target"] = provenance.target_file;
  j["mode"] = fitModeName(fit.options.mode);
  j["reflection"] = reflectionModeName(fit.options.reflection);
  j["scale"] = number(fit.transform.scale);
  j["rotation"] = matrix3(fit.transform.rotation);
  j["translation"] = vector3(fit.transform.translation);
  j["determinant"] = number(fit.determinant);
  j["mirrored"] = fit.mirrored;
  j["reflection_corrected"] = fit.reflection_corrected;
  j["mirror_plane"] = fit.mirror_plane ? nlohmann::json(mirrorPlaneName(*fit.mirror_plane)) : nlohmann::json(nullptr);
  j["singular_values"] = vector3(fit.singular_values);
  j["rms"] = number(fit.rms);
  j["helical_angles_deg"] = vector3(fit.helical_angles_deg);
  j["used_landmarks"] = fit.used_landmarks;
  j["inverse"] = transformJson(fit.inverse);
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
  nlohmann::json landmarks = nlohmann::json::array();
  for (const LandmarkResidual& r : fit.landmarks) {
    landmarks.push_back({{"name", r.name},
                         {"weight", number(r.weight)},
                         {"residual", vector3(r.residual)},
                         {"distance", number(r.distance)}});
  }
  j["landmarks"] = landmarks;
  j["unmatched"] = fit.unmatched;
  j["warnings"] = fit.warnings;
  return j;
}

}  // namespace osteoscale
