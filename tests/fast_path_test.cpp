// The fast paths of the fit against their references: the quaternion solver against the
// SVD of eq. (20), the AVX2 loops against the portable ones, the closed-form TRE against
// the eigen-decomposition, the streaming transform against the plain one.

#include "osteoscale/error_prediction.h"
#include "osteoscale/fit.h"
#include "test_support.h"

#include "sum_kernels.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace osteoscale {
namespace {

using testing::randomPoints;
using testing::randomRotation;

double maxDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).cwiseAbs().maxCoeff(); }

FitOptions withSolver(FitOptions options, RotationSolver solver) {
  options.solver = solver;
  return options;
}

/// Fits with both solvers; when one throws, the other must throw the same type.
struct BothPaths {
  std::optional<FitResult> fast;
  std::optional<FitResult> reference;
  std::string fast_error, reference_error;
};

BothPaths fitBoth(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, const FitOptions& options) {
  BothPaths both;
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(x.cols());
  try {
    both.fast = fitSimilarity(x, y, w, withSolver(options, RotationSolver::Fast));
  } catch (const FitError& e) {
    both.fast_error = typeid(e).name();
  }
  try {
    both.reference = fitSimilarity(x, y, w, withSolver(options, RotationSolver::ReferenceSvd));
  } catch (const FitError& e) {
    both.reference_error = typeid(e).name();
  }
  return both;
}

/// The two paths agree to @p tolerance (relative to the scale and the spread).
void expectAgreement(const BothPaths& both, double tolerance, const std::string& what) {
  ASSERT_EQ(both.fast.has_value(), both.reference.has_value()) << what << ": " << both.fast_error << " vs "
                                                               << both.reference_error;
  if (!both.fast) {
    EXPECT_EQ(both.fast_error, both.reference_error) << what;
    return;
  }
  const FitResult& a = *both.fast;
  const FitResult& b = *both.reference;
  EXPECT_LE(std::abs(a.transform.scale - b.transform.scale), tolerance * b.transform.scale) << what;
  EXPECT_LE(maxDiff(a.transform.rotation, b.transform.rotation), tolerance) << what;
  const double spread = std::sqrt(b.moments.target_scatter.trace()) + b.moments.target_mean.norm();
  EXPECT_LE((a.transform.translation - b.transform.translation).norm(), tolerance * spread) << what;
  EXPECT_EQ(a.mirrored, b.mirrored) << what;
  EXPECT_EQ(a.reflection_corrected, b.reflection_corrected) << what;
  EXPECT_LE(std::abs(a.rms - b.rms), tolerance * spread) << what;
}

TEST(FastSolver, AgreesWithTheSvdOnRandomFitsInEveryMode) {
  std::mt19937_64 rng(8);
  int fast_used = 0;
  constexpr int kTrials = 600;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Eigen::Index n = 4 + trial % 40;
    FitOptions options;
    options.reflection = static_cast<ReflectionMode>(trial % 3);
    options.mode = trial % 5 == 0 ? FitMode::Rigid : FitMode::Similarity;
    options.mirror_plane = static_cast<MirrorPlane>(trial % 3);
    Eigen::Matrix3d R = randomRotation(rng);
    if (trial % 2 == 1) R = R * reflectionMatrix(MirrorPlane::Z);  // half of them mirrored
    const Eigen::Matrix3Xd x = randomPoints(rng, n, 80.0, Eigen::Vector3d(10, 20, -30));
    Eigen::Matrix3Xd y = ((0.5 + 0.01 * trial) * R * x).colwise() + Eigen::Vector3d(-5, 300, 7);
    y += randomPoints(rng, n, 0.1 + 0.05 * (trial % 60));  // noise from 0.1 to 3 mm
    const BothPaths both = fitBoth(x, y, options);
    expectAgreement(both, 1e-10, "trial " + std::to_string(trial));
    if (both.fast && !both.fast->used_svd) ++fast_used;
  }
  // The comparison means something only if the fast path decided most of them (small
  // random sets of 4 to 10 points are often too thin for it).
  EXPECT_GT(fast_used, kTrials * 7 / 10);
}

