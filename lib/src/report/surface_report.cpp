// A surface refinement in a fit's outputs (docs/registration.md): its distances, its
// handedness candidates and each landmark's discrepancy, as JSON and as the text `fit`
// prints.

#include "report/json_documents.h"

#include "json_numbers.h"

#include <fmt/format.h>

namespace osteoscale {

nlohmann::json surfaceDistanceJson(const SurfaceDistance& d) {
  nlohmann::json json = {{"mean", d.mean}, {"rms", d.rms}, {"p95", d.p95}, {"max", d.max}};
  if (d.sampled()) json["sampled"] = {{"measured_vertices", d.measured}, {"vertices", d.vertices}};
  return json;
}

void addSurfaceRefinement(nlohmann::json& fit_json, const SurfaceRefinement& refinement) {
  nlohmann::json surface = {{"before", surfaceDistanceJson(refinement.before)},
                            {"after", surfaceDistanceJson(refinement.after)},
                            {"iterations", refinement.iterations},
                            {"converged", refinement.converged},
                            {"inlier_fraction", refinement.inlier_fraction},
                            {"landmark_fit",
                             {{"scale", refinement.landmark_fit.transform.scale}, {"rms", refinement.landmark_fit.rms}}}};
  if (refinement.proper_mean_distance) surface["proper_mean"] = *refinement.proper_mean_distance;
  if (refinement.mirror_mean_distance) surface["mirror_mean"] = *refinement.mirror_mean_distance;
  if (refinement.stopped_coarse) surface["stopped_coarse"] = std::string(handednessName(*refinement.stopped_coarse));
  fit_json["surface"] = surface;
  if (!fit_json.contains("landmarks")) return;
  nlohmann::json& landmarks = fit_json["landmarks"];
  for (std::size_t i = 0; i < landmarks.size() && i < refinement.discrepancy.size(); ++i) {
    landmarks[i]["surface_discrepancy"] = report_detail::number(refinement.discrepancy[i]);
    landmarks[i]["inconsistent"] = static_cast<bool>(refinement.inconsistent[i]);
  }
}

std::string formatSurfaceRefinement(const SurfaceRefinement& r) {
  std::string out = fmt::format(
      "surface  refined: symmetric distance mean {:.3f} mm (rms {:.3f}, p95 {:.3f}, max {:.3f}) after, {:.3f} mm "
      "(rms {:.3f}, p95 {:.3f}, max {:.3f}) from the landmarks alone\n",
      r.after.mean, r.after.rms, r.after.p95, r.after.max, r.before.mean, r.before.rms, r.before.p95, r.before.max);
  if (r.after.sampled()) {
    out += fmt::format("         exact distances from {} of the meshes' {} vertices, an even sample in space (meshes "
                       "over {} vertices)\n",
                       r.after.measured, r.after.vertices, kExactDistanceVertices);
  }
  out += fmt::format("         {} iterations, {}, {:.0f} % of the closest-point pairs kept\n", r.iterations,
                     r.converged ? "converged" : "not converged", 100.0 * r.inlier_fraction);
  if (r.proper_mean_distance && r.mirror_mean_distance) {
    out += fmt::format("         handedness by the surfaces: proper {:.3f} mm, mirror {:.3f} mm: {} kept\n",
                       *r.proper_mean_distance, *r.mirror_mean_distance, r.fit.mirrored ? "mirror" : "proper");
    if (r.stopped_coarse) {
      out += fmt::format("         (the {} candidate was not refined past the coarse levels: its trimmed RMS there was "
                         "over {:g} x the other's)\n",
                         handednessName(*r.stopped_coarse), kDecisiveRatio);
    }
  }
  for (std::size_t i = 0; i < r.discrepancy.size(); ++i) {
    out += fmt::format("         {:<24} {:8.3f} mm from the refined fit{}\n", r.fit.landmarkName(static_cast<Eigen::Index>(i)),
                       r.discrepancy[i], r.inconsistent[i] ? "  INCONSISTENT: re-pick it, or give it weight 0" : "");
  }
  return out;
}

}  // namespace osteoscale
