// AVX2/FMA versions of the fit's two O(n) loops, four landmarks per step. Compiled with
// per-function target attributes, and called only after the CPU has been asked, so the
// library still runs on any x86-64. Nothing from a header with inline functions is used
// here besides the intrinsics, so no AVX2 code can leak into other translation units.

#include "sum_kernels.h"

#include <cstdint>
#include <immintrin.h>

// The bodies need AVX2 and FMA; each is inlined into two entry points, one for AVX2 and
// one that may also use the 32 vector registers of AVX-512VL, where the 28 running sums
// of the moment loop fit without spilling.
#define OSTEOSCALE_AVX2 __attribute__((target("avx2,fma")))
#define OSTEOSCALE_AVX2_BODY __attribute__((target("avx2,fma"), always_inline)) inline
#define OSTEOSCALE_AVX512VL __attribute__((target("avx2,fma,avx512f,avx512vl")))

namespace osteoscale::detail {

namespace {

/// Four xyz columns (12 doubles at p) as three registers of x, y and z.
struct Columns4 {
  __m256d c0, c1, c2;
};

OSTEOSCALE_AVX2 inline Columns4 load4(const double* p) {
  // a = [x0 y0 z0 x1], b = [y1 z1 x2 y2], c = [z2 x3 y3 z3]
  const __m256d a = _mm256_loadu_pd(p);
  const __m256d b = _mm256_loadu_pd(p + 4);
  const __m256d c = _mm256_loadu_pd(p + 8);
  const __m256d tx = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b0100), c, 0b0010);  // x0 x3 x2 x1
  const __m256d ty = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b1001), c, 0b0100);  // y1 y0 y3 y2
  const __m256d tz = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b0010), c, 0b1001);  // z2 z1 z0 z3
  return {_mm256_permute4x64_pd(tx, _MM_SHUFFLE(1, 2, 3, 0)), _mm256_permute_pd(ty, 0b0101),
          _mm256_permute4x64_pd(tz, _MM_SHUFFLE(3, 0, 1, 2))};
}

/// The inverse of load4.
OSTEOSCALE_AVX2 inline void store4(double* p, const Columns4& v) {
  const __m256d tx = _mm256_permute4x64_pd(v.c0, _MM_SHUFFLE(1, 2, 3, 0));  // x0 x3 x2 x1
  const __m256d ty = _mm256_permute_pd(v.c1, 0b0101);                        // y1 y0 y3 y2
  const __m256d tz = _mm256_permute4x64_pd(v.c2, _MM_SHUFFLE(3, 0, 1, 2));  // z2 z1 z0 z3
  _mm256_storeu_pd(p, _mm256_blend_pd(_mm256_blend_pd(tx, ty, 0b0010), tz, 0b0100));
  _mm256_storeu_pd(p + 4, _mm256_blend_pd(_mm256_blend_pd(ty, tz, 0b0010), tx, 0b0100));
  _mm256_storeu_pd(p + 8, _mm256_blend_pd(_mm256_blend_pd(tz, tx, 0b0010), ty, 0b0100));
}

OSTEOSCALE_AVX2 inline double sum4(__m256d v) {
  const __m128d pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
}