TEST(FastSolver, AgreesWithEigenUmeyamaTo1e10) {
  // Where both define the same quantity (unit weights, det R = +1, s = tr(R^T C)/sigma_x^2).
  std::mt19937_64 rng(18);
  for (Eigen::Index n : {6, 36, 1000}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, n, 100.0);
    Eigen::Matrix3Xd y = (1.1 * randomRotation(rng) * x).colwise() + Eigen::Vector3d(10, -20, 30);
    y += randomPoints(rng, n, 1.0);
    const FitResult fit = fitSimilarity(x, y, Eigen::VectorXd::Ones(n));
    const Eigen::Matrix4d T = Eigen::umeyama(x, y, true);
    const double s = T.block(0, 0, 3, 1).norm();
    EXPECT_FALSE(fit.used_svd) << n;
    EXPECT_NEAR(fit.transform.scale, s, 1e-10 * s) << n;
    const Eigen::Matrix3d R = T.topLeftCorner(3, 3) / s;
    const Eigen::Vector3d v = T.topRightCorner(3, 1);
    EXPECT_LT(maxDiff(fit.transform.rotation, R), 1e-10) << n;
    EXPECT_LT((fit.transform.translation - v).norm(), 1e-10 * v.norm()) << n;
  }
}

TEST(FastSolver, NearlyCollinearSetsMatchTheSvdOrFailAlike) {
  // Points on a line with a perpendicular spread of ratio r of the length: sigma2/sigma1 ~ r.
  std::mt19937_64 rng(9);
  int fast_used = 0;
  // ratio: perpendicular spread over length; sigma2/sigma1 of C goes as its square.
  for (double ratio : {3.0, 2.0, 1.0, 0.5, 0.3, 0.2, 1e-1, 1e-2, 1e-3, 1e-4, 3e-5, 1e-5, 1e-6}) {
    Eigen::Matrix3Xd x(3, 12);
    for (Eigen::Index i = 0; i < x.cols(); ++i) {
      x.col(i) = Eigen::Vector3d(10.0 * static_cast<double>(i), 0, 0) + ratio * randomPoints(rng, 1, 40.0).col(0);
    }
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Matrix3Xd y = (1.3 * R * x).colwise() + Eigen::Vector3d(1, 2, 3);
    // Exact data, so the fit is unique. Where the fast path decides it agrees to 1e-12
    // with the SVD; where the singular values are too close, the SVD decides both.
    // Thinner still, sigma2/sigma1 falls below the degeneracy tolerance and both refuse
    // the set as collinear.
    const BothPaths both = fitBoth(x, y, {});
    const bool fast = both.fast && !both.fast->used_svd;
    expectAgreement(both, fast ? 1e-12 : 0.0, "ratio " + std::to_string(ratio));
    if (!both.fast) {
      EXPECT_EQ(both.reference_error, typeid(CollinearPointsError).name()) << ratio;
      continue;
    }
    const Eigen::Vector3d sigma = both.reference->singularValues();
    fast_used += fast ? 1 : 0;
    if (sigma(1) < 0.02 * sigma(0)) EXPECT_FALSE(fast) << "sigma2/sigma1 " << sigma(1) / sigma(0);
    // Both as close to the truth as rounding amplified by 1/ratio allows.
    EXPECT_LT(maxDiff(both.fast->transform.rotation, R), 1e-13 / std::min(ratio * ratio, 1.0)) << "ratio " << ratio;
  }
  EXPECT_GE(fast_used, 2) << "the widest sets must be taken by the fast path";
}

