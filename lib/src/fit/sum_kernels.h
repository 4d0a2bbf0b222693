#pragma once
// The two O(n) loops of a fit, over raw column-major 3 x n data: the shifted moment sums
// and the residual columns. A portable version of each, and an AVX2/FMA version chosen
// at run time where the CPU has it (x86-64 builds with GCC or Clang). Both visit the
// same terms; they differ only in the order of the additions. Private to the fit module.

#include <cstddef>

namespace osteoscale::detail {

/// Sums about the origin (ox, oy) over the columns with w != 0 (w^2 weights):
/// sum w^2, sum w^2 dx, sum w^2 dy, sum w^2 dy dx^T (row-major), and the upper
/// triangles (00, 01, 02, 11, 12, 22) of sum w^2 dx dx^T and sum w^2 dy dy^T.
/// The loops write every member; nothing is initialised here, as clearing the 30 values
/// first was a measurable part of a 6-landmark fit.
struct ShiftedSums {
  std::ptrdiff_t count;
  /// Some weight had its sign bit set (a negative weight, or -0): the caller then checks
  /// the weights exactly, so the fit needs no second pass over them to reject w < 0.
  bool negative_sign_seen;
  /// Every weight was the same w > 0 (found by the AVX2 loop only; the portable one
  /// says false): the residual pass may then skip the weights.
  bool equal_weights;
  double total;
  double sx[3];
  double sy[3];
  double yx[9];
  double xx[6];
  double yy[6];
};

/// The affine map of a residual pass, r = A x + v - y, A row-major.
struct ResidualMap {
  double A[9];
  double v[3];
};

using AccumulateFn = void (*)(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                              const double* ox, const double* oy, ShiftedSums& sums);
/// Writes r_i (3 per column); returns sum over w_i != 0 of w_i^2 |r_i|^2, or, with
/// w = nullptr (every weight the same, w > 0), sum |r_i|^2 for the caller to scale.
using ResidualFn = double (*)(const ResidualMap& map, const double* x, const double* y, const double* w,
                              std::ptrdiff_t n, double* r);

void accumulateShiftedSumsPortable(const double* x, const double* y, const double* w, std::ptrdiff_t n,
                                   const double* ox, const double* oy, ShiftedSums& sums);
double computeResidualsPortable(const ResidualMap& map, const double* x, const double* y, const double* w,
                                std::ptrdiff_t n, double* r);

/// The AVX2/FMA versions (with AVX-512VL's registers where present), or nullptr where
/// this build or this CPU has none.
AccumulateFn accumulateShiftedSumsAvx2();
ResidualFn computeResidualsAvx2();

/// out_i = A x_i + v with non-temporal stores, for meshes past the caches; @p out must be
/// 16-byte aligned and may be @p in. AVX2/FMA only (nullptr elsewhere).
using StreamingTransformFn = void (*)(const ResidualMap& map, const double* in, double* out, std::ptrdiff_t n);
StreamingTransformFn transformStreamingAvx2();

/// True when this build has the AVX2/FMA versions and this CPU runs them, and
/// OSTEOSCALE_NO_AVX2 is not set (=1 forces the portable paths; a test runs the suites so).
/// Every AVX2 entry point of the fit module asks this.
bool cpuRunsAvx2Kernels();
/// True when the CPU also has AVX-512F and AVX-512VL (32 vector registers, and the
/// eight-lane loops), and OSTEOSCALE_NO_AVX512 is not set (=1 keeps the AVX2 versions; a
/// test runs the suites so). Asked only where cpuRunsAvx2Kernels() is true.
bool cpuHasAvx512vl();

/// The fastest version this CPU runs.
AccumulateFn accumulateShiftedSums();
ResidualFn computeResiduals();

}  // namespace osteoscale::detail