OSTEOSCALE_AVX2_BODY void accumulateBody(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                    const double* ox, const double* oy, ShiftedSums& s) {
  const __m256d zero = _mm256_setzero_pd();
  const __m256d ox0 = _mm256_set1_pd(ox[0]), ox1 = _mm256_set1_pd(ox[1]), ox2 = _mm256_set1_pd(ox[2]);
  const __m256d oy0 = _mm256_set1_pd(oy[0]), oy1 = _mm256_set1_pd(oy[1]), oy2 = _mm256_set1_pd(oy[2]);
  __m256d total = zero, sx0 = zero, sx1 = zero, sx2 = zero, sy0 = zero, sy1 = zero, sy2 = zero;
  __m256d c00 = zero, c01 = zero, c02 = zero, c10 = zero, c11 = zero, c12 = zero, c20 = zero, c21 = zero, c22 = zero;
  __m256d a00 = zero, a01 = zero, a02 = zero, a11 = zero, a12 = zero, a22 = zero;
  __m256d b00 = zero, b01 = zero, b02 = zero, b11 = zero, b12 = zero, b22 = zero;
  std::ptrdiff_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256d wv = _mm256_loadu_pd(w + i);
    const __m256d w2 = _mm256_mul_pd(wv, wv);
    if (_mm256_movemask_pd(_mm256_cmp_pd(w2, zero, _CMP_EQ_OQ)) != 0) {
      // A missing landmark in this group: its coordinates may be NaN, so the group
      // takes the portable path, which skips it.
      accumulateShiftedSumsPortable(x + 3 * i, y + 3 * i, w + i, 4, ox, oy, s);
      continue;
    }
    const Columns4 X = load4(x + 3 * i);
    const Columns4 Y = load4(y + 3 * i);
    const __m256d dx0 = _mm256_sub_pd(X.c0, ox0), dx1 = _mm256_sub_pd(X.c1, ox1), dx2 = _mm256_sub_pd(X.c2, ox2);
    const __m256d dy0 = _mm256_sub_pd(Y.c0, oy0), dy1 = _mm256_sub_pd(Y.c1, oy1), dy2 = _mm256_sub_pd(Y.c2, oy2);
    const __m256d wx0 = _mm256_mul_pd(w2, dx0), wx1 = _mm256_mul_pd(w2, dx1), wx2 = _mm256_mul_pd(w2, dx2);
    const __m256d wy0 = _mm256_mul_pd(w2, dy0), wy1 = _mm256_mul_pd(w2, dy1), wy2 = _mm256_mul_pd(w2, dy2);
    total = _mm256_add_pd(total, w2);
    sx0 = _mm256_add_pd(sx0, wx0), sx1 = _mm256_add_pd(sx1, wx1), sx2 = _mm256_add_pd(sx2, wx2);
    sy0 = _mm256_add_pd(sy0, wy0), sy1 = _mm256_add_pd(sy1, wy1), sy2 = _mm256_add_pd(sy2, wy2);
    c00 = _mm256_fmadd_pd(dy0, wx0, c00), c01 = _mm256_fmadd_pd(dy0, wx1, c01), c02 = _mm256_fmadd_pd(dy0, wx2, c02);
    c10 = _mm256_fmadd_pd(dy1, wx0, c10), c11 = _mm256_fmadd_pd(dy1, wx1, c11), c12 = _mm256_fmadd_pd(dy1, wx2, c12);
    c20 = _mm256_fmadd_pd(dy2, wx0, c20), c21 = _mm256_fmadd_pd(dy2, wx1, c21), c22 = _mm256_fmadd_pd(dy2, wx2, c22);
    a00 = _mm256_fmadd_pd(dx0, wx0, a00), a01 = _mm256_fmadd_pd(dx0, wx1, a01), a02 = _mm256_fmadd_pd(dx0, wx2, a02);
    a11 = _mm256_fmadd_pd(dx1, wx1, a11), a12 = _mm256_fmadd_pd(dx1, wx2, a12), a22 = _mm256_fmadd_pd(dx2, wx2, a22);
    b00 = _mm256_fmadd_pd(dy0, wy0, b00), b01 = _mm256_fmadd_pd(dy0, wy1, b01), b02 = _mm256_fmadd_pd(dy0, wy2, b02);
    b11 = _mm256_fmadd_pd(dy1, wy1, b11), b12 = _mm256_fmadd_pd(dy1, wy2, b12), b22 = _mm256_fmadd_pd(dy2, wy2, b22);
    s.count += 4;
  }
  if (i < n) accumulateShiftedSumsPortable(x + 3 * i, y + 3 * i, w + i, n - i, ox, oy, s);
  s.total += sum4(total);
  const __m256d sx[3] = {sx0, sx1, sx2}, sy[3] = {sy0, sy1, sy2};
  const __m256d yx[9] = {c00, c01, c02, c10, c11, c12, c20, c21, c22};
  const __m256d xx[6] = {a00, a01, a02, a11, a12, a22}, yy[6] = {b00, b01, b02, b11, b12, b22};
  for (int k = 0; k < 3; ++k) s.sx[k] += sum4(sx[k]), s.sy[k] += sum4(sy[k]);
  for (int k = 0; k < 9; ++k) s.yx[k] += sum4(yx[k]);
  for (int k = 0; k < 6; ++k) s.xx[k] += sum4(xx[k]), s.yy[k] += sum4(yy[k]);
}

