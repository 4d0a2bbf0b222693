#include "osteoscale/report/report.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <iterator>

namespace osteoscale {

std::string formatFitSummary(const FitResult& fit, const FitProvenance& provenance) {
  std::string out;
  auto line = [&out](const std::string& text) {
    out += text;
    out += '\n';
  };
  if (!provenance.source_file.empty()) line(fmt::format("source   {}", provenance.source_file));
  if (!provenance.target_file.empty()) line(fmt::format("target   {}", provenance.target_file));
  line(fmt::format("fit      {} fit, reflection {}, {} landmarks with weight > 0 (all lengths in mm)",
                   fitModeName(fit.options.mode), reflectionModeName(fit.options.reflection), fit.usedLandmarks()));
  line(fmt::format("scale    s = {:.9g}", fit.transform.scale));
  const Eigen::Matrix3d& R = fit.transform.rotation;
  for (int r = 0; r < 3; ++r) {
    line(fmt::format("{}[{:12.9f} {:12.9f} {:12.9f}]", r == 0 ? "R        " : "         ", R(r, 0), R(r, 1),
                     R(r, 2)));
  }
  std::string kind = fit.mirrored ? "mirror" : "proper rotation";
  if (fit.mirror_plane) kind += fmt::format(", R = R_p M with M the reflection across {} = 0", mirrorPlaneName(*fit.mirror_plane));
  line(fmt::format("det R    {:+.6f} ({})", fit.transform.determinant(), kind));
  const Eigen::Vector3d& v = fit.transform.translation;
  line(fmt::format("v        ({:.6g}, {:.6g}, {:.6g}) mm", v.x(), v.y(), v.z()));
  const Eigen::Vector3d& h = fit.helical_angles_deg;
  line(fmt::format("helical  ({:.4f}, {:.4f}, {:.4f}) deg, |theta| = {:.4f} deg{}", h.x(), h.y(), h.z(), h.norm(),
                   fit.mirrored ? " (of R_p)" : ""));
  const Eigen::Vector3d sv = fit.singularValues();
  line(fmt::format("sigma(C) {:.6g}, {:.6g}, {:.6g}", sv(0), sv(1), sv(2)));
  line(fmt::format("eq. 24   correction {}", fit.reflection_corrected ? "APPLIED" : "not needed"));
  if (fit.handedness) {
    const HandednessDecision& hd = *fit.handedness;
    line(fmt::format("handed   {} chosen: best proper RMS {:.4g} mm, best mirrored RMS {:.4g} mm, margin {:.4g} mm",
                     hd.mirror_chosen ? "mirror" : "proper", hd.proper_rms, hd.mirror_rms, hd.margin()));
  }
  line(fmt::format("RMS      {:.6g} mm", fit.rms));
  std::size_t width = 8;
  for (Eigen::Index i = 0; i < fit.landmarkCount(); ++i) width = std::max(width, fit.landmarkName(i).size());
  line(fmt::format("  {:<{}}  {:>8} {:>10} {:>10} {:>10} {:>10}", "landmark", width, "weight", "dx", "dy", "dz",
                   "distance"));
  for (Eigen::Index i = 0; i < fit.landmarkCount(); ++i) {
    const LandmarkResidual r = fit.landmark(i);
    // Formatted straight into the text: a fit may have 10^6 rows.
    fmt::format_to(std::back_inserter(out), "  {:<{}}  {:8.4g} {:10.4f} {:10.4f} {:10.4f} {:10.4f}{}\n", r.name, width,
                   r.weight, r.residual.x(), r.residual.y(), r.residual.z(), r.distance,
                   r.weight > 0.0 ? "" : "  (missing: predicted, not fitted)");
  }
  if (!fit.unmatched.empty()) line(fmt::format("unmatched (left out): {}", fmt::join(fit.unmatched, ", ")));
  for (const Warning& warning : fit.warnings) line("warning: " + warning.message);
  return out;
}

}  // namespace osteoscale
