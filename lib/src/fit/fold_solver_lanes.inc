// The quaternion solver of quaternion_solver.cpp on the lanes of a vector, and the
// held-out folds built on it: included by fold_solver_avx2.cpp once per lane width, in a
// namespace that defines V (kLanes doubles), M (a mask of kLanes lanes), kLanes,
// kAllLanes (the bits of all lanes), LANE_BODY and LANE_ENTRY (the target attributes of
// the inlined bodies and of the entry point heldOut) and the helpers
// load, store, splat, absv, squareRoot, ge, gt, le (V, V -> M), both, either,
// butNot(a, b) = a and not b, select(M, V if set, V otherwise), bits(M) and noLanes().
// The arithmetic uses the GNU vector operators (+ - * /), so it reads like the scalar
// version it mirrors; see that file for the derivations.

/// M = N - lambda I (symmetric) and its 2 x 2 minors of rows 2-3 (t) and rows 0-1 (u).
struct Minors {
  V m00, m01, m02, m03, m11, m12, m13, m22, m23, m33;
  V t01, t02, t03, t12, t13, t23;
  V u01, u02, u03, u12, u13, u23;
};

/// Column k of adj(M), as in quaternion_solver.cpp (its diagonal entry is d_k there).
LANE_BODY void adjugateColumn(const Minors& a, int k, V* q) {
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

/// kLanes 3 x 3 problems, one per lane.
struct LaneProblem {
  V C[9];                ///< cross-dispersion (source already reflected in Force mode), row-major
  V sx2, sy2;            ///< sigma_x^2, sigma_y^2
  V source_mean_norm2, target_mean_norm2;  ///< |xbar|^2, |ybar|^2 (coincidence test)
  V near_trace;          ///< tr(G^T C) for a nearby rotation G: Newton's warm start
};

struct LaneSolution {
  V R[9];      ///< best proper rotation for C, row-major
  V trace_rc;  ///< tr(R^T C)
  M ok;        ///< set where the fast path vouches for the lane
};

LANE_BODY void solveLanes(const LaneProblem& in, double min_ratio, LaneSolution& out) {
  const double eps = std::numeric_limits<double>::epsilon();
  const V* C = in.C;
  const V sx2 = in.sx2, sy2 = in.sy2;
  const V zero = splat(0.0);

  // Coincident points (quaternion_solver's caller: coincident()) and the sigma2/sigma1 screen.
  const double coincidence = 64.0 * eps * 64.0 * eps;
  M ok = both(gt(sx2, splat(coincidence) * in.source_mean_norm2), gt(sy2, splat(coincidence) * in.target_mean_norm2));
  ok = both(ok, both(gt(sx2, zero), gt(sy2, zero)));
  const V k00 = C[4] * C[8] - C[5] * C[7], k01 = C[5] * C[6] - C[3] * C[8], k02 = C[3] * C[7] - C[4] * C[6];
  const V k10 = C[2] * C[7] - C[1] * C[8], k11 = C[0] * C[8] - C[2] * C[6], k12 = C[1] * C[6] - C[0] * C[7];
  const V k20 = C[1] * C[5] - C[2] * C[4], k21 = C[2] * C[3] - C[0] * C[5], k22 = C[0] * C[4] - C[1] * C[3];
  V f2 = zero;
  for (int k = 0; k < 9; ++k) f2 = f2 + C[k] * C[k];
  const V cof2 = k00 * k00 + k01 * k01 + k02 * k02 + k10 * k10 + k11 * k11 + k12 * k12 + k20 * k20 + k21 * k21 +
                 k22 * k22;
  const V det = C[0] * k00 + C[1] * k01 + C[2] * k02;
  ok = both(ok, both(gt(f2, zero), ge(cof2, splat(3.0 * min_ratio * min_ratio) * f2 * f2)));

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
  const M use_warm = both(gt(warm, zero), gt(bound2, warm * warm));
  V lambda = warm;
  if (bits(use_warm) != kAllLanes) lambda = select(use_warm, warm, squareRoot(bound2));
  M converged = noLanes();
  for (int iteration = 0; iteration < 32; ++iteration) {
    const V l2 = lambda * lambda;
    const V p = ((l2 + c2) * lambda + c1) * lambda + c0;
    const V slope = (splat(4.0) * l2 + splat(2.0) * c2) * lambda + c1;
    const M active = butNot(ok, converged);
    ok = butNot(ok, butNot(active, gt(slope, zero)));  // a lane with slope <= 0 fails
    const V step = select(butNot(ok, converged), p / slope, zero);
    lambda = lambda - step;
    const M done = either(le(absv(step), splat(4.0 * eps) * lambda),
                          le(splat(48.0) * step * step * lambda, splat(eps) * slope));
    converged = either(converged, both(done, ok));
    if (bits(butNot(ok, converged)) == 0) break;
  }
  ok = both(ok, both(converged, gt(lambda, zero)));
  const V slope = (splat(4.0) * lambda * lambda + splat(2.0) * c2) * lambda + c1;
  ok = both(ok, ge(slope, splat(32.0 * min_ratio) * lambda * lambda * lambda));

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
  const M pick0 = both(ge(a0, a1), both(ge(a0, a2), ge(a0, a3)));
  const M pick1 = butNot(both(ge(a1, a2), ge(a1, a3)), pick0);
  const M pick2 = butNot(ge(a2, a3), either(pick0, pick1));
  // Nearby problems (the folds of one set) nearly always pick the same column in every
  // lane: then only that one is computed, otherwise all four and each lane takes its own.
  const unsigned lanes0 = bits(pick0), lanes1 = bits(pick1), lanes2 = bits(pick2);
  const int common = lanes0 == kAllLanes ? 0 : lanes1 == kAllLanes ? 1 : lanes2 == kAllLanes ? 2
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
  ok = both(ok, both(gt(norm2, zero), le(norm2, splat(std::numeric_limits<double>::max()))));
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

/// The held-out folds of lanes first to first + kLanes - 1 of @p in: the downdate of
/// notes/math.md (about the full centroid xbar' = -f x, C' = S_yx/W' - a y x^T with
/// f = w^2/W', a = f (1 + f); the same for the scatters), solveLanes, then the fold's map
/// of its own x (x - xbar' = (1 + f) x), its RMS (eq. 26) and the TRE predicted there
/// (error_prediction.cpp), all on the lanes.
LANE_BODY void heldOutLanes(const HeldOutShared& sh, const HeldOutLanes& in, int first, HeldOutResults& out) {
  const V one = splat(1.0), zero = splat(0.0);
  const V x[3] = {load(in.x[0] + first), load(in.x[1] + first), load(in.x[2] + first)};
  const V y[3] = {load(in.y[0] + first), load(in.y[1] + first), load(in.y[2] + first)};
  const V w2 = load(in.w2 + first);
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
    store(out.predicted[r] + first, gain * (R[3 * r] * x[0] + R[3 * r + 1] * x[1] + R[3 * r + 2] * x[2]) - f * y[r]);
  }
  const V e = sy2 + s * s * sx2 - splat(2.0) * s * trace;
  const V rms2 = select(gt(e, zero), e, zero);  // max(e, 0), and 0 for a NaN
  store(out.rms + first, squareRoot(rms2));

  // sum_k d_k^2 / f_k^2 = (tr(K) |p|^2 - p^T K p) / det M, M = tr(S) I - S, K = cof M.
  const V m00 = sx2 - S[0], m11 = sx2 - S[4], m22 = sx2 - S[8];
  const V m01 = zero - S[1], m02 = zero - S[2], m12 = zero - S[5];
  const V k00 = m11 * m22 - m12 * m12, k11 = m00 * m22 - m02 * m02, k22 = m00 * m11 - m01 * m01;
  const V k01 = m02 * m12 - m01 * m22, k02 = m01 * m12 - m02 * m11, k12 = m01 * m02 - m00 * m12;
  const V det = m00 * k00 + m01 * k01 + m02 * k02;
  const V p0 = lift * x[0], p1 = lift * x[1], p2 = lift * x[2];
  const V quadratic = k00 * p0 * p0 + k11 * p1 * p1 + k22 * p2 * p2 +
                      splat(2.0) * (k01 * p0 * p1 + k02 * p0 * p2 + k12 * p1 * p2);
  const M positive = gt(det, zero);
  const V ratio = ((k00 + k11 + k22) * (p0 * p0 + p1 * p1 + p2 * p2) - quadratic) / select(positive, det, one);
  const V ratio_sum = select(positive, ratio, splat(std::numeric_limits<double>::infinity()));
  // predictTreFromFre: TRE^2 = FRE^2 x factor x (1 + sum / 3).
  store(out.predicted_tre + first, squareRoot(rms2 * splat(sh.tre_factor) * (one + ratio_sum / splat(3.0))));
  const unsigned ok_bits = bits(solved.ok);
  for (int lane = 0; lane < kLanes; ++lane) out.ok[first + lane] = (ok_bits >> lane) & 1;
}

/// All kHeldOutLanes folds of @p in, kLanes per step: the entry point.
LANE_ENTRY void heldOut(const HeldOutShared& sh, const HeldOutLanes& in, HeldOutResults& out) {
  static_assert(kHeldOutLanes % kLanes == 0, "whole steps only");
  for (int first = 0; first < kHeldOutLanes; first += kLanes) heldOutLanes(sh, in, first, out);
}
