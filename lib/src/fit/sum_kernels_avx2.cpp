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

/// Four xyz columns as loaded, a = [x0 y0 z0 x1], b = [y1 z1 x2 y2], c = [z2 x3 y3 z3],
/// regrouped by coordinate.
OSTEOSCALE_AVX2 inline Columns4 deinterleave4(__m256d a, __m256d b, __m256d c) {
  const __m256d tx = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b0100), c, 0b0010);  // x0 x3 x2 x1
  const __m256d ty = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b1001), c, 0b0100);  // y1 y0 y3 y2
  const __m256d tz = _mm256_blend_pd(_mm256_blend_pd(a, b, 0b0010), c, 0b1001);  // z2 z1 z0 z3
  return {_mm256_permute4x64_pd(tx, _MM_SHUFFLE(1, 2, 3, 0)), _mm256_permute_pd(ty, 0b0101),
          _mm256_permute4x64_pd(tz, _MM_SHUFFLE(3, 0, 1, 2))};
}

OSTEOSCALE_AVX2 inline Columns4 load4(const double* p) {
  return deinterleave4(_mm256_loadu_pd(p), _mm256_loadu_pd(p + 4), _mm256_loadu_pd(p + 8));
}


OSTEOSCALE_AVX2 inline double sum4(__m256d v) {
  const __m128d pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)));
}

/// The 28 running sums of the moment loop, four lanes each, in the order of ShiftedSums:
/// total, sx[3], sy[3], yx[9], xx[6], yy[6].
struct MomentLanes {
  __m256d v[28];
};

/// Adds four columns' terms. keep: all-ones lanes are used, zero lanes dropped (a missing
/// landmark, whose coordinates may be NaN, or a lane past the end): their differences and
/// weight are cleared bit-wise, so not even a NaN reaches the sums.
template <bool Masked>
OSTEOSCALE_AVX2_BODY void addColumns(MomentLanes& m, const Columns4& X, const Columns4& Y, __m256d w2, __m256d keep,
                                     const __m256d* ox, const __m256d* oy) {
  __m256d dx[3] = {_mm256_sub_pd(X.c0, ox[0]), _mm256_sub_pd(X.c1, ox[1]), _mm256_sub_pd(X.c2, ox[2])};
  __m256d dy[3] = {_mm256_sub_pd(Y.c0, oy[0]), _mm256_sub_pd(Y.c1, oy[1]), _mm256_sub_pd(Y.c2, oy[2])};
  if (Masked) {
    w2 = _mm256_and_pd(w2, keep);
    for (int k = 0; k < 3; ++k) dx[k] = _mm256_and_pd(dx[k], keep), dy[k] = _mm256_and_pd(dy[k], keep);
  }
  __m256d wx[3], wy[3];
  for (int k = 0; k < 3; ++k) wx[k] = _mm256_mul_pd(w2, dx[k]), wy[k] = _mm256_mul_pd(w2, dy[k]);
  m.v[0] = _mm256_add_pd(m.v[0], w2);
  for (int k = 0; k < 3; ++k) m.v[1 + k] = _mm256_add_pd(m.v[1 + k], wx[k]), m.v[4 + k] = _mm256_add_pd(m.v[4 + k], wy[k]);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m.v[7 + 3 * r + c] = _mm256_fmadd_pd(dy[r], wx[c], m.v[7 + 3 * r + c]);
  }
  static constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
  for (int k = 0; k < 6; ++k) {
    m.v[16 + k] = _mm256_fmadd_pd(dx[kRow[k]], wx[kCol[k]], m.v[16 + k]);
    m.v[22 + k] = _mm256_fmadd_pd(dy[kRow[k]], wy[kCol[k]], m.v[22 + k]);
  }
}

/// Lane masks for the first k of 4 lanes, k = 0..4.
OSTEOSCALE_AVX2_BODY __m256i firstLanes(std::ptrdiff_t k) {
  const __m256i index = _mm256_set_epi64x(3, 2, 1, 0);
  return _mm256_cmpgt_epi64(_mm256_set1_epi64x(k), index);
}

/// The last 1 to 3 columns, loaded under masks so nothing past the end is touched.
OSTEOSCALE_AVX2_BODY Columns4 loadTail(const double* p, std::ptrdiff_t columns) {
  const std::ptrdiff_t doubles = 3 * columns;
  return deinterleave4(_mm256_maskload_pd(p, firstLanes(doubles)),
                       _mm256_maskload_pd(p + 4, firstLanes(doubles - 4 < 0 ? 0 : doubles - 4)),
                       _mm256_maskload_pd(p + 8, firstLanes(doubles - 8 < 0 ? 0 : doubles - 8)));
}

