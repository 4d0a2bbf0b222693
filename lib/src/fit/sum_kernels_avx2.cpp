// AVX2/FMA versions of the fit's two O(n) loops, four landmarks per step, and an AVX-512F
// version of the unweighted residual loop, eight per step. Compiled with per-function
// target attributes, and called only after the CPU has been asked, so the library still
// runs on any x86-64. Nothing from a header with inline functions is used here besides
// the intrinsics, so no AVX2 code can leak into other translation units.

#include "sum_kernels.h"

#include <cstdint>
#include <cstdlib>
#include <immintrin.h>

// The bodies need AVX2 and FMA; each is inlined into two entry points, one for AVX2 and
// one that may also use the 32 vector registers of AVX-512VL, where fewer of the moment
// loop's 27 running sums spill. The eight-lane bodies need AVX-512F.
#define OSTEOSCALE_AVX2 __attribute__((target("avx2,fma")))
#define OSTEOSCALE_AVX2_BODY __attribute__((target("avx2,fma"), always_inline)) inline
#define OSTEOSCALE_AVX512VL __attribute__((target("avx2,fma,avx512f,avx512vl")))
#define OSTEOSCALE_AVX512_BODY __attribute__((target("avx2,fma,avx512f,avx512vl"), always_inline)) inline

namespace osteoscale::detail {

namespace {

/// Four xyz columns (12 doubles at p) as three registers of x, y and z.
struct Columns4 {
  __m256d c0, c1, c2;
};

/// 128-bit halves of two 128-bit loads: [p[0] p[1] | p[6] p[7]].
OSTEOSCALE_AVX2 inline __m256d loadHalves(const double* p) {
  return _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p)), _mm_loadu_pd(p + 6), 1);
}

/// Loaded as halves, the four columns are a = [x0 y0 | x2 y2], b = [z0 x1 | z2 x3] and
/// c = [y1 z1 | y3 z3], and each coordinate is one in-lane shuffle away: three shuffles
/// instead of the nine blends and lane-crossing permutes that full-width loads need,
/// which made the residual loop shuffle-bound rather than multiply-bound.
OSTEOSCALE_AVX2 inline Columns4 fromHalves(__m256d a, __m256d b, __m256d c) {
  return {_mm256_shuffle_pd(a, b, 0b1010), _mm256_shuffle_pd(a, c, 0b0101), _mm256_shuffle_pd(b, c, 0b1010)};
}

OSTEOSCALE_AVX2 inline Columns4 load4(const double* p) {
  return fromHalves(loadHalves(p), loadHalves(p + 2), loadHalves(p + 4));
}

/// Lane masks for the first k of 4 lanes, k = 0..4.
OSTEOSCALE_AVX2 inline __m256i firstLanes(std::ptrdiff_t k) {
  const __m256i index = _mm256_set_epi64x(3, 2, 1, 0);
  return _mm256_cmpgt_epi64(_mm256_set1_epi64x(k), index);
}

/// The pair p[offset], p[offset + 1], each lane read only if before p[doubles], else 0.
OSTEOSCALE_AVX2 inline __m128d loadPairBefore(const double* p, std::ptrdiff_t offset, std::ptrdiff_t doubles) {
  const __m128i mask = _mm_cmpgt_epi64(_mm_set1_epi64x(doubles - offset), _mm_set_epi64x(1, 0));
  return _mm_maskload_pd(p + offset, mask);
}

/// loadHalves(p + offset), each lane read only if before p[doubles], else 0.
OSTEOSCALE_AVX2 inline __m256d loadHalvesBefore(const double* p, std::ptrdiff_t offset, std::ptrdiff_t doubles) {
  return _mm256_insertf128_pd(_mm256_castpd128_pd256(loadPairBefore(p, offset, doubles)),
                              loadPairBefore(p, offset + 6, doubles), 1);
}

