// The quaternion solver of quaternion_solver.cpp on vector lanes: fold_solver_lanes.inc,
// compiled here twice, for four AVX2 lanes and for eight AVX-512 lanes, each in its own
// namespace with its own helpers and target attributes. Only intrinsics are used here, so
// no AVX2 code can leak into other translation units.

#include "fold_solver.h"

#if defined(OSTEOSCALE_AVX2_KERNELS)

#include "sum_kernels.h"

#include <immintrin.h>

#include <limits>

#define OSTEOSCALE_AVX2 __attribute__((target("avx2,fma")))

namespace osteoscale::detail {

namespace {

// --- Four lanes: AVX2 (any x86-64 CPU with AVX2 and FMA) ------------------------------
namespace four {

#define LANE_BODY __attribute__((target("avx2,fma"), always_inline)) inline
#define LANE_ENTRY __attribute__((target("avx2,fma")))

constexpr int kLanes = 4;
constexpr unsigned kAllLanes = 0b1111;
using V = __m256d;
using M = __m256d;  // all-ones lanes

LANE_BODY V load(const double* p) { return _mm256_loadu_pd(p); }
LANE_BODY void store(double* p, V v) { _mm256_storeu_pd(p, v); }
LANE_BODY V splat(double x) { return _mm256_set1_pd(x); }
LANE_BODY V absv(V a) { return _mm256_andnot_pd(_mm256_set1_pd(-0.0), a); }
LANE_BODY V squareRoot(V a) { return _mm256_sqrt_pd(a); }
LANE_BODY M ge(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GE_OQ); }
LANE_BODY M gt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
LANE_BODY M le(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LE_OQ); }
LANE_BODY M both(M a, M b) { return _mm256_and_pd(a, b); }
LANE_BODY M either(M a, M b) { return _mm256_or_pd(a, b); }
LANE_BODY M butNot(M a, M b) { return _mm256_andnot_pd(b, a); }
LANE_BODY M noLanes() { return _mm256_setzero_pd(); }
LANE_BODY V select(M mask, V a, V b) { return _mm256_blendv_pd(b, a, mask); }
LANE_BODY unsigned bits(M mask) { return static_cast<unsigned>(_mm256_movemask_pd(mask)); }

#include "fold_solver_lanes.inc"

#undef LANE_BODY
#undef LANE_ENTRY

}  // namespace four

// --- Eight lanes: AVX-512F, where the CPU has it ---------------------------------------
// On the CI machine (AMD EPYC, Zen 5) a 512-bit operation issues at the rate of a
// 256-bit one: eight folds per step take little more time than four did.
namespace eight {

#define LANE_BODY __attribute__((target("avx2,fma,avx512f,avx512vl"), always_inline)) inline
#define LANE_ENTRY __attribute__((target("avx2,fma,avx512f,avx512vl")))

constexpr int kLanes = 8;
constexpr unsigned kAllLanes = 0xFF;
using V = __m512d;
using M = __mmask8;

LANE_BODY V load(const double* p) { return _mm512_loadu_pd(p); }
LANE_BODY void store(double* p, V v) { _mm512_storeu_pd(p, v); }
LANE_BODY V splat(double x) { return _mm512_set1_pd(x); }
LANE_BODY V absv(V a) { return _mm512_abs_pd(a); }
// Masked, all lanes: GCC 12's unmasked form passes an undefined operand it warns about.
LANE_BODY V squareRoot(V a) { return _mm512_maskz_sqrt_pd(0xFF, a); }
LANE_BODY M ge(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GE_OQ); }
LANE_BODY M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
LANE_BODY M le(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LE_OQ); }
LANE_BODY M both(M a, M b) { return static_cast<M>(a & b); }
LANE_BODY M either(M a, M b) { return static_cast<M>(a | b); }
LANE_BODY M butNot(M a, M b) { return static_cast<M>(a & ~b); }
LANE_BODY M noLanes() { return 0; }
LANE_BODY V select(M mask, V a, V b) { return _mm512_mask_blend_pd(mask, b, a); }
LANE_BODY unsigned bits(M mask) { return mask; }

#include "fold_solver_lanes.inc"

#undef LANE_BODY
#undef LANE_ENTRY

}  // namespace eight

}  // namespace

bool predictHeldOutAvx2(const HeldOutShared& shared, const HeldOutLanes& in, HeldOutResults& out) {
  using Kernel = void (*)(const HeldOutShared&, const HeldOutLanes&, HeldOutResults&);
  static const Kernel kernel = !cpuRunsAvx2Kernels() ? nullptr
                               : cpuHasAvx512vl()    ? &eight::heldOut
                                                     : &four::heldOut;
  if (!kernel) return false;
  kernel(shared, in, out);
  return true;
}

}  // namespace osteoscale::detail

#else

namespace osteoscale::detail {
bool predictHeldOutAvx2(const HeldOutShared&, const HeldOutLanes&, HeldOutResults&) { return false; }
}  // namespace osteoscale::detail

#endif
