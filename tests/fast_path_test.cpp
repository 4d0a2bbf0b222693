// The fast path of the fit against its reference: the quaternion solver against the SVD
// of eq. (20), through the fit module's private seam.

#include "osteoscale/fit/fit.h"
#include "test_support.h"

#include "moment_solver.h"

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

using detail::RotationSolver;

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
    both.fast = detail::fitSimilarityWith(x, y, w, options, {}, RotationSolver::Fast);
  } catch (const FitError& e) {
    both.fast_error = typeid(e).name();
  }
  try {
    both.reference = detail::fitSimilarityWith(x, y, w, options, {}, RotationSolver::ReferenceSvd);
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

TEST(FitInputs, UniformlyHugeOrTinyWeightsAreBlamedOnTheWeights) {
  std::mt19937_64 rng(12);
  const Eigen::Matrix3Xd x = randomPoints(rng, 5, 50.0);
  const Eigen::Matrix3Xd y = randomPoints(rng, 5, 50.0);
  EXPECT_THROW_WITH(fitSimilarity(x, y, Eigen::VectorXd::Constant(5, 1e200)), InvalidArgumentError,
                    "weights up to 1e+200 cannot be squared in double precision; rescale the weights");
  EXPECT_NO_THROW(fitSimilarity(x, y, Eigen::VectorXd::Constant(5, 1e150)));  // large, but the sums are finite
  EXPECT_THROW_WITH(fitSimilarity(x, y, Eigen::VectorXd::Constant(5, 1e-200)), InvalidArgumentError,
                    "5 weight(s) are > 0 but so small that their squares underflow to 0 (smallest 1e-200)");
  // Scaled by 1e-300, the points do not coincide: they are too small to square.
  EXPECT_THROW_WITH(fitSimilarity(x * 1e-300, y, Eigen::VectorXd::Ones(5)), InvalidArgumentError,
                    "the source points differ by at most");
}

TEST(Transform, ApplyToMatchesThePointwiseMapAlsoInPlace) {
  std::mt19937_64 rng(15);
  SimilarityTransform t;
  t.scale = 1.7;
  t.rotation = randomRotation(rng);
  t.translation = Eigen::Vector3d(10, -20, 30);
  for (Eigen::Index n : {1, 1000, 70001}) {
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

}  // namespace
}  // namespace osteoscale
