// Which shell of a multi-shell subject mesh a bone's fit is about (registration.h,
// nearestShell(); docs/registration.md, "Meshes of several shells").

#include "osteoscale/registration/registration.h"

#include "nearest_surface.h"

#include <fmt/format.h>

#include <limits>

namespace osteoscale {

std::optional<ShellChoice> nearestShell(const TriangleMesh& source, const TriangleMesh& target, const PointMap& map) {
  std::vector<TriangleMesh> shells = significantShells(target);
  const std::size_t candidates = shells.size();
  if (candidates < 2) return std::nullopt;
  const std::vector<Eigen::Index> picked = registration_detail::strideSample(source.vertexCount(), 500);
  Eigen::Matrix3Xd samples(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) samples.col(static_cast<Eigen::Index>(k)) = source.vertices.col(picked[k]);
  const Eigen::Matrix3Xd mapped = map(samples);
  ShellChoice choice;
  choice.count = candidates;
  choice.mean_distance = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < shells.size(); ++k) {
    const registration_detail::NearestSurface surface(shells[k]);
    double sum = 0.0;
    for (Eigen::Index i = 0; i < mapped.cols(); ++i) {
      sum += (surface.exactClosest(mapped.col(i)) - mapped.col(i)).norm();
    }
    const double mean = sum / static_cast<double>(mapped.cols());
    if (mean < choice.mean_distance) choice.mean_distance = mean, choice.index = k;
  }
  choice.mesh = std::move(shells[choice.index]);
  choice.description = fmt::format(
      "'{}' holds {} shells of 1 % of its faces or more; the fit uses shell {} ({} of its {} faces), the one the "
      "specimen lies on (mean distance {:.2f} mm)",
      target.origin, candidates, choice.index + 1, choice.mesh.faceCount(), target.faceCount(), choice.mean_distance);
  return choice;
}

}  // namespace osteoscale
