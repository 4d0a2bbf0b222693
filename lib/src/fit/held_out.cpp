// Leave-one-out's folds in O(1) each (notes/math.md): the full set's sums less one
// landmark's terms, solved eight folds at a time on vector lanes.

#include "osteoscale/error_prediction.h"
#include "osteoscale/fit.h"

#include "fold_solver.h"
#include "quaternion_solver.h"

#include <algorithm>

namespace osteoscale {

CentredMoments downdatedMoments(const CentredMoments& full, const Eigen::Vector3d& x, const Eigen::Vector3d& y,
                                double w2) {
  // About the full centroid the first sums vanish and the second sums are W times the
  // centred moments, so xbar' = -w^2 x / W' and C' = S_yx/W' - a y x^T with
  // a = (w^2/W')(1 + w^2/W'); the same for both scatters. Entry by entry.
  CentredMoments m;
  m.count = full.count - 1;
  m.total_weight = full.total_weight - w2;
  const double inv = 1.0 / m.total_weight;
  const double f = w2 * inv;
  const double a = f * (1.0 + f);
  const double scale = full.total_weight * inv;  // W / W'
  m.source_mean = -f * x;
  m.target_mean = -f * y;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m.cross_dispersion(r, c) = full.cross_dispersion(r, c) * scale - a * y(r) * x(c);
      m.source_scatter(r, c) = full.source_scatter(r, c) * scale - a * x(r) * x(c);
      m.target_scatter(r, c) = full.target_scatter(r, c) * scale - a * y(r) * y(c);
    }
  }
  return m;
}

void predictHeldOut(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                    const CentredMoments& full, const MomentSolution& near, const FitOptions& options,
                    const Eigen::Index* columns, std::size_t count, HeldOutPrediction* predictions) {
  for (std::size_t k = 0; k < count; ++k) predictions[k].solved = false;
  // The lanes run the fast path's Forbid and Force cases; the rest is solved fold by fold.
  if (count == 0 || options.solver != RotationSolver::Fast || options.reflection == ReflectionMode::Allow) return;
  detail::HeldOutShared shared;
  shared.total = full.total_weight;
  shared.force = options.reflection == ReflectionMode::Force;
  shared.plane = static_cast<int>(options.mirror_plane);
  shared.rigid = options.mode == FitMode::Rigid;
  shared.min_ratio = std::max(detail::kFastPathMinRatio, 1e3 * options.degeneracy_tolerance);
  shared.tre_factor = treFactorPerFre2(full.count - 1, options.mode);
  // The near solution's proper rotation G (G M = R in Force mode): tr(G^T C') starts each
  // fold's Newton iteration, within O(1/n^2) of its root.
  const Eigen::Matrix3d& R = near.transform.rotation;
  const Eigen::Matrix3d G = shared.force ? Eigen::Matrix3d(R * reflectionMatrix(options.mirror_plane)) : R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      shared.sum_yx[3 * r + c] = full.total_weight * full.cross_dispersion(r, c);
      shared.sum_xx[3 * r + c] = full.total_weight * full.source_scatter(r, c);
      shared.near[3 * r + c] = G(r, c);
    }
  }
  shared.sum_yy_trace = full.total_weight * full.target_scatter.trace();

  detail::HeldOutLanes lanes;
  detail::HeldOutResults results;
  constexpr std::size_t kLanes = detail::kHeldOutLanes;
  for (std::size_t start = 0; start < count; start += kLanes) {
    for (std::size_t lane = 0; lane < kLanes; ++lane) {
      // Past the end, the last fold again (its answer is ignored).
      const Eigen::Index j = columns[std::min(start + lane, count - 1)];
      for (int r = 0; r < 3; ++r) {
        lanes.x[r][lane] = source(r, j) - full.source_mean(r);
        lanes.y[r][lane] = target(r, j) - full.target_mean(r);
      }
      lanes.w2[lane] = weights(j) * weights(j);
    }
    if (!detail::predictHeldOutAvx2(shared, lanes, results)) return;  // no AVX2: fold by fold
    for (std::size_t lane = 0; lane < kLanes && start + lane < count; ++lane) {
      if (!results.ok[lane]) continue;
      HeldOutPrediction& prediction = predictions[start + lane];
      prediction.solved = true;
      prediction.mirrored = shared.force;
      for (int r = 0; r < 3; ++r) prediction.predicted(r) = results.predicted[r][lane] + full.target_mean(r);
      prediction.rms = results.rms[lane];
      prediction.predicted_tre = results.predicted_tre[lane];
    }
  }
}

}  // namespace osteoscale