/// The last 1 to 3 columns as load4 gives them, zero in the lanes past the end: the same
/// halves, each read under a mask so nothing past the end is touched (rather than through
/// a padded copy, which would be read back in halves of just-stored registers).
OSTEOSCALE_AVX2 inline Columns4 loadTail(const double* p, std::ptrdiff_t columns) {
  const std::ptrdiff_t doubles = 3 * columns;
  return fromHalves(loadHalvesBefore(p, 0, doubles), loadHalvesBefore(p, 2, doubles), loadHalvesBefore(p, 4, doubles));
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

/// sum + term, or term alone for the first (sum is then unset).
template <bool First>
OSTEOSCALE_AVX2_BODY __m256d addTerm(__m256d sum, __m256d term) {
  return First ? term : _mm256_add_pd(sum, term);
}
/// sum + a b, or a b alone for the first.
template <bool First>
OSTEOSCALE_AVX2_BODY __m256d addProduct(__m256d a, __m256d b, __m256d sum) {
  return First ? _mm256_mul_pd(a, b) : _mm256_fmadd_pd(a, b, sum);
}

/// Adds four columns' terms; First: sets the lanes to them instead, so the running sums
/// need no zeroing (in memory, as several of them spill, that was a 900-byte rep stos of
/// ~13 % of a 6-landmark pass). keep: all-ones lanes are used, zero lanes dropped (a missing
/// landmark, whose coordinates may be NaN, or a lane past the end): their differences and
/// weight are cleared bit-wise, so not even a NaN reaches the sums. Unweighted: every
/// weight is the same, so the terms are summed unweighted and scaled once at the end;
/// the seven multiplications by w^2 were a quarter of the loop's multiply pipe.
template <bool Masked, bool Unweighted, bool First>
OSTEOSCALE_AVX2_BODY void addColumns(MomentLanes& m, const Columns4& X, const Columns4& Y, __m256d w2, __m256d keep,
                                     const __m256d* ox, const __m256d* oy) {
  __m256d dx[3] = {_mm256_sub_pd(X.c0, ox[0]), _mm256_sub_pd(X.c1, ox[1]), _mm256_sub_pd(X.c2, ox[2])};
  __m256d dy[3] = {_mm256_sub_pd(Y.c0, oy[0]), _mm256_sub_pd(Y.c1, oy[1]), _mm256_sub_pd(Y.c2, oy[2])};
  if (Masked) {
    w2 = _mm256_and_pd(w2, keep);
    for (int k = 0; k < 3; ++k) dx[k] = _mm256_and_pd(dx[k], keep), dy[k] = _mm256_and_pd(dy[k], keep);
  }
  __m256d wx[3], wy[3];
  for (int k = 0; k < 3; ++k) {
    wx[k] = Unweighted ? dx[k] : _mm256_mul_pd(w2, dx[k]);
    wy[k] = Unweighted ? dy[k] : _mm256_mul_pd(w2, dy[k]);
  }
  if (!Unweighted) m.v[0] = addTerm<First>(m.v[0], w2);  // else the count, scaled at the end
  for (int k = 0; k < 3; ++k) {
    m.v[1 + k] = addTerm<First>(m.v[1 + k], wx[k]);
    m.v[4 + k] = addTerm<First>(m.v[4 + k], wy[k]);
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m.v[7 + 3 * r + c] = addProduct<First>(dy[r], wx[c], m.v[7 + 3 * r + c]);
  }
  static constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
  for (int k = 0; k < 6; ++k) {
    m.v[16 + k] = addProduct<First>(dx[kRow[k]], wx[kCol[k]], m.v[16 + k]);
    m.v[22 + k] = addProduct<First>(dy[kRow[k]], wy[kCol[k]], m.v[22 + k]);
  }
}

/// True when all n weights equal w[0] and w[0] > 0 (n >= 1): the unweighted case, by far
/// the most common, found with one compare per four weights.
OSTEOSCALE_AVX2_BODY bool allWeightsEqualPositive(const double* w, std::ptrdiff_t n) {
  if (!(w[0] > 0.0)) return false;
  const __m256d w0 = _mm256_set1_pd(w[0]);
  __m256d differs = _mm256_setzero_pd();
  std::ptrdiff_t i = 0;
  for (; i + 4 <= n; i += 4) differs = _mm256_or_pd(differs, _mm256_cmp_pd(_mm256_loadu_pd(w + i), w0, _CMP_NEQ_UQ));
  bool equal = _mm256_movemask_pd(differs) == 0;
  for (; i < n; ++i) equal &= w[i] == w[0];
  return equal;
}

/// The loop's running state besides the sums.
struct MomentLoopState {
  __m256d sign_bits;       // of every weight, OR-ed
  std::ptrdiff_t count = 0;  // landmarks with w != 0
};

/// Columns i to i + 3.
template <bool Unweighted, bool First>
OSTEOSCALE_AVX2_BODY void addGroup(MomentLanes& m, const double* x, const double* y, const double* w, std::ptrdiff_t i,
                                   const __m256d* ox, const __m256d* oy, MomentLoopState& state) {
  if (Unweighted) {
    const __m256d one = _mm256_set1_pd(1.0);
    addColumns<false, true, First>(m, load4(x + 3 * i), load4(y + 3 * i), one, one, ox, oy);
    state.count += 4;
    return;
  }
  const __m256d wv = _mm256_loadu_pd(w + i);
  state.sign_bits = _mm256_or_pd(state.sign_bits, wv);
  const __m256d w2 = _mm256_mul_pd(wv, wv);
  // Unordered-or-not-equal: a NaN weight is kept, so that it poisons the sums and the
  // caller's check finds it.
  const __m256d keep = _mm256_cmp_pd(w2, _mm256_setzero_pd(), _CMP_NEQ_UQ);
  const int kept = _mm256_movemask_pd(keep);
  if (kept == 0b1111) {
    addColumns<false, false, First>(m, load4(x + 3 * i), load4(y + 3 * i), w2, keep, ox, oy);
  } else {
    addColumns<true, false, First>(m, load4(x + 3 * i), load4(y + 3 * i), w2, keep, ox, oy);
  }
  state.count += __builtin_popcount(static_cast<unsigned>(kept));
}

/// The last 1 to 3 columns, from i, under masks.
template <bool Unweighted, bool First>
OSTEOSCALE_AVX2_BODY void addTail(MomentLanes& m, const double* x, const double* y, const double* w, std::ptrdiff_t i,
                                  std::ptrdiff_t rest, const __m256d* ox, const __m256d* oy, MomentLoopState& state) {
  const __m256d wv = _mm256_maskload_pd(w + i, firstLanes(rest));
  state.sign_bits = _mm256_or_pd(state.sign_bits, wv);
  const __m256d w2 = Unweighted ? _mm256_set1_pd(1.0) : _mm256_mul_pd(wv, wv);
  const __m256d keep = _mm256_and_pd(_mm256_cmp_pd(w2, _mm256_setzero_pd(), _CMP_NEQ_UQ),
                                     _mm256_castsi256_pd(firstLanes(rest)));
  addColumns<true, Unweighted, First>(m, loadTail(x + 3 * i, rest), loadTail(y + 3 * i, rest), w2, keep, ox, oy);
  state.count += __builtin_popcount(static_cast<unsigned>(_mm256_movemask_pd(keep)));
}

/// The moment loop; Unweighted when every weight is w[0] > 0 (w2 then scales the sums).
/// n >= 1: the first group (or the tail, if n < 4) sets the running sums.
template <bool Unweighted>
OSTEOSCALE_AVX2_BODY void accumulateBody(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                         const double* origin_x, const double* origin_y, ShiftedSums& s) {
  const __m256d ox[3] = {_mm256_set1_pd(origin_x[0]), _mm256_set1_pd(origin_x[1]), _mm256_set1_pd(origin_x[2])};
  const __m256d oy[3] = {_mm256_set1_pd(origin_y[0]), _mm256_set1_pd(origin_y[1]), _mm256_set1_pd(origin_y[2])};
  MomentLanes m;
  if (Unweighted) m.v[0] = _mm256_setzero_pd();  // not summed (see addColumns)
  MomentLoopState state;
  state.sign_bits = _mm256_setzero_pd();
  std::ptrdiff_t i = 0;
  if (n < 4) {
    addTail<Unweighted, true>(m, x, y, w, 0, n, ox, oy, state);
    i = n;
  } else {
    addGroup<Unweighted, true>(m, x, y, w, 0, ox, oy, state);
    for (i = 4; i + 4 <= n; i += 4) addGroup<Unweighted, false>(m, x, y, w, i, ox, oy, state);
    if (i < n) addTail<Unweighted, false>(m, x, y, w, i, n - i, ox, oy, state);
  }
  const std::ptrdiff_t count = state.count;
  const __m256d sign_bits = state.sign_bits;
  // Horizontal sums four at a time: pairwise adds, then the two halves.
  alignas(32) double sums[28];
  for (int g = 0; g < 7; ++g) {
    const __m256d t0 = _mm256_hadd_pd(m.v[4 * g], m.v[4 * g + 1]);
    const __m256d t1 = _mm256_hadd_pd(m.v[4 * g + 2], m.v[4 * g + 3]);
    _mm256_store_pd(sums + 4 * g, _mm256_add_pd(_mm256_permute2f128_pd(t0, t1, 0x20),
                                                _mm256_permute2f128_pd(t0, t1, 0x31)));
  }
  if (Unweighted) {
    const double w2 = w[0] * w[0];
    if (w2 != 1.0) {
      for (double& sum : sums) sum *= w2;
    }
    sums[0] = static_cast<double>(count) * w2;
  }
  s.count = count;
  s.equal_weights = Unweighted;
  s.negative_sign_seen = _mm256_movemask_pd(sign_bits) != 0;
  s.total = sums[0];
  for (int k = 0; k < 3; ++k) s.sx[k] = sums[1 + k], s.sy[k] = sums[4 + k];
  for (int k = 0; k < 9; ++k) s.yx[k] = sums[7 + k];
  for (int k = 0; k < 6; ++k) s.xx[k] = sums[16 + k], s.yy[k] = sums[22 + k];
}

OSTEOSCALE_AVX2_BODY void accumulateAny(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                        const double* ox, const double* oy, ShiftedSums& s) {
  if (n <= 0) {
    accumulateShiftedSumsPortable(x, y, w, n, ox, oy, s);  // all zero
    return;
  }
  if (allWeightsEqualPositive(w, n)) {
    accumulateBody<true>(x, y, w, n, ox, oy, s);
  } else {
    accumulateBody<false>(x, y, w, n, ox, oy, s);
  }
}

/// Four columns back in memory order, the inverse of load4: to the halves a, b, c, which
/// two lane permutes per register put in memory order.
OSTEOSCALE_AVX2_BODY void interleave4(const Columns4& v, __m256d* out) {
  const __m256d a = _mm256_unpacklo_pd(v.c0, v.c1);          // x0 y0 | x2 y2
  const __m256d b = _mm256_shuffle_pd(v.c2, v.c0, 0b1010);   // z0 x1 | z2 x3
  const __m256d c = _mm256_unpackhi_pd(v.c1, v.c2);          // y1 z1 | y3 z3
  out[0] = _mm256_permute2f128_pd(a, b, 0x20);
  out[1] = _mm256_permute2f128_pd(c, a, 0x30);
  out[2] = _mm256_permute2f128_pd(b, c, 0x31);
}

/// Stores four columns. NonTemporal: with streaming stores (p 32-byte aligned), for output
/// that is not read again soon.
template <bool NonTemporal = false>
OSTEOSCALE_AVX2_BODY void store4(double* p, const Columns4& v) {
  __m256d out[3];
  interleave4(v, out);
  for (int k = 0; k < 3; ++k) {
    if constexpr (NonTemporal) {
      _mm256_stream_pd(p + 4 * k, out[k]);
    } else {
      _mm256_storeu_pd(p + 4 * k, out[k]);
    }
  }
}

/// A x + c on four columns (A row-major, one register of c per row): the transform's map
/// (c = v) and the residual's (c = v - y).
OSTEOSCALE_AVX2_BODY Columns4 affine4(const __m256d* A, const Columns4& X, const __m256d* c) {
  Columns4 out;
  out.c0 = _mm256_fmadd_pd(A[0], X.c0, _mm256_fmadd_pd(A[1], X.c1, _mm256_fmadd_pd(A[2], X.c2, c[0])));
  out.c1 = _mm256_fmadd_pd(A[3], X.c0, _mm256_fmadd_pd(A[4], X.c1, _mm256_fmadd_pd(A[5], X.c2, c[1])));
  out.c2 = _mm256_fmadd_pd(A[6], X.c0, _mm256_fmadd_pd(A[7], X.c1, _mm256_fmadd_pd(A[8], X.c2, c[2])));
  return out;
}

/// r = A x + v - y on four columns; returns |r|^2, times w^2 where w != 0 (a missing
/// landmark stays out, even with NaN coordinates) unless Unweighted.
template <bool Unweighted>
OSTEOSCALE_AVX2_BODY __m256d residual4(const __m256d* A, const __m256d* v, const Columns4& X, const Columns4& Y,
                                       __m256d wv, Columns4& R) {
  const __m256d v_minus_y[3] = {_mm256_sub_pd(v[0], Y.c0), _mm256_sub_pd(v[1], Y.c1), _mm256_sub_pd(v[2], Y.c2)};
  R = affine4(A, X, v_minus_y);
  const __m256d d2 = _mm256_fmadd_pd(R.c0, R.c0, _mm256_fmadd_pd(R.c1, R.c1, _mm256_mul_pd(R.c2, R.c2)));
  if (Unweighted) return d2;
  const __m256d w2 = _mm256_mul_pd(wv, wv);
  return _mm256_andnot_pd(_mm256_cmp_pd(w2, _mm256_setzero_pd(), _CMP_EQ_OQ), _mm256_mul_pd(w2, d2));
}

template <bool Unweighted>
OSTEOSCALE_AVX2_BODY double residualsBody(const ResidualMap& m, const double* x, const double* y, const double* w,
                                          std::ptrdiff_t n, double* r) {
  const __m256d zero = _mm256_setzero_pd();
  __m256d A[9];
  for (int k = 0; k < 9; ++k) A[k] = _mm256_set1_pd(m.A[k]);
  const __m256d v[3] = {_mm256_set1_pd(m.v[0]), _mm256_set1_pd(m.v[1]), _mm256_set1_pd(m.v[2])};
  __m256d sum = zero;
  std::ptrdiff_t i = 0;
  if constexpr (Unweighted) {
    // No weights to match to landmarks: A x + v is interleaved back to memory order, and
    // the targets are subtracted as they lie (three full loads), not shuffled like the
    // sources; |r|^2 is summed over the lanes as they are. Six shuffles fewer per four
    // landmarks, which bound this loop.
    __m256d squares[3] = {zero, zero, zero};
    for (; i + 4 <= n; i += 4) {
      __m256d mapped[3];
      interleave4(affine4(A, load4(x + 3 * i), v), mapped);
      for (int k = 0; k < 3; ++k) {
        const __m256d residual = _mm256_sub_pd(mapped[k], _mm256_loadu_pd(y + 3 * i + 4 * k));
        _mm256_storeu_pd(r + 3 * i + 4 * k, residual);
        squares[k] = _mm256_fmadd_pd(residual, residual, squares[k]);
      }
    }
    sum = _mm256_add_pd(squares[0], _mm256_add_pd(squares[1], squares[2]));
  } else {
    for (; i + 4 <= n; i += 4) {
      Columns4 R;
      sum = _mm256_add_pd(sum, residual4<false>(A, v, load4(x + 3 * i), load4(y + 3 * i), _mm256_loadu_pd(w + i), R));
      store4(r + 3 * i, R);
    }
  }
  if (i < n) {
    // The last 1 to 3 columns: nothing past the end is read or written, and the padding
    // lanes (zero coordinates) are kept out of the sum.
    const std::ptrdiff_t rest = n - i, doubles = 3 * rest;
    const Columns4 X = loadTail(x + 3 * i, rest), Y = loadTail(y + 3 * i, rest);
    Columns4 R;
    if (Unweighted) {
      const __m256d d2 = residual4<true>(A, v, X, Y, zero, R);
      sum = _mm256_add_pd(sum, _mm256_and_pd(d2, _mm256_castsi256_pd(firstLanes(rest))));
    } else {
      sum = _mm256_add_pd(sum, residual4<false>(A, v, X, Y, _mm256_maskload_pd(w + i, firstLanes(rest)), R));
    }
    __m256d out[3];
    interleave4(R, out);
    for (std::ptrdiff_t k = 0; k < 3; ++k) {
      const std::ptrdiff_t left = doubles - 4 * k;
      if (left > 0) _mm256_maskstore_pd(r + 3 * i + 4 * k, firstLanes(left), out[k]);
    }
  }
  return sum4(sum);
}

OSTEOSCALE_AVX2_BODY double residualsAny(const ResidualMap& m, const double* x, const double* y, const double* w,
                                         std::ptrdiff_t n, double* r) {
  return w ? residualsBody<false>(m, x, y, w, n, r) : residualsBody<true>(m, x, y, w, n, r);
}

// --- The unweighted residual loop on eight lanes (AVX-512F) ---------------------------
// On the CI machine (AMD EPYC, Zen 5) a 512-bit multiply-add or permute issues at the rate
// of a 256-bit one, and this loop's pace is set by how many it issues: eight lanes halve them.
// From kEightLaneMinColumns columns on; below, the four-lane loop's smaller fixed costs win.
constexpr std::ptrdiff_t kEightLaneMinColumns = 64;

/// Eight xyz columns as three registers of x, y and z.
struct Columns8 {
  __m512d c[3];
};

/// The 24 doubles of eight columns, as three registers a, b, c (elements 0-7, 8-15,
/// 16-23), to x, y and z: coordinate k of column j is element 3 j + k. A two-source permute
/// takes the elements below 16 (from a and b), a masked permute the rest (from c).
OSTEOSCALE_AVX512_BODY Columns8 fromMemoryOrder8(__m512d a, __m512d b, __m512d c) {
  // _mm512_set_epi64 lists lanes 7 down to 0; the lanes the second permute replaces are 0.
  const __m512i ab0 = _mm512_set_epi64(0, 0, 15, 12, 9, 6, 3, 0), c0 = _mm512_set_epi64(5, 2, 0, 0, 0, 0, 0, 0);
  const __m512i ab1 = _mm512_set_epi64(0, 0, 0, 13, 10, 7, 4, 1), c1 = _mm512_set_epi64(6, 3, 0, 0, 0, 0, 0, 0);
  const __m512i ab2 = _mm512_set_epi64(0, 0, 0, 14, 11, 8, 5, 2), c2 = _mm512_set_epi64(7, 4, 1, 0, 0, 0, 0, 0);
  Columns8 X;
  X.c[0] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(a, ab0, b), 0b11000000, c0, c);
  X.c[1] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(a, ab1, b), 0b11100000, c1, c);
  X.c[2] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(a, ab2, b), 0b11100000, c2, c);
  return X;
}