TEST(FastSolver, ItsErrorStaysAtRoundingWhereverItDecides) {
  // Singular values of C pushed together, sigma2/sigma1 from 1 to 1e-3: wherever the
  // fast path takes the fit it is within 1e-12 of the truth; below its threshold the
  // SVD takes it.
  std::mt19937_64 rng(17);
  int fast_used = 0;
  for (double ratio = 1.0; ratio > 1e-3; ratio *= 0.7) {
    Eigen::Matrix3Xd x = randomPoints(rng, 20, 50.0);
    x.row(1) *= std::sqrt(ratio);
    x.row(2) *= std::sqrt(ratio);
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Matrix3Xd y = (2.0 * R * x).colwise() + Eigen::Vector3d(9, 8, 7);
    const FitResult fit = fitSimilarity(x, y, Eigen::VectorXd::Ones(20));
    fast_used += fit.used_svd ? 0 : 1;
    EXPECT_LT(maxDiff(fit.transform.rotation, R), fit.used_svd ? 1e-13 / ratio : 1e-12) << "ratio " << ratio;
  }
  EXPECT_GE(fast_used, 5);
}

TEST(FastSolver, NearlyPlanarSetsInMirrorModeMatchTheSvdOrFailAlike) {
  std::mt19937_64 rng(10);
  for (double thickness : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10}) {
    Eigen::Matrix3Xd x = randomPoints(rng, 10, 50.0);
    x.row(2) *= thickness;  // sigma3 / sigma1 ~ thickness
    const Eigen::Matrix3d M = randomRotation(rng) * reflectionMatrix(MirrorPlane::X);
    Eigen::Matrix3Xd y = (0.9 * M * x).colwise() + Eigen::Vector3d(4, 5, 6);
    y += randomPoints(rng, 10, 1e-3);
    FitOptions options;
    options.reflection = ReflectionMode::Allow;
    const BothPaths both = fitBoth(x, y, options);
    expectAgreement(both, 1e-8, "thickness " + std::to_string(thickness));
    if (thickness <= 1e-10) {
      EXPECT_FALSE(both.fast.has_value()) << "handedness of a flat set cannot be decided";
    }
  }
}

TEST(FastSolver, CoordinatesFarFromTheOriginLoseNothing) {
  std::mt19937_64 rng(11);
  for (double offset : {0.0, 1e3, 1e6}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, 20, 100.0, Eigen::Vector3d(offset, -offset, 0.5 * offset));
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Vector3d v(offset, 2.0 * offset, -offset);
    const Eigen::Matrix3Xd y = (1.1 * R * x).colwise() + v;
    const BothPaths both = fitBoth(x, y, {});
    expectAgreement(both, 1e-9, "offset " + std::to_string(offset));
    ASSERT_TRUE(both.fast);
    // Against the truth: relative to the spread (100 mm), not to the offset.
    EXPECT_LT(maxDiff(both.fast->transform.rotation, R), 1e-9) << offset;
    EXPECT_NEAR(both.fast->transform.scale, 1.1, 1e-9) << offset;
    EXPECT_LT(both.fast->rms, 1e-7 * 100.0) << offset;
  }
}

TEST(FastSolver, ScalesFromMicroToMegaAreRecovered) {
  std::mt19937_64 rng(12);
  for (double s = 1e-6; s <= 1e6 * 1.0001; s *= 10.0) {
    const Eigen::Matrix3Xd x = randomPoints(rng, 15, 50.0);
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Matrix3Xd y = (s * R * x).colwise() + Eigen::Vector3d(3, 2, 1);
    const BothPaths both = fitBoth(x, y, {});
    expectAgreement(both, 1e-11, "scale " + std::to_string(s));
    ASSERT_TRUE(both.fast);
    EXPECT_FALSE(both.fast->used_svd) << s;
    EXPECT_NEAR(both.fast->transform.scale, s, 1e-12 * s);
    EXPECT_LT(maxDiff(both.fast->transform.rotation, R), 1e-11);
  }
}

