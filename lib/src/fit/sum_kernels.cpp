#include "sum_kernels.h"

#include <cmath>
#include <cstdlib>


namespace osteoscale::detail {

void accumulateShiftedSumsPortable(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                   const double* ox, const double* oy, ShiftedSums& s) {
  // Locals, not the struct's arrays, so the compiler keeps the sums in registers.
  double total = 0.0;
  double sx0 = 0.0, sx1 = 0.0, sx2 = 0.0, sy0 = 0.0, sy1 = 0.0, sy2 = 0.0;
  double c00 = 0.0, c01 = 0.0, c02 = 0.0, c10 = 0.0, c11 = 0.0, c12 = 0.0, c20 = 0.0, c21 = 0.0, c22 = 0.0;
  double a00 = 0.0, a01 = 0.0, a02 = 0.0, a11 = 0.0, a12 = 0.0, a22 = 0.0;
  double b00 = 0.0, b01 = 0.0, b02 = 0.0, b11 = 0.0, b12 = 0.0, b22 = 0.0;
  std::ptrdiff_t count = 0;
  bool negative = false;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    negative |= std::signbit(w[i]);
    const double w2 = w[i] * w[i];
    if (w2 == 0.0) continue;  // missing: its coordinates may be NaN
    ++count;
    const double* xi = x + 3 * i;
    const double* yi = y + 3 * i;
    const double dx0 = xi[0] - ox[0], dx1 = xi[1] - ox[1], dx2 = xi[2] - ox[2];
    const double dy0 = yi[0] - oy[0], dy1 = yi[1] - oy[1], dy2 = yi[2] - oy[2];
    const double wx0 = w2 * dx0, wx1 = w2 * dx1, wx2 = w2 * dx2;
    const double wy0 = w2 * dy0, wy1 = w2 * dy1, wy2 = w2 * dy2;
    total += w2;
    sx0 += wx0, sx1 += wx1, sx2 += wx2;
    sy0 += wy0, sy1 += wy1, sy2 += wy2;
    c00 += dy0 * wx0, c01 += dy0 * wx1, c02 += dy0 * wx2;
    c10 += dy1 * wx0, c11 += dy1 * wx1, c12 += dy1 * wx2;
    c20 += dy2 * wx0, c21 += dy2 * wx1, c22 += dy2 * wx2;
    a00 += dx0 * wx0, a01 += dx0 * wx1, a02 += dx0 * wx2, a11 += dx1 * wx1, a12 += dx1 * wx2, a22 += dx2 * wx2;
    b00 += dy0 * wy0, b01 += dy0 * wy1, b02 += dy0 * wy2, b11 += dy1 * wy1, b12 += dy1 * wy2, b22 += dy2 * wy2;
  }
  s.count = count;
  s.negative_sign_seen = negative;
  s.equal_weights = false;  // not looked for here
  s.total = total;
  const double sx[3] = {sx0, sx1, sx2}, sy[3] = {sy0, sy1, sy2};
  const double yx[9] = {c00, c01, c02, c10, c11, c12, c20, c21, c22};
  const double xx[6] = {a00, a01, a02, a11, a12, a22}, yy[6] = {b00, b01, b02, b11, b12, b22};
  for (int k = 0; k < 3; ++k) s.sx[k] = sx[k], s.sy[k] = sy[k];
  for (int k = 0; k < 9; ++k) s.yx[k] = yx[k];
  for (int k = 0; k < 6; ++k) s.xx[k] = xx[k], s.yy[k] = yy[k];
}

double computeResidualsPortable(const ResidualMap& m, const double* x, const double* y, const double* w,
                                std::ptrdiff_t n, double* r) {
  const double* A = m.A;
  double sum = 0.0;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const double x0 = x[3 * i], x1 = x[3 * i + 1], x2 = x[3 * i + 2];
    const double r0 = A[0] * x0 + A[1] * x1 + A[2] * x2 + m.v[0] - y[3 * i];
    const double r1 = A[3] * x0 + A[4] * x1 + A[5] * x2 + m.v[1] - y[3 * i + 1];
    const double r2 = A[6] * x0 + A[7] * x1 + A[8] * x2 + m.v[2] - y[3 * i + 2];
    const double d2 = r0 * r0 + r1 * r1 + r2 * r2;
    r[3 * i] = r0, r[3 * i + 1] = r1, r[3 * i + 2] = r2;
    const double w2 = w ? w[i] * w[i] : 1.0;
    if (w2 != 0.0) sum += w2 * d2;  // a missing landmark's NaN stays out
  }
  return sum;
}

bool cpuRunsAvx2Kernels() {
#if defined(OSTEOSCALE_AVX2_KERNELS)
  static const bool runs = [] {
    if (const char* off = std::getenv("OSTEOSCALE_NO_AVX2"); off && *off && *off != '0') return false;
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return runs;
#else
  return false;
#endif
}

AccumulateFn accumulateShiftedSums() {
  static const AccumulateFn avx2 = accumulateShiftedSumsAvx2();
  return avx2 ? avx2 : &accumulateShiftedSumsPortable;
}

ResidualFn computeResiduals() {
  static const ResidualFn avx2 = computeResidualsAvx2();
  return avx2 ? avx2 : &computeResidualsPortable;
}

#if !defined(OSTEOSCALE_AVX2_KERNELS)
bool cpuHasAvx512vl() { return false; }
StreamingTransformFn transformStreamingAvx2() { return nullptr; }
AccumulateFn accumulateShiftedSumsAvx2() { return nullptr; }
ResidualFn computeResidualsAvx2() { return nullptr; }
#endif

}  // namespace osteoscale::detail