OSTEOSCALE_AVX2_BODY void accumulateBody(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                         const double* origin_x, const double* origin_y, ShiftedSums& s) {
  const __m256d ox[3] = {_mm256_set1_pd(origin_x[0]), _mm256_set1_pd(origin_x[1]), _mm256_set1_pd(origin_x[2])};
  const __m256d oy[3] = {_mm256_set1_pd(origin_y[0]), _mm256_set1_pd(origin_y[1]), _mm256_set1_pd(origin_y[2])};
  const __m256d zero = _mm256_setzero_pd();
  MomentLanes m;
  for (__m256d& lane : m.v) lane = zero;
  std::ptrdiff_t count = 0;
  std::ptrdiff_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256d wv = _mm256_loadu_pd(w + i);
    const __m256d w2 = _mm256_mul_pd(wv, wv);
    // Unordered-or-not-equal: a NaN weight is kept, so that it poisons the sums and the
    // caller's check finds it.
    const __m256d keep = _mm256_cmp_pd(w2, zero, _CMP_NEQ_UQ);
    const int kept = _mm256_movemask_pd(keep);
    if (kept == 0b1111) {
      addColumns<false>(m, load4(x + 3 * i), load4(y + 3 * i), w2, keep, ox, oy);
    } else {
      addColumns<true>(m, load4(x + 3 * i), load4(y + 3 * i), w2, keep, ox, oy);
    }
    count += __builtin_popcount(static_cast<unsigned>(kept));
  }
  if (i < n) {
    const std::ptrdiff_t rest = n - i;
    const __m256d wv = _mm256_maskload_pd(w + i, firstLanes(rest));
    const __m256d w2 = _mm256_mul_pd(wv, wv);
    const __m256d keep = _mm256_and_pd(_mm256_cmp_pd(w2, zero, _CMP_NEQ_UQ),
                                       _mm256_castsi256_pd(firstLanes(rest)));
    addColumns<true>(m, loadTail(x + 3 * i, rest), loadTail(y + 3 * i, rest), w2, keep, ox, oy);
    count += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_pd(keep)));
  }
  // Horizontal sums four at a time: pairwise adds, then the two halves.
  alignas(32) double sums[28];
  for (int g = 0; g < 7; ++g) {
    const __m256d t0 = _mm256_hadd_pd(m.v[4 * g], m.v[4 * g + 1]);
    const __m256d t1 = _mm256_hadd_pd(m.v[4 * g + 2], m.v[4 * g + 3]);
    _mm256_store_pd(sums + 4 * g, _mm256_add_pd(_mm256_permute2f128_pd(t0, t1, 0x20),
                                                _mm256_permute2f128_pd(t0, t1, 0x31)));
  }
  s.count += count;
  s.total += sums[0];
  for (int k = 0; k < 3; ++k) s.sx[k] += sums[1 + k], s.sy[k] += sums[4 + k];
  for (int k = 0; k < 9; ++k) s.yx[k] += sums[7 + k];
  for (int k = 0; k < 6; ++k) s.xx[k] += sums[16 + k], s.yy[k] += sums[22 + k];
}

/// Interleaves four columns back (the inverse of load4) into three registers.
OSTEOSCALE_AVX2_BODY void interleave4(const Columns4& v, __m256d& a, __m256d& b, __m256d& c) {
  const __m256d tx = _mm256_permute4x64_pd(v.c0, _MM_SHUFFLE(1, 2, 3, 0));  // x0 x3 x2 x1
  const __m256d ty = _mm256_permute_pd(v.c1, 0b0101);                        // y1 y0 y3 y2
  const __m256d tz = _mm256_permute4x64_pd(v.c2, _MM_SHUFFLE(3, 0, 1, 2));  // z2 z1 z0 z3
  a = _mm256_blend_pd(_mm256_blend_pd(tx, ty, 0b0010), tz, 0b0100);
  b = _mm256_blend_pd(_mm256_blend_pd(ty, tz, 0b0010), tx, 0b0100);
  c = _mm256_blend_pd(_mm256_blend_pd(tz, tx, 0b0010), ty, 0b0100);
}

