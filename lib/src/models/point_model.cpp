// One value type for every model of the specimen -> subject map (docs/models.md): how it
// maps points and what its noise adds at a point. Its JSON is the report's
// (src/report/model_json.cpp).

#include "osteoscale/models/models.h"
#include "osteoscale/fit/error_prediction.h"

#include "osteoscale/core/error.h"

#include "linear_smoothers.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

namespace osteoscale {

namespace {

constexpr const char* kNames[] = {"similarity", "affine", "tps", "tps-surface"};

/// The spline's kernel part at @p x: sum_k coefficient_k |x - c_k|.
Eigen::Vector3d kernelPart(const PointModel& m, const Eigen::Vector3d& x) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (Eigen::Index k = 0; k < m.centres.cols(); ++k) sum += m.coefficients.col(k) * (x - m.centres.col(k)).norm();
  return sum;
}

/// Maps columns [begin, end) of @p x into @p out. The spline's centres and coefficients
/// are laid out one coordinate per array, so that the loop over centres is contiguous
/// and the compiler vectorises it (the square roots included, under -fno-math-errno).
void mapRange(const PointModel& m, const Eigen::Matrix3Xd& x, Eigen::Matrix3Xd& out, Eigen::Index begin,
              Eigen::Index end) {
  const Eigen::Matrix3d linear = m.affine.leftCols<3>();
  const Eigen::Vector3d shift = m.affine.col(3);
  const Eigen::Index k_count = m.kind == ModelKind::Affine ? 0 : m.centres.cols();
  // An affine map has no centres: a row of an empty matrix would offset a null pointer.
  Eigen::VectorXd cx, cy, cz, ax, ay, az;
  if (k_count > 0) {
    cx = m.centres.row(0).head(k_count).transpose();
    cy = m.centres.row(1).head(k_count).transpose();
    cz = m.centres.row(2).head(k_count).transpose();
    ax = m.coefficients.row(0).head(k_count).transpose();
    ay = m.coefficients.row(1).head(k_count).transpose();
    az = m.coefficients.row(2).head(k_count).transpose();
  }
  const double *px_c = cx.data(), *py_c = cy.data(), *pz_c = cz.data();
  const double *pa = ax.data(), *pb = ay.data(), *pc = az.data();
  for (Eigen::Index i = begin; i < end; ++i) {
    const double px = x(0, i), py = x(1, i), pz = x(2, i);
    double sx = 0.0, sy = 0.0, sz = 0.0;
    // A reduction the compiler may reorder into vector lanes (-fopenmp-simd: no runtime).
#pragma omp simd reduction(+ : sx, sy, sz)
    for (Eigen::Index k = 0; k < k_count; ++k) {
      const double dx = px - px_c[k], dy = py - py_c[k], dz = pz - pz_c[k];
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
      sx += pa[k] * r;
      sy += pb[k] * r;
      sz += pc[k] * r;
    }
    out.col(i) = linear * x.col(i) + shift + Eigen::Vector3d(sx, sy, sz);
  }
}

}  // namespace

std::string_view modelKindName(ModelKind kind) noexcept { return kNames[static_cast<int>(kind)]; }

ModelKind parseModelKind(std::string_view text) {
  for (int k = 0; k < 4; ++k) {
    if (text == kNames[k]) return static_cast<ModelKind>(k);
  }
  throw InvalidArgumentError(fmt::format("unknown model '{}': give similarity, affine, tps, tps-surface or auto", text));
}

PointModel PointModel::fromSimilarity(const FitResult& fit) {
  PointModel m;
  m.kind = ModelKind::Similarity;
  m.similarity = fit.transform;
  m.fiducials = FiducialConfiguration::fromSourceMoments(fit.moments);
  m.affine.leftCols<3>() = fit.transform.scale * fit.transform.rotation;
  m.affine.col(3) = fit.transform.translation;
  return m;
}

Eigen::Vector3d PointModel::apply(const Eigen::Vector3d& x) const {
  if (kind == ModelKind::Similarity) return similarity.apply(x);
  Eigen::Vector3d y = affine.leftCols<3>() * x + affine.col(3);
  if (kind != ModelKind::Affine) y += kernelPart(*this, x);
  return y;
}

Eigen::Matrix3Xd PointModel::apply(const Eigen::Matrix3Xd& x) const {
  if (kind == ModelKind::Similarity) return similarity.apply(x);
  Eigen::Matrix3Xd out(3, x.cols());
  if (kind == ModelKind::Affine || centres.cols() * x.cols() < 1000000) {
    mapRange(*this, x, out, 0, x.cols());
    return out;
  }
  // A spline over a whole mesh: O(points x centres), on every core.
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> threads;
  const Eigen::Index chunk = (x.cols() + cores - 1) / cores;
  for (unsigned c = 1; c < cores; ++c) {
    const Eigen::Index begin = std::min<Eigen::Index>(x.cols(), c * chunk);
    const Eigen::Index end = std::min<Eigen::Index>(x.cols(), begin + chunk);
    threads.emplace_back([&, begin, end] { mapRange(*this, x, out, begin, end); });
  }
  mapRange(*this, x, out, 0, std::min<Eigen::Index>(x.cols(), chunk));
  for (std::thread& t : threads) t.join();
  return out;
}

Eigen::Matrix3d PointModel::linearPart() const {
  if (kind == ModelKind::Similarity) return similarity.scale * similarity.rotation;
  return affine.leftCols<3>();
}

double PointModel::treFactor2(const Eigen::Vector3d& x) const {
  switch (kind) {
    case ModelKind::Similarity: {
      const double factor = fiducials.predictTre(x, 1.0);
      return factor * factor;
    }
    case ModelKind::TpsSurface:
      return 0.0;
    case ModelKind::Affine:
    case ModelKind::Tps: {
      if (influence.size() == 0) return std::numeric_limits<double>::quiet_NaN();
      const Eigen::Index kernels = kind == ModelKind::Tps ? centres.cols() : 0;
      Eigen::VectorXd basis(kernels + 4);
      for (Eigen::Index k = 0; k < kernels; ++k) basis(k) = (x - centres.col(k)).norm();
      basis.segment<3>(kernels) = x;
      basis(kernels + 3) = 1.0;
      const Eigen::VectorXd h = influence.transpose() * basis;  // the weight of each driving target in T(x)
      return h.cwiseAbs2().dot(noise);
    }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

void PointModel::restoreInfluence() {
  if (kind != ModelKind::Affine && kind != ModelKind::Tps) return;
  const models_detail::DrivingSet set = models_detail::drivingSet(centres, centres, noise);
  influence = kind == ModelKind::Affine ? models_detail::affineMapOnly(set).influence
                                        : models_detail::splineSmoother(set, lambda).influence;
}

}  // namespace osteoscale
