// The quaternion solver of quaternion_solver.cpp on four lanes at once. The arithmetic is
// written with the GNU vector operators on __m256d (+ - * /), so it reads like the scalar
// version it mirrors; see that file for the derivations. Only intrinsics are used here,
// so no AVX2 code can leak into other translation units.

#include "fold_solver.h"

#if defined(OSTEOSCALE_AVX2_KERNELS)

#include "sum_kernels.h"

#include <immintrin.h>

#include <limits>

#define OSTEOSCALE_AVX2 __attribute__((target("avx2,fma")))

namespace osteoscale::detail {

namespace {

using V = __m256d;

OSTEOSCALE_AVX2 inline V load(const double (&a)[4]) { return _mm256_loadu_pd(a); }
OSTEOSCALE_AVX2 inline V splat(double x) { return _mm256_set1_pd(x); }
OSTEOSCALE_AVX2 inline V absv(V a) { return _mm256_andnot_pd(_mm256_set1_pd(-0.0), a); }
OSTEOSCALE_AVX2 inline V ge(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GE_OQ); }
OSTEOSCALE_AVX2 inline V gt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
OSTEOSCALE_AVX2 inline V le(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
OSTEOSCALE_AVX2 inline V select(V mask, V a, V b) { return _mm256_blendv_pd(b, a, mask); }

/// M = N - lambda I (symmetric) and its 2 x 2 minors of rows 2-3 (t) and rows 0-1 (u).
struct Minors {
  V m00, m01, m02, m03, m11, m12, m13, m22, m23, m33;
  V t01, t02, t03, t12, t13, t23;
  V u01, u02, u03, u12, u13, u23;
};

/// Column k of adj(M), as in quaternion_solver.cpp (its diagonal entry is d_k there).
OSTEOSCALE_AVX2 inline void adjugateColumn(const Minors& a, int k, V* q) {
  switch (k) {
    case 0:
      q[0] = a.m11 * a.t23 - a.m12 * a.t13 + a.m13 * a.t12, q[1] = -a.m01 * a.t23 + a.m02 * a.t13 - a.m03 * a.t12,
      q[2] = a.m01 * a.t13 - a.m11 * a.t03 + a.m13 * a.t01, q[3] = -a.m01 * a.t12 + a.m11 * a.t02 - a.m12 * a.t01;
      return;
    case 1:
      q[0] = -a.m01 * a.t23 + a.m12 * a.t03 - a.m13 * a.t02, q[1] = a.m00 * a.t23 - a.m02 * a.t03 + a.m03 * a.t02,
      q[2] = -a.m00 * a.t13 + a.m01 * a.t03 - a.m03 * a.t01, q[3] = a.m00 * a.t12 - a.m01 * a.t02 + a.m02 * a.t01;
      return;
    case 2:
      q[0] = a.m13 * a.u23 - a.m23 * a.u13 + a.m33 * a.u12, q[1] = -a.m03 * a.u23 + a.m23 * a.u03 - a.m33 * a.u02,
      q[2] = a.m03 * a.u13 - a.m13 * a.u03 + a.m33 * a.u01, q[3] = -a.m03 * a.u12 + a.m13 * a.u02 - a.m23 * a.u01;
      return;
    default:
      q[0] = -a.m12 * a.u23 + a.m22 * a.u13 - a.m23 * a.u12, q[1] = a.m02 * a.u23 - a.m22 * a.u03 + a.m23 * a.u02,
      q[2] = -a.m02 * a.u13 + a.m12 * a.u03 - a.m23 * a.u01, q[3] = a.m02 * a.u12 - a.m12 * a.u02 + a.m22 * a.u01;
      return;
  }
}

/// Four 3 x 3 problems, one per lane.
struct LaneProblem {
  V C[9];                ///< cross-dispersion (source already reflected in Force mode), row-major
  V sx2, sy2;            ///< sigma_x^2, sigma_y^2
  V source_mean_norm2, target_mean_norm2;  ///< |xbar|^2, |ybar|^2 (coincidence test)
  V near_trace;          ///< tr(G^T C) for a nearby rotation G: Newton's warm start
};

struct LaneSolution {
  V R[9];      ///< best proper rotation for C, row-major
  V trace_rc;  ///< tr(R^T C)
  V ok;        ///< all ones where the fast path vouches for the lane
};

OSTEOSCALE_AVX2 inline void solveLanes(const LaneProblem& in, double min_ratio, LaneSolution& out) {
  const double eps = std::numeric_limits<double>::epsilon();
  const V* C = in.C;
  const V sx2 = in.sx2, sy2 = in.sy2;
  const V zero = _mm256_setzero_pd();

  // Coincident points (quaternion_solver's caller: coincident()) and the sigma2/sigma1 screen.
  const double coincidence = 64.0 * eps * 64.0 * eps;
  V ok = _mm256_and_pd(gt(sx2, splat(coincidence) * in.source_mean_norm2),
                       gt(sy2, splat(coincidence) * in.target_mean_norm2));
  ok = _mm256_and_pd(ok, _mm256_and_pd(gt(sx2, zero), gt(sy2, zero)));
  const V k00 = C[4] * C[8] - C[5] * C[7], k01 = C[5] * C[6] - C[3] * C[8], k02 = C[3] * C[7] - C[4] * C[6];
  const V k10 = C[2] * C[7] - C[1] * C[8], k11 = C[0] * C[8] - C[2] * C[6], k12 = C[1] * C[6] - C[0] * C[7];
  const V k20 = C[1] * C[5] - C[2] * C[4], k21 = C[2] * C[3] - C[0] * C[5], k22 = C[0] * C[4] - C[1] * C[3];
  V f2 = zero;
  for (int k = 0; k < 9; ++k) f2 = f2 + C[k] * C[k];
  const V cof2 = k00 * k00 + k01 * k01 + k02 * k02 + k10 * k10 + k11 * k11 + k12 * k12 + k20 * k20 + k21 * k21 +
                 k22 * k22;
  const V det = C[0] * k00 + C[1] * k01 + C[2] * k02;
  ok = _mm256_and_pd(ok, _mm256_and_pd(gt(f2, zero), ge(cof2, splat(3.0 * min_ratio * min_ratio) * f2 * f2)));

  // Horn's N (S_ab = C(b, a)) and its characteristic quartic (coefficients from the invariants).
  const V sxx = C[0], syy = C[4], szz = C[8], sxy = C[3], syx = C[1], sxz = C[6], szx = C[2], syz = C[7], szy = C[5];
  const V n00 = sxx + syy + szz, n01 = syz - szy, n02 = szx - sxz, n03 = sxy - syx;
  const V n11 = sxx - syy - szz, n12 = sxy + syx, n13 = szx + sxz;
  const V n22 = syy - sxx - szz, n23 = syz + szy;
  const V n33 = szz - sxx - syy;
  const V c2 = splat(-2.0) * f2;
  const V c1 = splat(-8.0) * det;
  const V c0 = f2 * f2 - splat(4.0) * cof2;  // ||C||^4 - 4 ||cof C||^2

  // Newton from the warm start (a lower bound within O(1/n^2)); a lane without a usable
  // one starts at the Hoelder bound sigma_x sigma_y. Lanes iterate until each converges.
  // The warm start is usable below the bound: warm^2 < sigma_x^2 sigma_y^2 needs no root,
  // and the bound itself is computed only if some lane starts cold.
  const V warm = in.near_trace;
  const V bound2 = sx2 * sy2;
  const V use_warm = _mm256_and_pd(gt(warm, zero), gt(bound2, warm * warm));
  V lambda = warm;
  if (_mm256_movemask_pd(use_warm) != 0b1111) lambda = select(use_warm, warm, _mm256_sqrt_pd(bound2));
  V converged = zero;
  for (int iteration = 0; iteration < 32; ++iteration) {
    const V l2 = lambda * lambda;
    const V p = ((l2 + c2) * lambda + c1) * lambda + c0;
    const V slope = (splat(4.0) * l2 + splat(2.0) * c2) * lambda + c1;
    const V active = _mm256_andnot_pd(converged, ok);
    ok = _mm256_andnot_pd(_mm256_andnot_pd(gt(slope, zero), active), ok);  // a lane with slope <= 0 fails
    const V step = select(_mm256_andnot_pd(converged, ok), p / slope, zero);
    lambda = lambda - step;
    const V done = _mm256_or_pd(le(absv(step), splat(4.0 * eps) * lambda),
                                le(splat(48.0) * step * step * lambda, splat(eps) * slope));
    converged = _mm256_or_pd(converged, _mm256_and_pd(done, ok));
    if (_mm256_movemask_pd(_mm256_andnot_pd(converged, ok)) == 0) break;
  }
  ok = _mm256_and_pd(ok, _mm256_and_pd(converged, gt(lambda, zero)));
  const V slope = (splat(4.0) * lambda * lambda + splat(2.0) * c2) * lambda + c1;
  ok = _mm256_and_pd(ok, ge(slope, splat(32.0 * min_ratio) * lambda * lambda * lambda));

  // The adjugate column with the largest diagonal entry.
  Minors a;
  a.m00 = n00 - lambda, a.m11 = n11 - lambda, a.m22 = n22 - lambda, a.m33 = n33 - lambda;
  a.m01 = n01, a.m02 = n02, a.m03 = n03, a.m12 = n12, a.m13 = n13, a.m23 = n23;
  a.t01 = a.m02 * a.m13 - a.m12 * a.m03, a.t02 = a.m02 * a.m23 - a.m22 * a.m03, a.t03 = a.m02 * a.m33 - a.m23 * a.m03;
  a.t12 = a.m12 * a.m23 - a.m22 * a.m13, a.t13 = a.m12 * a.m33 - a.m23 * a.m13, a.t23 = a.m22 * a.m33 - a.m23 * a.m23;
  a.u01 = a.m00 * a.m11 - a.m01 * a.m01, a.u02 = a.m00 * a.m12 - a.m02 * a.m01, a.u03 = a.m00 * a.m13 - a.m03 * a.m01;
  a.u12 = a.m01 * a.m12 - a.m02 * a.m11, a.u13 = a.m01 * a.m13 - a.m03 * a.m11, a.u23 = a.m02 * a.m13 - a.m03 * a.m12;
  const V d0 = a.m11 * a.t23 - a.m12 * a.t13 + a.m13 * a.t12;
  const V d1 = a.m00 * a.t23 - a.m02 * a.t03 + a.m03 * a.t02;
  const V d2 = a.m03 * a.u13 - a.m13 * a.u03 + a.m33 * a.u01;
  const V d3 = a.m02 * a.u12 - a.m12 * a.u02 + a.m22 * a.u01;
  const V a0 = absv(d0), a1 = absv(d1), a2 = absv(d2), a3 = absv(d3);
  const V pick0 = _mm256_and_pd(ge(a0, a1), _mm256_and_pd(ge(a0, a2), ge(a0, a3)));
  const V pick1 = _mm256_andnot_pd(pick0, _mm256_and_pd(ge(a1, a2), ge(a1, a3)));
  const V pick2 = _mm256_andnot_pd(_mm256_or_pd(pick0, pick1), ge(a2, a3));
  // Nearby problems (the folds of one set) nearly always pick the same column in every
  // lane: then only that one is computed, otherwise all four and each lane takes its own.
  const int lanes0 = _mm256_movemask_pd(pick0), lanes1 = _mm256_movemask_pd(pick1),
            lanes2 = _mm256_movemask_pd(pick2);
  const int common = lanes0 == 0b1111 ? 0 : lanes1 == 0b1111 ? 1 : lanes2 == 0b1111 ? 2
                     : (lanes0 | lanes1 | lanes2) == 0 ? 3 : -1;
  V q[4];
  if (common >= 0) {
    adjugateColumn(a, common, q);
  } else {
    V column[4][4];
    for (int k = 0; k < 4; ++k) adjugateColumn(a, k, column[k]);
    for (int k = 0; k < 4; ++k) {
      q[k] = select(pick0, column[0][k], select(pick1, column[1][k], select(pick2, column[2][k], column[3][k])));
    }
  }
  const V norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  ok = _mm256_and_pd(ok, _mm256_and_pd(gt(norm2, zero), le(norm2, splat(std::numeric_limits<double>::max()))));
  // R(q) / |q|^2: the quaternion need not be normalised (one division, no square root).
  const V inv_norm2 = splat(1.0) / select(ok, norm2, splat(1.0));
  const V w = q[0], x = q[1], y = q[2], z = q[3];
  const V two = splat(2.0) * inv_norm2;
  // Written in place (a local array copied out costs a block copy per call).
  V* R = out.R;
  R[0] = (w * w + x * x - y * y - z * z) * inv_norm2, R[1] = two * (x * y - w * z), R[2] = two * (x * z + w * y);
  R[3] = two * (x * y + w * z), R[4] = (w * w - x * x + y * y - z * z) * inv_norm2, R[5] = two * (y * z - w * x);
  R[6] = two * (x * z - w * y), R[7] = two * (y * z + w * x), R[8] = (w * w - x * x - y * y + z * z) * inv_norm2;
  V trace = zero;
  for (int k = 0; k < 9; ++k) trace = trace + R[k] * C[k];
  out.trace_rc = trace;
  out.ok = ok;
}

/// The held-out folds of four landmarks: the downdate of notes/math.md (about the full
/// centroid xbar' = -f x, C' = S_yx/W' - a y x^T with f = w^2/W', a = f (1 + f); the same
/// for the scatters), solveLanes, then the fold's map of its own x (x - xbar' = (1 + f) x),
/// its RMS (eq. 26) and the TRE predicted there (error_prediction.cpp), all on the lanes.
OSTEOSCALE_AVX2 void heldOut4(const HeldOutShared& sh, const HeldOutLanes& in, HeldOutResults& out) {
  const V one = splat(1.0), zero = _mm256_setzero_pd();
  const V x[3] = {load(in.x[0]), load(in.x[1]), load(in.x[2])};
  const V y[3] = {load(in.y[0]), load(in.y[1]), load(in.y[2])};
  const V w2 = load(in.w2);
  const V inv = one / (splat(sh.total) - w2);
  const V f = w2 * inv;
  const V a = f * (one + f);

  LaneProblem problem;
  V near_trace = zero;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      V entry = splat(sh.sum_yx[3 * r + c]) * inv - a * y[r] * x[c];
      if (sh.force && c == sh.plane) entry = zero - entry;  // C M
      problem.C[3 * r + c] = entry;
      near_trace = near_trace + splat(sh.near[3 * r + c]) * entry;
    }
  }
  V S[9];  // symmetric: the upper triangle computed, mirrored
  for (int r = 0; r < 3; ++r) {
    for (int c = r; c < 3; ++c) S[3 * r + c] = S[3 * c + r] = splat(sh.sum_xx[3 * r + c]) * inv - a * x[r] * x[c];
  }
  const V sx2 = S[0] + S[4] + S[8];
  const V sy2 = splat(sh.sum_yy_trace) * inv - a * (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
  const V f2 = f * f;
  problem.sx2 = sx2;
  problem.sy2 = sy2;
  problem.source_mean_norm2 = f2 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  problem.target_mean_norm2 = f2 * (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
  problem.near_trace = near_trace;
  LaneSolution solved;
  solveLanes(problem, sh.min_ratio, solved);

  // y^ = s R (x - xbar') + ybar' = s (1 + f) R x - f y, with R = R_p M in Force mode.
  const V trace = solved.trace_rc;
  const V s = sh.rigid ? one : trace / sx2;
  V* R = solved.R;
  if (sh.force) {
    for (int r = 0; r < 3; ++r) R[3 * r + sh.plane] = zero - R[3 * r + sh.plane];
  }
  const V lift = one + f;  // x - xbar' = (1 + f) x
  const V gain = s * lift;
  for (int r = 0; r < 3; ++r) {
    _mm256_storeu_pd(out.predicted[r], gain * (R[3 * r] * x[0] + R[3 * r + 1] * x[1] + R[3 * r + 2] * x[2]) - f * y[r]);
  }
  const V e = sy2 + s * s * sx2 - splat(2.0) * s * trace;
  const V rms2 = _mm256_max_pd(e, zero);
  _mm256_storeu_pd(out.rms, _mm256_sqrt_pd(rms2));

  // sum_k d_k^2 / f_k^2 = (tr(K) |p|^2 - p^T K p) / det M, M = tr(S) I - S, K = cof M.
  const V m00 = sx2 - S[0], m11 = sx2 - S[4], m22 = sx2 - S[8];
  const V m01 = zero - S[1], m02 = zero - S[2], m12 = zero - S[5];
  const V k00 = m11 * m22 - m12 * m12, k11 = m00 * m22 - m02 * m02, k22 = m00 * m11 - m01 * m01;
  const V k01 = m02 * m12 - m01 * m22, k02 = m01 * m12 - m02 * m11, k12 = m01 * m02 - m00 * m12;
  const V det = m00 * k00 + m01 * k01 + m02 * k02;
  const V p0 = lift * x[0], p1 = lift * x[1], p2 = lift * x[2];
  const V quadratic = k00 * p0 * p0 + k11 * p1 * p1 + k22 * p2 * p2 +
                      splat(2.0) * (k01 * p0 * p1 + k02 * p0 * p2 + k12 * p1 * p2);
  const V positive = gt(det, zero);
  const V ratio = ((k00 + k11 + k22) * (p0 * p0 + p1 * p1 + p2 * p2) - quadratic) / select(positive, det, one);
  const V ratio_sum = select(positive, ratio, splat(std::numeric_limits<double>::infinity()));
  // predictTreFromFre: TRE^2 = FRE^2 x factor x (1 + sum / 3).
  _mm256_storeu_pd(out.predicted_tre, _mm256_sqrt_pd(rms2 * splat(sh.tre_factor) * (one + ratio_sum / splat(3.0))));
  const int ok_bits = _mm256_movemask_pd(solved.ok);
  for (int lane = 0; lane < 4; ++lane) out.ok[lane] = (ok_bits >> lane) & 1;
}

}  // namespace

bool predictHeldOutAvx2(const HeldOutShared& shared, const HeldOutLanes& in, HeldOutResults& out) {
  if (!cpuRunsAvx2Kernels()) return false;
  heldOut4(shared, in, out);
  return true;
}

}  // namespace osteoscale::detail

#else

namespace osteoscale::detail {
bool predictHeldOutAvx2(const HeldOutShared&, const HeldOutLanes&, HeldOutResults&) { return false; }
}  // namespace osteoscale::detail

#endif