OSTEOSCALE_AVX2_BODY double residualsBody(const ResidualMap& m, const double* x, const double* y, const double* w,
                                          std::ptrdiff_t n, double* r) {
  const __m256d zero = _mm256_setzero_pd();
  __m256d A[9];
  for (int k = 0; k < 9; ++k) A[k] = _mm256_set1_pd(m.A[k]);
  const __m256d v0 = _mm256_set1_pd(m.v[0]), v1 = _mm256_set1_pd(m.v[1]), v2 = _mm256_set1_pd(m.v[2]);
  __m256d sum = zero;
  std::ptrdiff_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const Columns4 X = load4(x + 3 * i);
    const Columns4 Y = load4(y + 3 * i);
    Columns4 R;
    R.c0 = _mm256_fmadd_pd(A[0], X.c0, _mm256_fmadd_pd(A[1], X.c1, _mm256_fmadd_pd(A[2], X.c2, _mm256_sub_pd(v0, Y.c0))));
    R.c1 = _mm256_fmadd_pd(A[3], X.c0, _mm256_fmadd_pd(A[4], X.c1, _mm256_fmadd_pd(A[5], X.c2, _mm256_sub_pd(v1, Y.c1))));
    R.c2 = _mm256_fmadd_pd(A[6], X.c0, _mm256_fmadd_pd(A[7], X.c1, _mm256_fmadd_pd(A[8], X.c2, _mm256_sub_pd(v2, Y.c2))));
    const __m256d d2 = _mm256_fmadd_pd(R.c0, R.c0, _mm256_fmadd_pd(R.c1, R.c1, _mm256_mul_pd(R.c2, R.c2)));
    store4(r + 3 * i, R);
    const __m256d wv = _mm256_loadu_pd(w + i);
    const __m256d w2 = _mm256_mul_pd(wv, wv);
    // A missing landmark (w = 0) stays out, even with NaN coordinates.
    sum = _mm256_add_pd(sum, _mm256_andnot_pd(_mm256_cmp_pd(w2, zero, _CMP_EQ_OQ), _mm256_mul_pd(w2, d2)));
  }
  double total = sum4(sum);
  if (i < n) total += computeResidualsPortable(m, x + 3 * i, y + 3 * i, w + i, n - i, r + 3 * i);
  return total;
}

OSTEOSCALE_AVX2 void accumulateAvx2(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                    const double* ox, const double* oy, ShiftedSums& s) {
  accumulateBody(x, y, w, n, ox, oy, s);
}
OSTEOSCALE_AVX512VL void accumulateAvx512vl(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                            const double* ox, const double* oy, ShiftedSums& s) {
  accumulateBody(x, y, w, n, ox, oy, s);
}
OSTEOSCALE_AVX2 double residualsAvx2(const ResidualMap& m, const double* x, const double* y, const double* w,
                                     std::ptrdiff_t n, double* r) {
  return residualsBody(m, x, y, w, n, r);
}
OSTEOSCALE_AVX512VL double residualsAvx512vl(const ResidualMap& m, const double* x, const double* y, const double* w,
                                             std::ptrdiff_t n, double* r) {
  return residualsBody(m, x, y, w, n, r);
}