TEST(FastSolver, NoisyFitsOfAnyMagnitudeMatchTheSvd) {
  // Halley's step multiplies up to ~ ||C||^7 (mm^14): within coordinates of 1e-19 to
  // 1e19 mm the fast path decides; beyond, it leaves the fit to the SVD, never to a
  // product that under- or overflowed.
  std::mt19937_64 rng(13);
  for (double extent : {1e-30, 1e-24, 1e-19, 1e-6, 1.0, 1e3, 1e6, 1e19, 1e24, 1e30}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, 12, extent);
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Matrix3Xd y = (0.8 * R * x).colwise() + Eigen::Vector3d(extent, 0.0, -extent) +
                               randomPoints(rng, 12, 1e-2 * extent);
    const BothPaths both = fitBoth(x, y, {});
    expectAgreement(both, 1e-11, "extent " + std::to_string(extent));
    ASSERT_TRUE(both.fast);
    EXPECT_EQ(both.fast->used_svd, extent < 1e-20 || extent > 1e20) << extent;
    EXPECT_NEAR(both.fast->transform.scale, 0.8, 2e-2) << extent;
    EXPECT_LT(maxDiff(both.fast->transform.rotation, R), 5e-2) << extent;
  }
}

TEST(FastSolver, NeverReturnsTheIdentityForAPointSetItCannotFit) {
  // Coincident points: an error from either path, not a default transform.
  const Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Constant(3, 5, 7.0);
  const Eigen::Matrix3Xd y = Eigen::Matrix3Xd::Random(3, 5);
  EXPECT_THROW(fitSimilarity(x, y, Eigen::VectorXd::Ones(5)), CoincidentPointsError);
}

TEST(FitInputs, OverflowingCoordinatesAreAnErrorNotANaNFit) {
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 5) * 1e200;
  const Eigen::Matrix3Xd y = Eigen::Matrix3Xd::Random(3, 5);
  try {
    fitSimilarity(x, y, Eigen::VectorXd::Ones(5));
    FAIL() << "no error";
  } catch (const InvalidArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("overflow"), std::string::npos) << e.what();
  }
}

TEST(FitResultReuse, RefittingIntoOneResultGivesWhatAFreshFitGives) {
  std::mt19937_64 rng(13);
  FitResult reused;
  for (Eigen::Index n : {40, 6, 40, 7}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, n, 50.0);
    const Eigen::Matrix3Xd y = (randomRotation(rng) * x) + randomPoints(rng, n, 1.0);
    Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
    w(2) = 0.0;
    fitSimilarity(x, y, w, {}, {}, reused);
    const FitResult fresh = fitSimilarity(x, y, w);
    EXPECT_EQ(reused.landmarkCount(), n);
    EXPECT_EQ(maxDiff(reused.residuals, fresh.residuals), 0.0);
    EXPECT_EQ(reused.transform.scale, fresh.transform.scale);
    EXPECT_EQ(reused.rms, fresh.rms);
    EXPECT_EQ(reused.landmarkName(2), "#3");
    EXPECT_EQ(reused.weights(2), 0.0);
  }
}

// --- the O(n) loops: AVX2 against portable ---------------------------------------------

/// Sums that no loop would leave: every member @p junk (or its cast), the flags set.
detail::ShiftedSums junkSums(double junk) {
  detail::ShiftedSums s;
  s.count = 12345;
  s.negative_sign_seen = s.equal_weights = true;
  s.total = junk;
  for (double* part : {s.sx, s.sy}) std::fill(part, part + 3, junk);
  std::fill(s.yx, s.yx + 9, junk);
  for (double* part : {s.xx, s.yy}) std::fill(part, part + 6, junk);
  return s;
}

