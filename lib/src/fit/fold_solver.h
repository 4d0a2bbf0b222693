#pragma once
// Eight leave-one-out folds at once on vector lanes (one AVX-512 step, or two AVX2 ones):
// each fold's moments downdated from the full set's, solved with the quaternion method of
// quaternion_solver.h (the same screens and adjugate eigenvector; Newton's iteration from
// the full set's warm start, where the scalar solver continues with Halley's after the
// first step), and its left-out point predicted. A lane that fails any screen is reported
// as such and is solved by the scalar path. Private to the fit module.

#include <cstddef>

namespace osteoscale::detail {

/// What every held-out fold of one landmark set shares (leave-one-out, about the full set's
/// centroid, where the first sums vanish): the full set's second sums and its solution.
struct HeldOutShared {
  double total = 0.0;         ///< W = sum w^2
  double sum_yx[9];           ///< W C, row-major
  double sum_xx[9];           ///< W S_xx, row-major
  double sum_yy_trace = 0.0;  ///< W sigma_y^2
  double near[9];             ///< the full set's proper rotation G (G M = R in Force mode), row-major
  bool force = false;         ///< reflect the source across `plane` (ReflectionMode::Force)
  int plane = 0;
  bool rigid = false;         ///< s = 1
  double min_ratio = 0.0;     ///< of the fast path's screens
  double tre_factor = 0.0;    ///< treFactorPerFre2 of the fold size N - 1
};

/// Folds per call of predictHeldOutAvx2.
constexpr int kHeldOutLanes = 8;

/// Eight left-out landmarks (lanes), relative to the full set's centroids.
struct HeldOutLanes {
  double x[3][kHeldOutLanes], y[3][kHeldOutLanes];
  double w2[kHeldOutLanes];  ///< w^2 > 0
};

/// Each lane's fold: all landmarks but its own, solved, and its own source point mapped.
struct HeldOutResults {
  double predicted[3][kHeldOutLanes];   ///< relative to the full set's target centroid
  double rms[kHeldOutLanes];            ///< of the fold's fit, from its moments
  double predicted_tre[kHeldOutLanes];  ///< predictTreFromFre of the fold's configuration at the lane's x
  bool ok[kHeldOutLanes];               ///< the fast path vouches for this lane
};

/// Returns false where this build or CPU has no AVX2/FMA (then nothing is written).
/// Also defined where there are no AVX2 kernels, and then always false.
bool predictHeldOutAvx2(const HeldOutShared& shared, const HeldOutLanes& in, HeldOutResults& out);

}  // namespace osteoscale::detail
