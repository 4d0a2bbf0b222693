// The functions of one coordinate that OpenSim's MovingPathPoints use, evaluated as
// OpenSim evaluates them (docs/opensim.md, "Functions").

#include "osteoscale/opensim/opensim.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace osteoscale {

namespace {

/// A piecewise cubic y_k + b_k h + c_k h^2 + d_k h^3 with h = q - x_k on [x_k, x_k+1],
/// extrapolated along the end slopes b_0 and b_n-1 as SIMM and OpenSim do.
struct Cubic {
  std::vector<double> b, c, d;
};

/// Zero coefficients for @p n knots; for fewer than three, the line through them (both
/// spline kinds agree there), and @p done says so.
Cubic startCubic(const std::vector<double>& x, const std::vector<double>& y, bool& done) {
  const std::size_t n = x.size();
  Cubic s{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
  done = n < 3;
  if (done) std::fill(s.b.begin(), s.b.end(), n == 2 ? (y[1] - y[0]) / (x[1] - x[0]) : 0.0);
  return s;
}

/// Forsythe, Malcolm and Moler (1977), Computer Methods for Mathematical Computations,
/// routine SPLINE: the interpolating cubic spline whose end third derivatives match
/// those of the cubics through the first and the last four knots (for n > 3). It is
/// the spline of SIMM, and OpenSim's SimmSpline. Two knots give a line.
Cubic fmmSpline(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = x.size();
  bool done = false;
  Cubic s = startCubic(x, y, done);
  if (done) return s;
  std::vector<double>& diagonal = s.b;  // the tridiagonal system, then the coefficients
  std::vector<double>& rhs = s.c;
  std::vector<double>& step = s.d;      // h_k = x_k+1 - x_k, the off-diagonal
  const std::size_t last = n - 1;
  step[0] = x[1] - x[0];
  rhs[1] = (y[1] - y[0]) / step[0];
  for (std::size_t i = 1; i < last; ++i) {
    step[i] = x[i + 1] - x[i];
    diagonal[i] = 2.0 * (step[i - 1] + step[i]);
    rhs[i + 1] = (y[i + 1] - y[i]) / step[i];
    rhs[i] = rhs[i + 1] - rhs[i];
  }
  // End conditions from third divided differences.
  diagonal[0] = -step[0];
  diagonal[last] = -step[last - 1];
  rhs[0] = 0.0;
  rhs[last] = 0.0;
  if (n > 3) {
    rhs[0] = rhs[2] / (x[3] - x[1]) - rhs[1] / (x[2] - x[0]);
    rhs[last] = rhs[last - 1] / (x[last] - x[last - 2]) - rhs[last - 2] / (x[last - 1] - x[last - 3]);
    rhs[0] = rhs[0] * step[0] * step[0] / (x[3] - x[0]);
    rhs[last] = -rhs[last] * step[last - 1] * step[last - 1] / (x[last] - x[last - 3]);
  }
  for (std::size_t i = 1; i < n; ++i) {  // elimination
    const double t = step[i - 1] / diagonal[i - 1];
    diagonal[i] -= t * step[i - 1];
    rhs[i] -= t * rhs[i - 1];
  }
  rhs[last] /= diagonal[last];  // back substitution: rhs becomes sigma_k
  for (std::size_t i = last; i-- > 0;) rhs[i] = (rhs[i] - step[i] * rhs[i + 1]) / diagonal[i];
  // sigma_k to the polynomial coefficients.
  s.b[last] = (y[last] - y[last - 1]) / step[last - 1] + step[last - 1] * (rhs[last - 1] + 2.0 * rhs[last]);
  for (std::size_t i = 0; i < last; ++i) {
    s.b[i] = (y[i + 1] - y[i]) / step[i] - step[i] * (rhs[i + 1] + 2.0 * rhs[i]);
    s.d[i] = (rhs[i + 1] - rhs[i]) / step[i];
    s.c[i] = 3.0 * rhs[i];
  }
  s.c[last] = 3.0 * rhs[last];
  s.d[last] = s.d[last - 1];
  return s;
}

/// The natural cubic spline (zero second derivative at both ends): OpenSim's
/// NaturalCubicSpline. Two knots give a line.
Cubic naturalSpline(const std::vector<double>& x, const std::vector<double>& y) {
  const std::size_t n = x.size();
  bool done = false;
  Cubic s = startCubic(x, y, done);
  if (done) return s;
  // Second derivatives M_k / 2 = c_k solve the tridiagonal system with c_0 = c_n-1 = 0.
  std::vector<double> h(n - 1), diagonal(n, 1.0), upper(n, 0.0), rhs(n, 0.0);
  for (std::size_t i = 0; i + 1 < n; ++i) h[i] = x[i + 1] - x[i];
  for (std::size_t i = 1; i + 1 < n; ++i) {
    diagonal[i] = 2.0 * (h[i - 1] + h[i]);
    upper[i] = h[i];
    rhs[i] = 3.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
  }
  for (std::size_t i = 1; i < n; ++i) {  // elimination; row i's lower entry is h_{i-1} (0 on the last row)
    const double lower = i + 1 < n ? h[i - 1] : 0.0;
    const double t = lower / diagonal[i - 1];
    diagonal[i] -= t * upper[i - 1];
    rhs[i] -= t * rhs[i - 1];
  }
  s.c[n - 1] = rhs[n - 1] / diagonal[n - 1];
  for (std::size_t i = n - 1; i-- > 0;) s.c[i] = (rhs[i] - upper[i] * s.c[i + 1]) / diagonal[i];
  for (std::size_t i = 0; i + 1 < n; ++i) {
    s.b[i] = (y[i + 1] - y[i]) / h[i] - h[i] * (2.0 * s.c[i] + s.c[i + 1]) / 3.0;
    s.d[i] = (s.c[i + 1] - s.c[i]) / (3.0 * h[i]);
  }
  // The slope at the last knot, for extrapolation.
  const std::size_t k = n - 2;
  s.b[n - 1] = s.b[k] + h[k] * (2.0 * s.c[k] + 3.0 * s.d[k] * h[k]);
  return s;
}

double evaluateCubic(const Cubic& s, const std::vector<double>& x, const std::vector<double>& y, double q) {
  if (q <= x.front()) return y.front() + (q - x.front()) * s.b.front();
  if (q >= x.back()) return y.back() + (q - x.back()) * s.b.back();
  const std::size_t k = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), q) - x.begin()) - 1;
  const double h = q - x[k];
  return y[k] + h * (s.b[k] + h * (s.c[k] + h * s.d[k]));
}

double piecewiseLinear(const std::vector<double>& x, const std::vector<double>& y, double q) {
  if (x.size() == 1) return y.front();
  // Beyond the ends: the end segments extended.
  std::size_t k = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), q) - x.begin());
  k = std::clamp<std::size_t>(k, 1, x.size() - 1) - 1;
  return y[k] + (q - x[k]) * (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
}

}  // namespace

double OsimFunction::operator()(double q) const {
  double value = 0.0;
  if (type == "Constant") {
    value = y.front();
  } else if (type == "LinearFunction") {
    value = y[0] * q + y[1];
  } else if (type == "PiecewiseLinearFunction") {
    value = piecewiseLinear(x, y, q);
  } else if (type == "NaturalCubicSpline") {
    value = evaluateCubic(naturalSpline(x, y), x, y, q);
  } else {  // SimmSpline; the parser admits no other type
    value = evaluateCubic(fmmSpline(x, y), x, y, q);
  }
  return multiplier * value;
}

}  // namespace osteoscale
