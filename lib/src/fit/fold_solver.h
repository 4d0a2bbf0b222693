#pragma once
// Four nearby 3 x 3 problems (leave-one-out folds) solved at once on AVX2 lanes, with the
// quaternion method of quaternion_solver.h: the same screens, the same Newton iteration,
// the same adjugate eigenvector. A lane that fails any screen is reported as such and is
// solved by the scalar path. Private to the fit module.

#include <cstddef>

namespace osteoscale::detail {

/// Structure of arrays, one entry per fold (lane).
struct FoldLanes {
  double C[9][4];        ///< cross-dispersion (source already reflected in Force mode), row-major
  double sx2[4];         ///< sigma_x^2
  double sy2[4];         ///< sigma_y^2
  double source_mean_norm2[4], target_mean_norm2[4];  ///< |xbar|^2, |ybar|^2 (coincidence test)
  double near_trace[4];  ///< tr(G^T C) for the full set's rotation G: Newton's warm start
};

struct FoldSolutions {
  double R[9][4];        ///< best proper rotation for C, row-major
  double trace_rc[4];    ///< tr(R^T C)
  double det[4];         ///< det C (eq. 24: negative when the best proper rotation is a correction)
  bool ok[4];            ///< the fast path vouches for this lane
};

/// Returns false where this build or CPU has no AVX2/FMA (then nothing is written).
bool solveFoldsAvx2(const FoldLanes& in, double min_ratio, FoldSolutions& out);

}  // namespace osteoscale::detail
