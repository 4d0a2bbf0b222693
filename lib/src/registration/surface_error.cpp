// The surface error model of a map (registration.h, surfaceErrorModel(); docs/math.md,
// "The error of the map at a mapped point").

#include "osteoscale/registration/registration.h"

#include "nearest_surface.h"

#include "osteoscale/core/error.h"
#include "osteoscale/core/statistics.h"

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <limits>

namespace osteoscale {

namespace {

using registration_detail::NearestSurface;
using registration_detail::strideSample;

/// Where each sample lands and how far off the subject's surface, along its normal there.
struct Landing {
  Eigen::Matrix3Xd normals;
  Eigen::VectorXd delta;  ///< signed, mm
  std::vector<bool> paired;
};

Landing land(const Eigen::Matrix3Xd& samples, const PointMap& map, const NearestSurface& target) {
  const Eigen::Matrix3Xd mapped = map(samples);
  Landing landing;
  const Eigen::Index n = samples.cols();
  landing.normals.resize(3, n);
  landing.delta.resize(n);
  std::vector<double> distances(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Index face = -1;
    const Eigen::Vector3d y = mapped.col(i);
    const Eigen::Vector3d c = target.closest(y, &face);
    Eigen::Vector3d normal = face >= 0 ? target.faceNormal(face) : Eigen::Vector3d::Zero();
    if (normal.squaredNorm() == 0.0) normal = (c - y).normalized();
    landing.normals.col(i) = normal;
    landing.delta(i) = normal.dot(c - y);
    distances[static_cast<std::size_t>(i)] = (c - y).norm();
  }
  // The farthest 10 % have no partner (a cut shaft, a scan's hole), as the refinement trims.
  std::vector<double> sorted = distances;
  std::sort(sorted.begin(), sorted.end());
  const double cut = sorted[static_cast<std::size_t>(0.9 * static_cast<double>(sorted.size() - 1))];
  landing.paired.resize(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) landing.paired[static_cast<std::size_t>(i)] = distances[static_cast<std::size_t>(i)] <= cut;
  return landing;
}

/// The rows n_i^T [ (x_i - o)^T 1 ] (x) I of the field's 12 unknowns: n_i . u(x_i).
Eigen::MatrixXd fieldDesign(const Eigen::Matrix3Xd& samples, const Eigen::Vector3d& origin, const Eigen::Matrix3Xd& normals) {
  Eigen::MatrixXd design(samples.cols(), 12);
  for (Eigen::Index i = 0; i < samples.cols(); ++i) {
    const Eigen::Vector3d offset = samples.col(i) - origin;
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) design(i, 4 * r + k) = normals(r, i) * offset(k);
      design(i, 4 * r + 3) = normals(r, i);
    }
  }
  return design;
}

Eigen::Matrix<double, 3, 4> solveField(const Eigen::MatrixXd& design, const Eigen::VectorXd& delta,
                                       const std::vector<bool>& used) {
  Eigen::MatrixXd a = design;
  Eigen::VectorXd b = delta;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    if (!used[static_cast<std::size_t>(i)]) a.row(i).setZero(), b(i) = 0.0;
  }
  const Eigen::VectorXd solution = a.colPivHouseholderQr().solve(b);
  Eigen::Matrix<double, 3, 4> field;
  for (int r = 0; r < 3; ++r) field.row(r) = solution.segment<4>(4 * r).transpose();
  return field;
}

Eigen::VectorXd flatten(const Eigen::Matrix<double, 3, 4>& field) {
  Eigen::VectorXd u(12);
  for (int r = 0; r < 3; ++r) u.segment<4>(4 * r) = field.row(r).transpose();
  return u;
}

/// The field, fitted robustly: a sample whose residual is beyond 2.5 robust standard
/// deviations (a local bump, which no smooth field follows) is left out, twice over.
struct FieldFit {
  Eigen::Matrix<double, 3, 4> field;
  std::vector<bool> used;
  Eigen::VectorXd residual;
};

FieldFit fitField(const Eigen::MatrixXd& design, const Eigen::VectorXd& delta, const std::vector<bool>& paired) {
  FieldFit fit;
  fit.used = paired;
  for (int pass = 0; pass < 3; ++pass) {
    fit.field = solveField(design, delta, fit.used);
    fit.residual = delta - design * flatten(fit.field);
    if (pass == 2) break;
    std::vector<double> magnitudes;
    for (Eigen::Index i = 0; i < delta.size(); ++i) {
      if (paired[static_cast<std::size_t>(i)]) magnitudes.push_back(std::abs(fit.residual(i)));
    }
    const double cut = 2.5 * 1.4826 * median(magnitudes);
    for (Eigen::Index i = 0; i < delta.size(); ++i) {
      fit.used[static_cast<std::size_t>(i)] = paired[static_cast<std::size_t>(i)] && std::abs(fit.residual(i)) <= cut;
    }
  }
  return fit;
}