/// Stores four columns; NonTemporal: with streaming stores (p 32-byte aligned), for
/// output that is not read again soon.
template <bool NonTemporal = false>
OSTEOSCALE_AVX2_BODY void store4(double* p, const Columns4& v) {
  __m256d abc[3];
  interleave4(v, abc[0], abc[1], abc[2]);
  for (int k = 0; k < 3; ++k) {
    if constexpr (NonTemporal) {
      _mm256_stream_pd(p + 4 * k, abc[k]);
    } else {
      _mm256_storeu_pd(p + 4 * k, abc[k]);
    }
  }
}

/// r = A x + v - y on four columns; returns w^2 |r|^2 where w != 0 (a missing landmark
/// stays out, even with NaN coordinates).
OSTEOSCALE_AVX2_BODY __m256d residual4(const __m256d* A, const __m256d* v, const Columns4& X, const Columns4& Y,
                                       __m256d wv, Columns4& R) {
  R.c0 = _mm256_fmadd_pd(A[0], X.c0, _mm256_fmadd_pd(A[1], X.c1, _mm256_fmadd_pd(A[2], X.c2, _mm256_sub_pd(v[0], Y.c0))));
  R.c1 = _mm256_fmadd_pd(A[3], X.c0, _mm256_fmadd_pd(A[4], X.c1, _mm256_fmadd_pd(A[5], X.c2, _mm256_sub_pd(v[1], Y.c1))));
  R.c2 = _mm256_fmadd_pd(A[6], X.c0, _mm256_fmadd_pd(A[7], X.c1, _mm256_fmadd_pd(A[8], X.c2, _mm256_sub_pd(v[2], Y.c2))));
  const __m256d d2 = _mm256_fmadd_pd(R.c0, R.c0, _mm256_fmadd_pd(R.c1, R.c1, _mm256_mul_pd(R.c2, R.c2)));
  const __m256d w2 = _mm256_mul_pd(wv, wv);
  return _mm256_andnot_pd(_mm256_cmp_pd(w2, _mm256_setzero_pd(), _CMP_EQ_OQ), _mm256_mul_pd(w2, d2));
}

OSTEOSCALE_AVX2_BODY double residualsBody(const ResidualMap& m, const double* x, const double* y, const double* w,
                                          std::ptrdiff_t n, double* r) {
  const __m256d zero = _mm256_setzero_pd();
  __m256d A[9];
  for (int k = 0; k < 9; ++k) A[k] = _mm256_set1_pd(m.A[k]);
  const __m256d v[3] = {_mm256_set1_pd(m.v[0]), _mm256_set1_pd(m.v[1]), _mm256_set1_pd(m.v[2])};
  __m256d sum = zero;
  std::ptrdiff_t i = 0;
  for (; i + 4 <= n; i += 4) {
    Columns4 R;
    sum = _mm256_add_pd(sum, residual4(A, v, load4(x + 3 * i), load4(y + 3 * i), _mm256_loadu_pd(w + i), R));
    store4(r + 3 * i, R);
  }
  if (i < n) {
    // The last 1 to 3 columns under masks: nothing past the end is read or written.
    const std::ptrdiff_t rest = n - i, doubles = 3 * rest;
    Columns4 R;
    sum = _mm256_add_pd(sum, residual4(A, v, loadTail(x + 3 * i, rest), loadTail(y + 3 * i, rest),
                                       _mm256_maskload_pd(w + i, firstLanes(rest)), R));
    __m256d a, b, c;
    interleave4(R, a, b, c);
    double* out = r + 3 * i;
    _mm256_maskstore_pd(out, firstLanes(doubles), a);
    if (doubles > 4) _mm256_maskstore_pd(out + 4, firstLanes(doubles - 4), b);
    if (doubles > 8) _mm256_maskstore_pd(out + 8, firstLanes(doubles - 8), c);
  }
  return sum4(sum);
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
    store4<true>(out + 3 * i, Y);
  }
  _mm_sfence();  // the streamed stores are visible before the result is read
  for (; i < n; ++i) transformOne(m, in + 3 * i, out + 3 * i);
}

bool cpuHasAvx512vl() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl"); }

}  // namespace

AccumulateFn accumulateShiftedSumsAvx2() {
  if (!cpuRunsAvx2Kernels()) return nullptr;
  return cpuHasAvx512vl() ? &accumulateAvx512vl : &accumulateAvx2;
}
StreamingTransformFn transformStreamingAvx2() { return cpuRunsAvx2Kernels() ? &transformStreaming : nullptr; }

ResidualFn computeResidualsAvx2() {
  if (!cpuRunsAvx2Kernels()) return nullptr;
  return cpuHasAvx512vl() ? &residualsAvx512vl : &residualsAvx2;
}

}  // namespace osteoscale::detail