TEST(SumKernels, Avx2AndPortableSumTheSameTerms) {
  const detail::AccumulateFn avx2 = detail::accumulateShiftedSumsAvx2();
  if (!avx2) GTEST_SKIP() << "no AVX2/FMA on this CPU or in this build";
  std::mt19937_64 rng(14);
  // Random weights with missing landmarks, then all equal (the unweighted loops): 1, 1.7.
  // From 64 columns on, the unweighted residuals take eight lanes (AVX-512F): 64 fills
  // them, 71 and 100 leave tails of 7 and 4, 1001 of 1.
  for (int weighting = 0; weighting < 3; ++weighting)
  for (Eigen::Index n : {0, 1, 3, 4, 5, 8, 13, 36, 63, 64, 71, 100, 1001}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, n, 100.0, Eigen::Vector3d(1e5, 0, 0));
    Eigen::Matrix3Xd y = randomPoints(rng, n, 100.0);
    Eigen::VectorXd w = (Eigen::VectorXd::Random(n).array() + 2.0).matrix();
    if (weighting == 0) {
      for (Eigen::Index i = 2; i < n; i += 7) {
        w(i) = 0.0;  // missing, with NaN coordinates that must stay out
        y(0, i) = std::numeric_limits<double>::quiet_NaN();
      }
    } else {
      w.setConstant(weighting == 1 ? 1.0 : 1.7);
    }
    const double origin_x[3] = {1e5, 0, 0}, origin_y[3] = {0, 0, 0};
    // Different junk in each: the loops write every member, they do not add to it.
    detail::ShiftedSums a = junkSums(-7.0), b = junkSums(std::nan(""));
    detail::accumulateShiftedSumsPortable(x.data(), y.data(), w.data(), n, origin_x, origin_y, a);
    avx2(x.data(), y.data(), w.data(), n, origin_x, origin_y, b);
    EXPECT_EQ(a.count, b.count) << n;
    EXPECT_FALSE(a.equal_weights);  // the portable loop does not look
    EXPECT_EQ(b.equal_weights, (weighting > 0 && n > 0) || n == 1) << n;  // one weight is always equal
    EXPECT_FALSE(b.negative_sign_seen);
    const double scale = 1e-13 * (1.0 + a.total) * 1e4;  // sums of squares of ~100 mm
    EXPECT_NEAR(a.total, b.total, 1e-13 * (1.0 + a.total)) << n;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.sx[k], b.sx[k], scale) << n;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.sy[k], b.sy[k], scale) << n;
    for (int k = 0; k < 9; ++k) EXPECT_NEAR(a.yx[k], b.yx[k], scale) << n;
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(a.xx[k], b.xx[k], scale) << n;
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(a.yy[k], b.yy[k], scale) << n;

    const detail::ResidualMap map{{0.1, -0.9, 0.3, 0.8, 0.2, -0.5, 0.4, 0.4, 0.8}, {1, -2, 3}};
    Eigen::Matrix3Xd ra(3, n), rb(3, n);
    const double sa = detail::computeResidualsPortable(map, x.data(), y.data(), w.data(), n, ra.data());
    const double sb = detail::computeResidualsAvx2()(map, x.data(), y.data(), w.data(), n, rb.data());
    EXPECT_NEAR(sa, sb, 1e-12 * (1.0 + sa)) << n;
    if (weighting > 0) {
      // Without the weights (nullptr): sum |r|^2, for the caller to scale by w^2.
      // The AVX2 loop's own unweighted path (no shuffle of the targets) and the portable one.
      Eigen::Matrix3Xd rc(3, n), rd(3, n);
      const double w2 = w.size() ? w(0) * w(0) : 1.0;
      EXPECT_NEAR(w2 * detail::computeResidualsAvx2()(map, x.data(), y.data(), nullptr, n, rc.data()), sa,
                  1e-12 * (1.0 + sa)) << n;
      EXPECT_NEAR(w2 * detail::computeResidualsPortable(map, x.data(), y.data(), nullptr, n, rd.data()), sa,
                  1e-12 * (1.0 + sa)) << n;
      if (n > 0) EXPECT_LT((rc - ra).cwiseAbs().maxCoeff(), 1e-9) << n;
      if (n > 0) EXPECT_LT((rd - ra).cwiseAbs().maxCoeff(), 1e-9) << n;
    }
    for (Eigen::Index i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        if (std::isnan(ra(k, i))) {
          EXPECT_TRUE(std::isnan(rb(k, i)));
        } else {
          EXPECT_NEAR(ra(k, i), rb(k, i), 1e-9) << n << " column " << i;  // |r| ~ 1e5 mm: ~1e-14 relative
        }
      }
    }
  }
}