/// Stores four columns with non-temporal stores (p 32-byte aligned).
OSTEOSCALE_AVX2_BODY void stream4(double* p, const Columns4& v) {
  const __m256d tx = _mm256_permute4x64_pd(v.c0, _MM_SHUFFLE(1, 2, 3, 0));
  const __m256d ty = _mm256_permute_pd(v.c1, 0b0101);
  const __m256d tz = _mm256_permute4x64_pd(v.c2, _MM_SHUFFLE(3, 0, 1, 2));
  _mm256_stream_pd(p, _mm256_blend_pd(_mm256_blend_pd(tx, ty, 0b0010), tz, 0b0100));
  _mm256_stream_pd(p + 4, _mm256_blend_pd(_mm256_blend_pd(ty, tz, 0b0010), tx, 0b0100));
  _mm256_stream_pd(p + 8, _mm256_blend_pd(_mm256_blend_pd(tz, tx, 0b0010), ty, 0b0100));
}

OSTEOSCALE_AVX2 void transformOne(const ResidualMap& m, const double* in, double* out) {
  const double x = in[0], y = in[1], z = in[2];
  out[0] = m.A[0] * x + m.A[1] * y + m.A[2] * z + m.v[0];
  out[1] = m.A[3] * x + m.A[4] * y + m.A[5] * z + m.v[1];
  out[2] = m.A[6] * x + m.A[7] * y + m.A[8] * z + m.v[2];
}

OSTEOSCALE_AVX2 void transformStreaming(const ResidualMap& m, const double* in, double* out, std::ptrdiff_t n) {
  std::ptrdiff_t i = 0;
  // Peel one or two columns until out is 32-byte aligned (a column is 24 bytes; out is
  // 16-byte aligned, and four columns are 96 bytes, so once aligned it stays aligned).
  while (i < n && (reinterpret_cast<std::uintptr_t>(out + 3 * i) % 32) != 0) transformOne(m, in + 3 * i, out + 3 * i), ++i;
  __m256d A[9];
  for (int k = 0; k < 9; ++k) A[k] = _mm256_set1_pd(m.A[k]);
  const __m256d v0 = _mm256_set1_pd(m.v[0]), v1 = _mm256_set1_pd(m.v[1]), v2 = _mm256_set1_pd(m.v[2]);
  for (; i + 4 <= n; i += 4) {
    const Columns4 X = load4(in + 3 * i);  // read before written: in place is safe
    Columns4 Y;
    Y.c0 = _mm256_fmadd_pd(A[0], X.c0, _mm256_fmadd_pd(A[1], X.c1, _mm256_fmadd_pd(A[2], X.c2, v0)));
    Y.c1 = _mm256_fmadd_pd(A[3], X.c0, _mm256_fmadd_pd(A[4], X.c1, _mm256_fmadd_pd(A[5], X.c2, v1)));
    Y.c2 = _mm256_fmadd_pd(A[6], X.c0, _mm256_fmadd_pd(A[7], X.c1, _mm256_fmadd_pd(A[8], X.c2, v2)));
    stream4(out + 3 * i, Y);
  }
  _mm_sfence();  // the streamed stores are visible before the result is read
  for (; i < n; ++i) transformOne(m, in + 3 * i, out + 3 * i);
}

bool cpuHasAvx2Fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

bool cpuHasAvx512vl() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl"); }

}  // namespace

AccumulateFn accumulateShiftedSumsAvx2() {
  if (!cpuHasAvx2Fma()) return nullptr;
  return cpuHasAvx512vl() ? &accumulateAvx512vl : &accumulateAvx2;
}
StreamingTransformFn transformStreamingAvx2() { return cpuHasAvx2Fma() ? &transformStreaming : nullptr; }

ResidualFn computeResidualsAvx2() {
  if (!cpuHasAvx2Fma()) return nullptr;
  return cpuHasAvx512vl() ? &residualsAvx512vl : &residualsAvx2;
}

}  // namespace osteoscale::detail