/// Patches of the surface: each sample goes to the nearest of @p count seeds spread by
/// farthest-point sampling, so that a patch is a compact piece of the bone.
std::vector<int> surfacePatches(const Eigen::Matrix3Xd& samples, int count) {
  std::vector<Eigen::Index> seeds{0};
  Eigen::VectorXd nearest = (samples.colwise() - samples.col(0)).colwise().squaredNorm().transpose();
  std::vector<int> patch(static_cast<std::size_t>(samples.cols()), 0);
  while (static_cast<int>(seeds.size()) < count) {
    Eigen::Index far = 0;
    nearest.maxCoeff(&far);
    const Eigen::VectorXd d = (samples.colwise() - samples.col(far)).colwise().squaredNorm().transpose();
    for (Eigen::Index i = 0; i < samples.cols(); ++i) {
      if (d(i) < nearest(i)) nearest(i) = d(i), patch[static_cast<std::size_t>(i)] = static_cast<int>(seeds.size());
    }
    seeds.push_back(far);
  }
  return patch;
}

double surfaceArea(const TriangleMesh& mesh) {
  double area = 0.0;
  for (Eigen::Index f = 0; f < mesh.faceCount(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.faces(0, f));
    area += 0.5 * (mesh.vertices.col(mesh.faces(1, f)) - a).cross(mesh.vertices.col(mesh.faces(2, f)) - a).norm();
  }
  return area;
}

}  // namespace

SurfaceErrorModel surfaceErrorModel(const PointMap& map, const TriangleMesh& source, const TriangleMesh& target,
                                    const PointMap* surface_spline, const SurfaceErrorOptions& options) {
  if (source.faceCount() == 0 || target.faceCount() == 0) {
    throw InvalidArgumentError("the surface error model needs both meshes with faces");
  }
  const NearestSurface target_surface(target);
  SurfaceErrorModel model;
  const std::vector<Eigen::Index> picked = strideSample(source.vertexCount(), options.samples);
  model.samples.resize(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t k = 0; k < picked.size(); ++k) model.samples.col(static_cast<Eigen::Index>(k)) = source.vertices.col(picked[k]);
  model.origin = model.samples.rowwise().mean();
  // The neighbourhood: 5 mm, the scale of a local shape difference, or the samples'
  // spacing on a coarse mesh, so that every point has a few samples around it.
  model.kernel = std::max(options.kernel, std::sqrt(surfaceArea(source) / static_cast<double>(picked.size())));

  const Landing landing = land(model.samples, map, target_surface);
  const Eigen::MatrixXd design = fieldDesign(model.samples, model.origin, landing.normals);
  const FieldFit fit = fitField(design, landing.delta, landing.paired);
  model.field = fit.field;
  const std::vector<int> patch = surfacePatches(model.samples, options.patches);
  for (int p = 0; p < options.patches; ++p) {
    std::vector<bool> used = fit.used;
    for (std::size_t i = 0; i < used.size(); ++i) used[i] = used[i] && patch[i] != p;
    model.jackknife.push_back(solveField(design, landing.delta, used));
  }
  model.local2.resize(model.samples.cols());
  if (surface_spline == nullptr) {
    for (Eigen::Index i = 0; i < model.samples.cols(); ++i) {
      model.local2(i) = landing.paired[static_cast<std::size_t>(i)] ? fit.residual(i) * fit.residual(i)
                                                                    : std::numeric_limits<double>::quiet_NaN();
    }
    return model;
  }
  // tps-surface: the spline d(x) = spline(x) - start(x) was meant to cancel the start's
  // error -u(x) along the normal. What it leaves is its own normal disagreement, and along
  // the surface d - u: the start's sliding, and any the spline's closest-point pairs add.
  model.tangential_only = true;
  const Eigen::Matrix3Xd start = map(model.samples);
  const Eigen::Matrix3Xd spline_points = (*surface_spline)(model.samples);
  const Landing spline = land(model.samples, *surface_spline, target_surface);
  for (Eigen::Index i = 0; i < model.samples.cols(); ++i) {
    if (!spline.paired[static_cast<std::size_t>(i)]) {
      model.local2(i) = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    const Eigen::Vector3d n = landing.normals.col(i);
    const Eigen::Vector3d u = model.field.leftCols<3>() * (model.samples.col(i) - model.origin) + model.field.col(3);
    Eigen::Vector3d sliding = spline_points.col(i) - start.col(i) - u;
    sliding -= sliding.dot(n) * n;
    model.local2(i) = spline.delta(i) * spline.delta(i) + sliding.squaredNorm();
  }
  model.field.setZero();  // it is in the local term now
  return model;
}

}  // namespace osteoscale