TEST(SumKernels, EveryLoopNotesASignBitAmongTheWeights) {
  std::mt19937_64 rng(16);
  const Eigen::Matrix3Xd x = randomPoints(rng, 9, 100.0), y = randomPoints(rng, 9, 100.0);
  const double origin[3] = {0, 0, 0};
  std::vector<detail::AccumulateFn> loops{&detail::accumulateShiftedSumsPortable};
  if (detail::AccumulateFn avx2 = detail::accumulateShiftedSumsAvx2()) loops.push_back(avx2);
  for (detail::AccumulateFn loop : loops) {
    for (Eigen::Index at : {1, 4, 8}) {  // in a full step and in the tail
      for (double sign : {-0.0, -2.0}) {
        Eigen::VectorXd w = Eigen::VectorXd::Ones(9);
        w(at) = sign;
        detail::ShiftedSums sums;
        loop(x.data(), y.data(), w.data(), 9, origin, origin, sums);
        EXPECT_TRUE(sums.negative_sign_seen) << at << " " << sign;
        EXPECT_FALSE(sums.equal_weights);
        EXPECT_EQ(sums.count, sign == 0.0 ? 8 : 9);
      }
    }
    detail::ShiftedSums sums;
    const Eigen::VectorXd w = Eigen::VectorXd::Ones(9);
    loop(x.data(), y.data(), w.data(), 9, origin, origin, sums);
    EXPECT_FALSE(sums.negative_sign_seen);
  }
}

// --- leave-one-out's folds against refits of the other landmarks ---------------------

TEST(HeldOut, DowndatedMomentsAreThoseOfTheOtherLandmarks) {
  std::mt19937_64 rng(21);
  const Eigen::Index n = 12;
  const Eigen::Matrix3Xd x = randomPoints(rng, n, 80.0, Eigen::Vector3d(1e4, -300, 50));
  const Eigen::Matrix3Xd y = randomPoints(rng, n, 90.0, Eigen::Vector3d(-20, 4e3, 7));
  const Eigen::VectorXd w = (Eigen::VectorXd::Random(n).array() + 1.5).matrix();
  const CentredMoments full = computeMoments(x, y, w);
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::VectorXd others = w;
    others(j) = 0.0;
    const CentredMoments direct = computeMoments(x, y, others);
    const CentredMoments down =
        downdatedMoments(full, x.col(j) - full.source_mean, y.col(j) - full.target_mean, w(j) * w(j));
    EXPECT_EQ(down.count, direct.count);
    EXPECT_NEAR(down.total_weight, direct.total_weight, 1e-12 * direct.total_weight);
    // Means relative to the full set's; second moments of ~100 mm spreads.
    EXPECT_LT((down.source_mean + full.source_mean - direct.source_mean).norm(), 1e-9) << j;
    EXPECT_LT((down.target_mean + full.target_mean - direct.target_mean).norm(), 1e-9) << j;
    EXPECT_LT((down.cross_dispersion - direct.cross_dispersion).norm(), 1e-9 * direct.cross_dispersion.norm()) << j;
    EXPECT_LT((down.source_scatter - direct.source_scatter).norm(), 1e-9 * direct.source_scatter.norm()) << j;
    EXPECT_LT((down.target_scatter - direct.target_scatter).norm(), 1e-9 * direct.target_scatter.norm()) << j;
  }
}