/// The inverse: x, y, z of eight columns back to memory order, out[0..2] = elements 0-7,
/// 8-15, 16-23. x and y by a two-source permute, z into its lanes by a masked one.
OSTEOSCALE_AVX512_BODY void toMemoryOrder8(const Columns8& v, __m512d* out) {
  // Indices into (x, y): 0-7 = x_j, 8-15 = y_j; into z: j.
  const __m512i xy0 = _mm512_set_epi64(10, 2, 0, 9, 1, 0, 8, 0), z0 = _mm512_set_epi64(0, 0, 1, 0, 0, 0, 0, 0);
  const __m512i xy1 = _mm512_set_epi64(5, 0, 12, 4, 0, 11, 3, 0), z1 = _mm512_set_epi64(0, 4, 0, 0, 3, 0, 0, 2);
  const __m512i xy2 = _mm512_set_epi64(0, 15, 7, 0, 14, 6, 0, 13), z2 = _mm512_set_epi64(7, 0, 0, 6, 0, 0, 5, 0);
  out[0] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(v.c[0], xy0, v.c[1]), 0b00100100, z0, v.c[2]);
  out[1] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(v.c[0], xy1, v.c[1]), 0b01001001, z1, v.c[2]);
  out[2] = _mm512_mask_permutexvar_pd(_mm512_permutex2var_pd(v.c[0], xy2, v.c[1]), 0b10010010, z2, v.c[2]);
}

