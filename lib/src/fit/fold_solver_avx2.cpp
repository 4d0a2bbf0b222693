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

OSTEOSCALE_AVX2 void solve4(const FoldLanes& in, double min_ratio, FoldSolutions& out) {
  const double eps = std::numeric_limits<double>::epsilon();
  V C[9];
  for (int k = 0; k < 9; ++k) C[k] = load(in.C[k]);
  const V sx2 = load(in.sx2), sy2 = load(in.sy2);
  const V zero = _mm256_setzero_pd();

  // Coincident points (quaternion_solver's caller: coincident()) and the sigma2/sigma1 screen.
  const double coincidence = 64.0 * eps * 64.0 * eps;
  V ok = _mm256_and_pd(gt(sx2, splat(coincidence) * load(in.source_mean_norm2)),
                       gt(sy2, splat(coincidence) * load(in.target_mean_norm2)));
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
  const V bound = _mm256_sqrt_pd(sx2 * sy2);
  const V warm = load(in.near_trace);
  V lambda = select(_mm256_and_pd(gt(warm, zero), gt(bound, warm)), warm, bound);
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
  const V m00 = n00 - lambda, m11 = n11 - lambda, m22 = n22 - lambda, m33 = n33 - lambda;
  const V m01 = n01, m02 = n02, m03 = n03, m12 = n12, m13 = n13, m23 = n23;
  const V t01 = m02 * m13 - m12 * m03, t02 = m02 * m23 - m22 * m03, t03 = m02 * m33 - m23 * m03;
  const V t12 = m12 * m23 - m22 * m13, t13 = m12 * m33 - m23 * m13, t23 = m22 * m33 - m23 * m23;
  const V u01 = m00 * m11 - m01 * m01, u02 = m00 * m12 - m02 * m01, u03 = m00 * m13 - m03 * m01;
  const V u12 = m01 * m12 - m02 * m11, u13 = m01 * m13 - m03 * m11, u23 = m02 * m13 - m03 * m12;
  const V d0 = m11 * t23 - m12 * t13 + m13 * t12;
  const V d1 = m00 * t23 - m02 * t03 + m03 * t02;
  const V d2 = m03 * u13 - m13 * u03 + m33 * u01;
  const V d3 = m02 * u12 - m12 * u02 + m22 * u01;
  const V col0[4] = {d0, -m01 * t23 + m02 * t13 - m03 * t12, m01 * t13 - m11 * t03 + m13 * t01,
                     -m01 * t12 + m11 * t02 - m12 * t01};
  const V col1[4] = {-m01 * t23 + m12 * t03 - m13 * t02, d1, -m00 * t13 + m01 * t03 - m03 * t01,
                     m00 * t12 - m01 * t02 + m02 * t01};
  const V col2[4] = {m13 * u23 - m23 * u13 + m33 * u12, -m03 * u23 + m23 * u03 - m33 * u02, d2,
                     -m03 * u12 + m13 * u02 - m23 * u01};
  const V col3[4] = {-m12 * u23 + m22 * u13 - m23 * u12, m02 * u23 - m22 * u03 + m23 * u02,
                     -m02 * u13 + m12 * u03 - m23 * u01, d3};
  const V a0 = absv(d0), a1 = absv(d1), a2 = absv(d2), a3 = absv(d3);
  const V pick0 = _mm256_and_pd(ge(a0, a1), _mm256_and_pd(ge(a0, a2), ge(a0, a3)));
  const V pick1 = _mm256_andnot_pd(pick0, _mm256_and_pd(ge(a1, a2), ge(a1, a3)));
  const V pick2 = _mm256_andnot_pd(_mm256_or_pd(pick0, pick1), ge(a2, a3));
  V q[4];
  for (int k = 0; k < 4; ++k) q[k] = select(pick0, col0[k], select(pick1, col1[k], select(pick2, col2[k], col3[k])));
  const V norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  ok = _mm256_and_pd(ok, _mm256_and_pd(gt(norm2, zero), le(norm2, splat(std::numeric_limits<double>::max()))));
  const V scale = splat(1.0) / _mm256_sqrt_pd(select(ok, norm2, splat(1.0)));
  const V w = q[0] * scale, x = q[1] * scale, y = q[2] * scale, z = q[3] * scale;
  const V two = splat(2.0);
  const V R[9] = {w * w + x * x - y * y - z * z, two * (x * y - w * z), two * (x * z + w * y),
                  two * (x * y + w * z), w * w - x * x + y * y - z * z, two * (y * z - w * x),
                  two * (x * z - w * y), two * (y * z + w * x), w * w - x * x - y * y + z * z};
  V trace = zero;
  for (int k = 0; k < 9; ++k) trace = trace + R[k] * C[k];
  for (int k = 0; k < 9; ++k) _mm256_storeu_pd(out.R[k], R[k]);
  _mm256_storeu_pd(out.trace_rc, trace);
  _mm256_storeu_pd(out.det, det);
  const int ok_bits = _mm256_movemask_pd(ok);
  for (int lane = 0; lane < 4; ++lane) out.ok[lane] = (ok_bits >> lane) & 1;
}

}  // namespace

bool solveFoldsAvx2(const FoldLanes& in, double min_ratio, FoldSolutions& out) {
  if (!cpuRunsAvx2Kernels()) return false;
  solve4(in, min_ratio, out);
  return true;
}

}  // namespace osteoscale::detail

#else

namespace osteoscale::detail {
bool solveFoldsAvx2(const FoldLanes&, double, FoldSolutions&) { return false; }
}  // namespace osteoscale::detail

#endif