TEST(HeldOut, EachPredictionIsTheRefitOfTheOtherLandmarks) {
  // Every mode the lanes serve; where they decline (Allow), nothing is claimed solved.
  std::mt19937_64 rng(22);
  const Eigen::Index n = 23;  // several steps of lanes and a partial last one
  const Eigen::Matrix3d R = testing::randomRotation(rng);
  const Eigen::Matrix3Xd x = randomPoints(rng, n, 100.0, Eigen::Vector3d(200, 300, -100));
  const Eigen::Matrix3Xd noise = randomPoints(rng, n, 2.0);
  const Eigen::VectorXd w = (Eigen::VectorXd::Random(n).array() + 1.5).matrix();
  std::vector<Eigen::Index> columns(static_cast<std::size_t>(n));
  for (Eigen::Index j = 0; j < n; ++j) columns[static_cast<std::size_t>(j)] = j;
  for (const auto& [mode, reflection] : {std::pair{FitMode::Similarity, ReflectionMode::Forbid},
                                         std::pair{FitMode::Rigid, ReflectionMode::Forbid},
                                         std::pair{FitMode::Similarity, ReflectionMode::Force},
                                         std::pair{FitMode::Similarity, ReflectionMode::Allow}}) {
    FitOptions options;
    options.mode = mode;
    options.reflection = reflection;
    // A mirrored specimen where a mirror is forced (a forced mirror of a proper match is
    // a poor, near-degenerate fit that the lanes rightly decline).
    const Eigen::Matrix3d T =
        reflection == ReflectionMode::Force ? Eigen::Matrix3d(R * reflectionMatrix(MirrorPlane::X)) : R;
    const Eigen::Matrix3Xd y = (1.2 * T * x).colwise() + Eigen::Vector3d(4, 5, 6) + noise;
    const CentredMoments full = computeMoments(x, y, w);
    CentredMoments centred = full;
    centred.source_mean.setZero();
    centred.target_mean.setZero();
    const MomentSolution near = solveFromMoments(centred, options);
    std::vector<HeldOutPrediction> predictions(columns.size());
    predictHeldOut(x, y, w, full, near, options, columns.data(), columns.size(), predictions.data());
    for (Eigen::Index j = 0; j < n; ++j) {
      const HeldOutPrediction& p = predictions[static_cast<std::size_t>(j)];
      if (reflection == ReflectionMode::Allow || !detail::cpuRunsAvx2Kernels()) {
        EXPECT_FALSE(p.solved);
        continue;
      }
      ASSERT_TRUE(p.solved) << j;
      Eigen::VectorXd others = w;
      others(j) = 0.0;
      const FitResult refit = fitSimilarity(x, y, others, options);
      EXPECT_LT((p.predicted - refit.transform.apply(Eigen::Vector3d(x.col(j)))).norm(), 1e-9 * y.col(j).norm()) << j;
      EXPECT_NEAR(p.rms, refit.rms, 1e-9 * refit.rms) << j;
      EXPECT_EQ(p.mirrored, refit.mirrored) << j;
      const double tre = predictTreFromFre(refit.moments, x.col(j), refit.rms, mode);
      EXPECT_NEAR(p.predicted_tre, tre, 1e-8 * tre) << j;
    }
  }
}

TEST(Transform, StreamingLargeMeshesMatchesThePointwiseMap) {
  std::mt19937_64 rng(15);
  SimilarityTransform t;
  t.scale = 1.7;
  t.rotation = randomRotation(rng);
  t.translation = Eigen::Vector3d(10, -20, 30);
  for (Eigen::Index n : {1000, 70001}) {  // below and above the streaming threshold
    const Eigen::Matrix3Xd points = randomPoints(rng, n, 100.0);
    Eigen::Matrix3Xd out(3, n);
    t.applyTo(points, out);
    const Eigen::Matrix3Xd expected = t.apply(points);
    EXPECT_LT(maxDiff(out, expected), 1e-12) << n;
    Eigen::Matrix3Xd in_place = points;
    t.applyTo(in_place, in_place);
    EXPECT_LT(maxDiff(in_place, expected), 1e-12) << n;
  }
}

TEST(ErrorPrediction, ClosedFormTreEqualsThePrincipalAxesFormula) {
  std::mt19937_64 rng(16);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::Matrix3Xd x = randomPoints(rng, 8, 60.0);
    x.row(trial % 3) *= 0.2;  // anisotropic configurations
    const CentredMoments m = computeMoments(x, x, Eigen::VectorXd::Ones(8));
    const Eigen::Vector3d target = randomPoints(rng, 1, 150.0).col(0);
    const double expected = FiducialConfiguration::fromSourceMoments(m).predictTre(target, 0.7);
    EXPECT_NEAR(predictTre(m, target, 0.7), expected, 1e-12 * expected) << trial;
    const double fre = 0.6;
    EXPECT_NEAR(predictTreFromFre(m, target, fre, FitMode::Similarity),
                FiducialConfiguration::fromSourceMoments(m).predictTre(target, estimateFle(fre, 8, FitMode::Similarity)),
                1e-12 * expected)
        << trial;
  }
}

}  // namespace
}  // namespace osteoscale