/// Mask of the first k (clamped to 0..8) of eight lanes.
OSTEOSCALE_AVX512_BODY __mmask8 firstLanes8(std::ptrdiff_t k) {
  return static_cast<__mmask8>(k >= 8 ? 0xFF : k <= 0 ? 0 : (1u << static_cast<unsigned>(k)) - 1u);
}

/// r = A x + v - y for every column, as residualsBody<true> (no weights), eight at a time;
/// the last 1 to 7 under masks, so nothing past the end is read or written.
OSTEOSCALE_AVX512_BODY double unweightedResiduals8(const ResidualMap& m, const double* x, const double* y,
                                                   std::ptrdiff_t n, double* r) {
  __m512d A[9];
  for (int k = 0; k < 9; ++k) A[k] = _mm512_set1_pd(m.A[k]);
  const __m512d v[3] = {_mm512_set1_pd(m.v[0]), _mm512_set1_pd(m.v[1]), _mm512_set1_pd(m.v[2])};
  __m512d squares[3] = {_mm512_setzero_pd(), _mm512_setzero_pd(), _mm512_setzero_pd()};
  for (std::ptrdiff_t i = 0; i < n; i += 8) {
    const std::ptrdiff_t doubles = 3 * (n - i);  // left from column i on
    const bool full = doubles >= 24;
    const double* xi = x + 3 * i;
    __m512d in[3];
    for (int k = 0; k < 3; ++k) {
      in[k] = full ? _mm512_loadu_pd(xi + 8 * k) : _mm512_maskz_loadu_pd(firstLanes8(doubles - 8 * k), xi + 8 * k);
    }
    const Columns8 X = fromMemoryOrder8(in[0], in[1], in[2]);
    Columns8 P;  // A x + v
    for (int row = 0; row < 3; ++row) {
      const __m512d partial = _mm512_fmadd_pd(A[3 * row + 2], X.c[2], v[row]);
      P.c[row] = _mm512_fmadd_pd(A[3 * row], X.c[0], _mm512_fmadd_pd(A[3 * row + 1], X.c[1], partial));
    }
    __m512d mapped[3];
    toMemoryOrder8(P, mapped);
    for (int k = 0; k < 3; ++k) {
      const __mmask8 lanes = full ? 0xFF : firstLanes8(doubles - 8 * k);
      // Past the end, the residual is 0 (maskz), so it adds nothing to the sum.
      const __m512d residual = _mm512_maskz_sub_pd(lanes, mapped[k], _mm512_maskz_loadu_pd(lanes, y + 3 * i + 8 * k));
      _mm512_mask_storeu_pd(r + 3 * i + 8 * k, lanes, residual);
      squares[k] = _mm512_fmadd_pd(residual, residual, squares[k]);
    }
  }
  const __m512d sum = _mm512_add_pd(squares[0], _mm512_add_pd(squares[1], squares[2]));
  // The halves by masked extracts: GCC 12's unmasked one (behind _mm512_castpd512_pd256 and
  // _mm512_reduce_add_pd) passes an undefined operand that it then warns about.
  return sum4(_mm256_add_pd(_mm512_maskz_extractf64x4_pd(0xF, sum, 0), _mm512_maskz_extractf64x4_pd(0xF, sum, 1)));
}

OSTEOSCALE_AVX2 void accumulateAvx2(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                    const double* ox, const double* oy, ShiftedSums& s) {
  accumulateAny(x, y, w, n, ox, oy, s);
}
OSTEOSCALE_AVX512VL void accumulateAvx512vl(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                            const double* ox, const double* oy, ShiftedSums& s) {
  accumulateAny(x, y, w, n, ox, oy, s);
}
OSTEOSCALE_AVX2 double residualsAvx2(const ResidualMap& m, const double* x, const double* y, const double* w,
                                     std::ptrdiff_t n, double* r) {
  return residualsAny(m, x, y, w, n, r);
}
OSTEOSCALE_AVX512VL double residualsAvx512vl(const ResidualMap& m, const double* x, const double* y, const double* w,
                                             std::ptrdiff_t n, double* r) {
  if (!w && n >= kEightLaneMinColumns) return unweightedResiduals8(m, x, y, n, r);
  return residualsAny(m, x, y, w, n, r);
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
  const __m256d v[3] = {_mm256_set1_pd(m.v[0]), _mm256_set1_pd(m.v[1]), _mm256_set1_pd(m.v[2])};
  for (; i + 4 <= n; i += 4) {
    // Read before written: in place is safe.
    store4<true>(out + 3 * i, affine4(A, load4(in + 3 * i), v));
  }
  _mm_sfence();  // the streamed stores are visible before the result is read
  for (; i < n; ++i) transformOne(m, in + 3 * i, out + 3 * i);
}

}  // namespace

bool cpuHasAvx512vl() {
  static const bool has = [] {
    // =1 keeps the AVX2 versions on an AVX-512 CPU (a test runs the suites so).
    if (const char* off = std::getenv("OSTEOSCALE_NO_AVX512"); off && *off && *off != '0') return false;
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl");
  }();
  return has;
}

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
