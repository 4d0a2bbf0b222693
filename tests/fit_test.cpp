#include "osteoscale/fit/fit.h"
#include "osteoscale/fit/helical.h"
#include "test_support.h"

#include "moment_solver.h"

#include <gtest/gtest.h>

#include <cmath>

namespace osteoscale {
namespace {

using testing::randomPoints;
using testing::randomRotation;

constexpr double kEps = 2.220446049250313e-16;

/// Max absolute difference between two matrices.
double maxDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).cwiseAbs().maxCoeff(); }

Eigen::VectorXd ones(Eigen::Index n) { return Eigen::VectorXd::Ones(n); }

struct Known {
  double s;
  Eigen::Matrix3d R;
  Eigen::Vector3d v;
  Eigen::Matrix3Xd x;
  Eigen::Matrix3Xd y;
};

Known makeKnown(std::mt19937_64& rng, Eigen::Index n, double extent, double s, bool mirror = false) {
  Known k;
  k.s = s;
  k.R = randomRotation(rng);
  if (mirror) k.R = k.R * reflectionMatrix(MirrorPlane::Y);
  k.v = Eigen::Vector3d(12.5, -300.0, 47.0);
  k.x = randomPoints(rng, n, extent, Eigen::Vector3d(5.0, -20.0, 100.0));
  k.y = (k.s * k.R * k.x).colwise() + k.v;
  return k;
}

TEST(SimilarityFit, RecoversKnownSimilarityTransforms) {
  std::mt19937_64 rng(20261212);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Index n = 4 + trial % 30;
    const double extent = std::pow(10.0, -2.0 + 5.0 * (trial % 7) / 6.0);  // 0.01 .. 1000 mm
    const double s = 0.3 + 0.02 * trial;
    const Known k = makeKnown(rng, n, extent, s);
    const FitResult fit = fitSimilarity(k.x, k.y, ones(n));
    // Tolerances scaled to the data: coordinates of size |y|, relative rounding ~ 1e3 eps.
    const double coordinate_scale = k.y.cwiseAbs().maxCoeff();
    EXPECT_NEAR(fit.transform.scale, s, 1e4 * kEps * s * (1.0 + 100.0 / extent)) << "trial " << trial;
    EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e4 * kEps * (1.0 + 100.0 / extent)) << "trial " << trial;
    EXPECT_LT((fit.transform.translation - k.v).norm(), 1e4 * kEps * coordinate_scale * (1.0 + 100.0 / extent));
    EXPECT_NEAR(fit.transform.determinant(), 1.0, 1e-12);
    EXPECT_FALSE(fit.reflection_corrected);
    EXPECT_LT(fit.rms, 1e4 * kEps * coordinate_scale);
  }
}

TEST(RigidFit, RecoversKnownRigidTransformsWithUnitScale) {
  std::mt19937_64 rng(7);
  FitOptions options;
  options.mode = FitMode::Rigid;
  for (int trial = 0; trial < 50; ++trial) {
    const Known k = makeKnown(rng, 5 + trial, 200.0, 1.0);
    const FitResult fit = fitSimilarity(k.x, k.y, ones(k.x.cols()), options);
    EXPECT_EQ(fit.transform.scale, 1.0);
    EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-12);
    EXPECT_LT((fit.transform.translation - k.v).norm(), 1e-10);
  }
}

TEST(RigidFit, KeepsUnitScaleWhenTheDataAreLarger) {
  std::mt19937_64 rng(8);
  FitOptions options;
  options.mode = FitMode::Rigid;
  const Known k = makeKnown(rng, 10, 100.0, 1.5);
  const FitResult fit = fitSimilarity(k.x, k.y, ones(10), options);
  EXPECT_EQ(fit.transform.scale, 1.0);
  EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-12);  // the rotation is still exact
  EXPECT_GT(fit.rms, 1.0);                                   // but the size mismatch remains
}

// Guards against eq. (27)'s printed sigma_x in place of sigma_x^2: the two agree only
// when sigma_x = 1, so the spread is varied over six decades.
TEST(SimilarityFit, PointsScaledByTwoGiveScaleTwoWhateverTheirSpread) {
  std::mt19937_64 rng(2);
  for (double extent : {1e-3, 0.1, 1.0, 7.0, 100.0, 1e3}) {
    const Eigen::Matrix3Xd x = randomPoints(rng, 8, extent);
    const Eigen::Matrix3Xd y = 2.0 * x;
    const FitResult fit = fitSimilarity(x, y, ones(8));
    EXPECT_NEAR(fit.transform.scale, 2.0, 8 * kEps) << "extent " << extent;
    EXPECT_LT(maxDiff(fit.transform.rotation, Eigen::Matrix3d::Identity()), 8 * kEps);
  }
}

TEST(SimilarityFit, ScaleEqualsRatioOfSpreadsForExactData) {
  // s = sqrt(sigma_y^2 / sigma_x^2) for noise-free data; checks the moment path.
  std::mt19937_64 rng(3);
  const Known k = makeKnown(rng, 12, 50.0, 0.75);
  const CentredMoments m = computeMoments(k.x, k.y, ones(12));
  EXPECT_NEAR(std::sqrt(m.target_scatter.trace() / m.source_scatter.trace()), 0.75, 1e-14);
  const FitResult fit = fitSimilarity(k.x, k.y, ones(12));
  EXPECT_NEAR(fit.transform.scale, 0.75, 1e-14);
}

// The moments pass has two loops: one without a weight test, taken when every weight
// counts, and one that skips missing landmarks. A missing landmark (weight 0, NaN
// coordinates) appended to the data sends the same landmarks through the other loop; the
// sums must agree to the bit, or the bundled outputs would change with a missing row.
TEST(SimilarityFit, AMissingLandmarkLeavesTheMomentsUnchangedToTheBit) {
  std::mt19937_64 rng(31);
  const Known k = makeKnown(rng, 40, 120.0, 1.1);
  Eigen::Matrix3Xd x(3, 41), y(3, 41);
  x << k.x, Eigen::Vector3d::Constant(std::nan(""));
  y << k.y, Eigen::Vector3d::Constant(std::nan(""));
  Eigen::VectorXd w = Eigen::VectorXd::LinSpaced(41, 0.5, 2.0);
  w(40) = 0.0;
  const CentredMoments all = computeMoments(k.x, k.y, w.head(40));
  const CentredMoments skipped = computeMoments(x, y, w);
  EXPECT_EQ(skipped.count, 40);
  EXPECT_EQ(all.count, 40);
  EXPECT_EQ(skipped.total_weight, all.total_weight);
  EXPECT_EQ(skipped.source_mean, all.source_mean);
  EXPECT_EQ(skipped.target_mean, all.target_mean);
  EXPECT_EQ(skipped.cross_dispersion, all.cross_dispersion);
  EXPECT_EQ(skipped.source_scatter, all.source_scatter);
  EXPECT_EQ(skipped.target_scatter, all.target_scatter);
  // And both agree with the definition, eqs. (30)-(32), summed directly.
  const Eigen::VectorXd w2 = w.head(40).array().square();
  const Eigen::Vector3d xbar = k.x * w2 / w2.sum(), ybar = k.y * w2 / w2.sum();
  const Eigen::Matrix3d c =
      (k.y.colwise() - ybar) * w2.asDiagonal() * (k.x.colwise() - xbar).transpose() / w2.sum();
  EXPECT_LT(maxDiff(all.cross_dispersion, c), 1e-10 * c.norm());
  EXPECT_LT((all.source_mean - xbar).norm(), 1e-12 * xbar.norm());
}

TEST(Reflection, ProperFitOfMirroredDataReportsTheCorrection) {
  std::mt19937_64 rng(4);
  const Known k = makeKnown(rng, 10, 100.0, 1.2, /*mirror=*/true);
  const FitResult fit = fitSimilarity(k.x, k.y, ones(10));
  EXPECT_NEAR(fit.transform.determinant(), 1.0, 1e-12);
  EXPECT_TRUE(fit.reflection_corrected);
  EXPECT_FALSE(fit.mirrored);
  EXPECT_GT(fit.rms, 1.0);  // a rotation cannot fit a mirror image
  ASSERT_FALSE(fit.warnings.empty());
  EXPECT_NE(fit.warnings.front().message.find("eq. 24"), std::string::npos);
  EXPECT_EQ(fit.warnings.front().code, "fit.reflection_corrected");
  EXPECT_EQ(fit.warnings.front().severity, Severity::High);
}

TEST(Reflection, AForcedMirrorOfUnmirroredDataSaysTheSidesLookTheSame) {
  // The same side on both: the mirror, forced, cannot fit, and the advice is the other way
  // round from an unasked-for reflection's.
  std::mt19937_64 rng(4);
  const Known k = makeKnown(rng, 10, 100.0, 1.2, /*mirror=*/false);
  FitOptions options;
  options.reflection = ReflectionMode::Force;
  const FitResult fit = fitSimilarity(k.x, k.y, ones(10), options);
  EXPECT_NEAR(fit.transform.determinant(), -1.0, 1e-12);
  EXPECT_TRUE(fit.reflection_corrected);
  EXPECT_GT(fit.rms, 1.0);
  ASSERT_EQ(fit.warnings.size(), 1u);
  EXPECT_EQ(fit.warnings.front().code, "fit.reflection_corrected");
  const std::string& message = fit.warnings.front().message;
  EXPECT_NE(message.find("the forced mirror is not what the landmarks show"), std::string::npos) << message;
  EXPECT_NE(message.find("kept det R = -1"), std::string::npos) << message;
  EXPECT_NE(message.find("use --reflection forbid or allow"), std::string::npos) << message;
}

TEST(Reflection, AllowRecoversAMirrorFromFourOrMoreNonCoplanarPoints) {
  std::mt19937_64 rng(5);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  for (Eigen::Index n : {4, 5, 10, 40}) {
    const Known k = makeKnown(rng, n, 100.0, 0.9, /*mirror=*/true);
    const FitResult fit = fitSimilarity(k.x, k.y, ones(n), options);
    EXPECT_NEAR(fit.transform.determinant(), -1.0, 1e-12) << n;
    EXPECT_TRUE(fit.mirrored);
    EXPECT_FALSE(fit.reflection_corrected);
    EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-11);
    EXPECT_NEAR(fit.transform.scale, 0.9, 1e-12);
    ASSERT_TRUE(fit.handedness.has_value());
    EXPECT_TRUE(fit.handedness->mirror_chosen);
    EXPECT_LT(fit.handedness->mirror_rms, 1e-9);
    EXPECT_GT(fit.handedness->proper_rms, 1.0);
    EXPECT_NEAR(fit.handedness->margin(), fit.handedness->proper_rms - fit.handedness->mirror_rms, 1e-12);
    EXPECT_TRUE(fit.warnings.empty());
  }
}

TEST(Reflection, AllowKeepsAProperRotationWhenItFitsBetter) {
  std::mt19937_64 rng(6);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  const Known k = makeKnown(rng, 8, 100.0, 1.1);
  const FitResult fit = fitSimilarity(k.x, k.y, ones(8), options);
  EXPECT_NEAR(fit.transform.determinant(), 1.0, 1e-12);
  ASSERT_TRUE(fit.handedness.has_value());
  EXPECT_FALSE(fit.handedness->mirror_chosen);
  EXPECT_LT(fit.handedness->proper_rms, 1e-9);
  EXPECT_FALSE(fit.mirror_plane.has_value());
}

TEST(Reflection, AllowHandednessMarginMatchesDirectResiduals) {
  // The moment-based RMS of the losing candidate equals a direct evaluation.
  std::mt19937_64 rng(9);
  FitOptions allow;
  allow.reflection = ReflectionMode::Allow;
  Known k = makeKnown(rng, 9, 80.0, 1.0, true);
  k.y += randomPoints(rng, 9, 4.0);  // noise
  const FitResult mirrored = fitSimilarity(k.x, k.y, ones(9), allow);
  const FitResult proper = fitSimilarity(k.x, k.y, ones(9));  // forbid
  ASSERT_TRUE(mirrored.handedness.has_value());
  EXPECT_NEAR(mirrored.handedness->mirror_rms, mirrored.rms, 1e-9 * mirrored.rms);
  EXPECT_NEAR(mirrored.handedness->proper_rms, proper.rms, 1e-9 * proper.rms);
}

TEST(Reflection, ForceWorksWithEachPlane) {
  std::mt19937_64 rng(10);
  const Known k = makeKnown(rng, 6, 100.0, 1.3, /*mirror=*/true);
  for (MirrorPlane plane : {MirrorPlane::X, MirrorPlane::Y, MirrorPlane::Z}) {
    FitOptions options;
    options.reflection = ReflectionMode::Force;
    options.mirror_plane = plane;
    const FitResult fit = fitSimilarity(k.x, k.y, ones(6), options);
    EXPECT_NEAR(fit.transform.determinant(), -1.0, 1e-12);
    ASSERT_TRUE(fit.mirror_plane.has_value());
    EXPECT_EQ(*fit.mirror_plane, plane);
    // Whichever plane is reflected, the remaining rotation absorbs the difference.
    EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-12);
    EXPECT_NEAR(fit.transform.scale, 1.3, 1e-12);
    EXPECT_LT(fit.rms, 1e-10);
    // The helical angles are those of the proper part R_p = R M.
    const Eigen::Matrix3d proper = fit.transform.rotation * reflectionMatrix(plane);
    EXPECT_NEAR(proper.determinant(), 1.0, 1e-12);
  }
}

TEST(Reflection, ForceWorksWithThreeLandmarks) {
  std::mt19937_64 rng(11);
  const Known k = makeKnown(rng, 3, 100.0, 1.0, true);
  FitOptions options;
  options.reflection = ReflectionMode::Force;
  options.mirror_plane = MirrorPlane::Y;
  const FitResult fit = fitSimilarity(k.x, k.y, ones(3), options);
  EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-11);
}

TEST(Weights, ZeroWeightIsTheSameAsRemovingTheLandmark) {
  std::mt19937_64 rng(12);
  Known k = makeKnown(rng, 7, 100.0, 1.1);
  k.y += randomPoints(rng, 7, 3.0);
  Eigen::VectorXd w = ones(7);
  w(3) = 0.0;
  // The removed landmark's coordinates may be anything, even NaN: no influence at all.
  Eigen::Matrix3Xd x = k.x;
  x.col(3).setConstant(std::numeric_limits<double>::quiet_NaN());
  const FitResult with_zero = fitSimilarity(x, k.y, w);
  Eigen::Matrix3Xd x6(3, 6), y6(3, 6);
  x6 << k.x.leftCols(3), k.x.rightCols(3);
  y6 << k.y.leftCols(3), k.y.rightCols(3);
  const FitResult removed = fitSimilarity(x6, y6, ones(6));
  EXPECT_NEAR(with_zero.transform.scale, removed.transform.scale, 1e-14);
  EXPECT_LT(maxDiff(with_zero.transform.rotation, removed.transform.rotation), 1e-14);
  EXPECT_LT((with_zero.transform.translation - removed.transform.translation).norm(), 1e-11);
  EXPECT_NEAR(with_zero.rms, removed.rms, 1e-12);
  EXPECT_EQ(with_zero.usedLandmarks(), 6);
  EXPECT_EQ(with_zero.landmarkCount(), 7);  // still reported, as a prediction
}

TEST(Weights, ScalingAllWeightsChangesNothing) {
  std::mt19937_64 rng(13);
  Known k = makeKnown(rng, 9, 100.0, 0.8);
  k.y += randomPoints(rng, 9, 2.0);
  Eigen::VectorXd w(9);
  for (int i = 0; i < 9; ++i) w(i) = 0.2 + 0.1 * i;
  const FitResult a = fitSimilarity(k.x, k.y, w);
  const FitResult b = fitSimilarity(k.x, k.y, 37.0 * w);
  EXPECT_NEAR(a.transform.scale, b.transform.scale, 1e-14);
  EXPECT_LT(maxDiff(a.transform.rotation, b.transform.rotation), 1e-14);
  EXPECT_LT((a.transform.translation - b.transform.translation).norm(), 1e-11);
  EXPECT_NEAR(a.rms, b.rms, 1e-12);
}

TEST(Weights, ADuplicatedPointIsTheSameAsWeightRootTwo) {
  std::mt19937_64 rng(14);
  Known k = makeKnown(rng, 6, 100.0, 1.0);
  k.y += randomPoints(rng, 6, 5.0);
  Eigen::Matrix3Xd x7(3, 7), y7(3, 7);
  x7 << k.x, k.x.col(2);
  y7 << k.y, k.y.col(2);
  const FitResult duplicated = fitSimilarity(x7, y7, ones(7));
  Eigen::VectorXd w = ones(6);
  w(2) = std::sqrt(2.0);
  const FitResult weighted = fitSimilarity(k.x, k.y, w);
  EXPECT_NEAR(duplicated.transform.scale, weighted.transform.scale, 1e-13);
  EXPECT_LT(maxDiff(duplicated.transform.rotation, weighted.transform.rotation), 1e-13);
  EXPECT_LT((duplicated.transform.translation - weighted.transform.translation).norm(), 1e-10);
  EXPECT_NEAR(duplicated.rms, weighted.rms, 1e-12);
}

TEST(Weights, WeightsChangeTheFitWhenTheDataAreNoisy) {
  // Guards the previous tests against a fit that ignores weights altogether.
  std::mt19937_64 rng(15);
  Known k = makeKnown(rng, 6, 100.0, 1.0);
  k.y.col(0) += Eigen::Vector3d(20.0, 0.0, 0.0);
  Eigen::VectorXd w = ones(6);
  w(0) = 0.1;
  const FitResult a = fitSimilarity(k.x, k.y, ones(6));
  const FitResult b = fitSimilarity(k.x, k.y, w);
  EXPECT_GT((a.transform.translation - b.transform.translation).norm(), 1.0);
  EXPECT_LT(b.distance(1), a.distance(1));
}

TEST(Weights, NegativeOrNonFiniteWeightsAreErrors) {
  std::mt19937_64 rng(16);
  const Known k = makeKnown(rng, 5, 100.0, 1.0);
  const std::vector<std::string> names{"a", "b", "c", "d", "e"};
  Eigen::VectorXd w = ones(5);
  w(1) = -0.5;
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, w, {}, names), InvalidWeightError, "landmark 'b': weight -0.5");
  w(1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, w, {}, names), InvalidWeightError, "not finite");
  w(1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, w, {}, names), InvalidWeightError, "landmark 'b'");
  // All equal and negative: the squares are those of an unweighted fit, but w < 0 is still
  // an error (the moment pass's equal-weights shortcut must not hide it).
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, -ones(5), {}, names), InvalidWeightError, "landmark 'a': weight -1");
  w = ones(5);
  w(4) = -1.0;
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, w, {}, names), InvalidWeightError, "landmark 'e': weight -1");
}

TEST(Weights, NegativeZeroIsAMissingLandmarkNotAnError) {
  std::mt19937_64 rng(16);
  const Known k = makeKnown(rng, 5, 100.0, 1.0);
  Eigen::VectorXd w = ones(5);
  w(0) = -0.0;
  w(3) = -0.0;
  const FitResult fit = fitSimilarity(k.x, k.y, w);
  EXPECT_EQ(fit.usedLandmarks(), 3);
  EXPECT_NEAR(fit.transform.scale, k.s, 1e-12);
}

TEST(Weights, EqualWeightsOfAnyValueGiveTheUnweightedFit) {
  std::mt19937_64 rng(18);
  Known k = makeKnown(rng, 11, 100.0, 0.9);
  k.y += randomPoints(rng, 11, 2.0);
  const FitResult ones_fit = fitSimilarity(k.x, k.y, ones(11));
  for (double w : {1e-3, 0.7, 1.0, 3.0, 1e4}) {
    const FitResult fit = fitSimilarity(k.x, k.y, Eigen::VectorXd::Constant(11, w));
    EXPECT_NEAR(fit.transform.scale, ones_fit.transform.scale, 1e-13) << w;
    EXPECT_LT((fit.transform.rotation - ones_fit.transform.rotation).norm(), 1e-13) << w;
    EXPECT_LT((fit.residuals - ones_fit.residuals).norm(), 1e-10) << w;
    EXPECT_NEAR(fit.rms, ones_fit.rms, 1e-12 * ones_fit.rms) << w;  // RMS is normalised by W
    EXPECT_NEAR(fit.moments.total_weight, 11 * w * w, 1e-12 * 11 * w * w) << w;
  }
}

TEST(Invariance, TranslatingBothFramesLeavesRotationAndScaleUnchanged) {
  std::mt19937_64 rng(17);
  Known k = makeKnown(rng, 10, 100.0, 1.05);
  k.y += randomPoints(rng, 10, 3.0);
  const FitResult a = fitSimilarity(k.x, k.y, ones(10));
  const Eigen::Vector3d tx(1e4, -2e4, 3e3), ty(-5e3, 7e2, 9e4);
  const FitResult b = fitSimilarity(k.x.colwise() + tx, k.y.colwise() + ty, ones(10));
  EXPECT_NEAR(a.transform.scale, b.transform.scale, 1e-12);
  EXPECT_LT(maxDiff(a.transform.rotation, b.transform.rotation), 1e-12);
  // v' = v + ty - s R tx
  const Eigen::Vector3d expected_v = a.transform.translation + ty - a.transform.scale * (a.transform.rotation * tx);
  EXPECT_LT((b.transform.translation - expected_v).norm(), 1e-8);
  EXPECT_NEAR(a.rms, b.rms, 1e-9);
}

TEST(Invariance, CoordinatesFarFromTheOriginKeepFullPrecision) {
  std::mt19937_64 rng(18);
  Known k = makeKnown(rng, 10, 100.0, 1.0);
  const Eigen::Vector3d far(1e6, -1e6, 1e6);
  const FitResult fit = fitSimilarity(k.x.colwise() + far, k.y.colwise() + far, ones(10));
  EXPECT_NEAR(fit.transform.scale, 1.0, 1e-9);
  EXPECT_LT(maxDiff(fit.transform.rotation, k.R), 1e-9);
  EXPECT_LT(fit.rms, 1e-7);
}

TEST(Result, InverseMapsTargetBackToSource) {
  std::mt19937_64 rng(19);
  const Known k = makeKnown(rng, 8, 100.0, 1.7, true);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  const FitResult fit = fitSimilarity(k.x, k.y, ones(8), options);
  EXPECT_LT(maxDiff(fit.transform.inverse().apply(k.y), k.x), 1e-10);
  EXPECT_NEAR(fit.transform.inverse().scale * fit.transform.scale, 1.0, 1e-15);
}

TEST(Result, ApplyToMatchesApplyAndWorksInPlace) {
  std::mt19937_64 rng(25);
  SimilarityTransform t;
  t.scale = 1.7;
  t.rotation = randomRotation(rng) * reflectionMatrix(MirrorPlane::X);
  t.translation = Eigen::Vector3d(3, -4, 5);
  Eigen::Matrix3Xd points = randomPoints(rng, 50, 100.0);
  const Eigen::Matrix3Xd expected = t.apply(points);
  Eigen::Matrix3Xd out(3, 50);
  t.applyTo(points, out);
  EXPECT_LT(maxDiff(out, expected), 1e-12);
  t.applyTo(points, points);  // in place
  EXPECT_LT(maxDiff(points, expected), 1e-12);
}

TEST(Result, ResidualsAndRmsAgreeWithTheMomentIdentity) {
  // E_min / W = sigma_y^2 - s^2 sigma_x^2 for a similarity fit (docs/math.md, "Residual").
  std::mt19937_64 rng(20);
  Known k = makeKnown(rng, 15, 100.0, 1.2);
  k.y += randomPoints(rng, 15, 6.0);
  const FitResult fit = fitSimilarity(k.x, k.y, ones(15));
  const CentredMoments m = computeMoments(k.x, k.y, ones(15));
  const double identity = m.target_scatter.trace() - std::pow(fit.transform.scale, 2) * m.source_scatter.trace();
  EXPECT_NEAR(fit.rms * fit.rms, identity, 1e-9 * m.target_scatter.trace());
  double sum = 0.0;
  for (Eigen::Index i = 0; i < fit.landmarkCount(); ++i) {
    const LandmarkResidual r = fit.landmark(i);
    EXPECT_NEAR(r.distance, r.residual.norm(), 1e-15);
    sum += r.residual.squaredNorm();
  }
  EXPECT_NEAR(fit.rms, std::sqrt(sum / 15.0), 1e-12);
  EXPECT_GT(fit.rms, 0.5);
}

TEST(Result, HelicalAnglesAreThoseOfTheRotation) {
  const Eigen::Vector3d theta_n = Eigen::Vector3d(0.3, -0.2, 0.5);
  Eigen::Matrix3Xd x(3, 4);
  x << 0, 100, 0, 0,  //
      0, 0, 100, 0,   //
      0, 0, 0, 100;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(theta_n.norm(), theta_n.normalized()).toRotationMatrix();
  const FitResult fit = fitSimilarity(x, R * x, ones(4));
  EXPECT_LT((fit.helical_angles_deg - theta_n * 180.0 / M_PI).norm(), 1e-10);
}

TEST(Result, HelicalAnglesAreThoseOfTheProperPartInEveryModeAndSolver) {
  // The fast solver takes them from its quaternion, the SVD path from R: both must be the
  // matrix form's helical vector of R, or of R_p = R M for a mirror.
  std::mt19937_64 rng(41);
  for (const bool mirror : {false, true}) {
    Known k = makeKnown(rng, 8, 100.0, 1.2, mirror);
    k.y += randomPoints(rng, 8, 1.0);
    for (const ReflectionMode reflection : {ReflectionMode::Forbid, ReflectionMode::Allow, ReflectionMode::Force}) {
      for (const auto solver : {detail::RotationSolver::Fast, detail::RotationSolver::ReferenceSvd}) {
        FitOptions options;
        options.reflection = reflection;
        options.mirror_plane = MirrorPlane::Y;
        const FitResult fit = detail::fitSimilarityWith(k.x, k.y, ones(8), options, {}, solver);
        const Eigen::Matrix3d proper =
            fit.mirrored ? Eigen::Matrix3d(fit.transform.rotation * reflectionMatrix(MirrorPlane::Y))
                         : fit.transform.rotation;
        EXPECT_EQ(fit.mirrored, reflection == ReflectionMode::Force || (reflection == ReflectionMode::Allow && mirror));
        EXPECT_EQ(fit.used_svd, solver == detail::RotationSolver::ReferenceSvd);
        EXPECT_LT((fit.helical_angles_deg - helicalVector(proper) * 180.0 / M_PI).norm(), 1e-10)
            << "mirror " << mirror << ", mode " << reflectionModeName(reflection) << ", svd " << fit.used_svd;
        EXPECT_GT(fit.helical_angles_deg.norm(), 1.0);
      }
    }
  }
}

// ---- Degenerate configurations: each its own error and message.

TEST(Degenerate, FewerThanThreeWeightedLandmarks) {
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 4) * 100.0;
  Eigen::VectorXd w = ones(4);
  w(0) = 0.0;
  w(2) = 0.0;
  EXPECT_THROW_WITH(fitSimilarity(x, x, w, {}, {"a", "b", "c", "d"}), TooFewLandmarksError,
                    "landmarks [b, d] (weight 0, left out: [a, c]): 2 landmark(s) with weight > 0");
}

TEST(Degenerate, CoincidentSourcePoints) {
  Eigen::Matrix3Xd x(3, 4);
  x.colwise() = Eigen::Vector3d(1.0, 2.0, 3.0);
  const Eigen::Matrix3Xd y = Eigen::Matrix3Xd::Random(3, 4) * 100.0;
  EXPECT_THROW_WITH(fitSimilarity(x, y, ones(4)), CoincidentPointsError, "all 4 source points coincide at (1, 2, 3)");
}

TEST(Degenerate, CoincidentTargetPoints) {
  const Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 4) * 100.0;
  Eigen::Matrix3Xd y(3, 4);
  y.colwise() = Eigen::Vector3d(1e6, 0.0, 0.0);
  EXPECT_THROW_WITH(fitSimilarity(x, y, ones(4)), CoincidentPointsError, "target points coincide");
}

TEST(Degenerate, CollinearPoints) {
  Eigen::Matrix3Xd x(3, 5);
  for (int i = 0; i < 5; ++i) x.col(i) = Eigen::Vector3d(1.0, 2.0, -1.0) * (10.0 * i) + Eigen::Vector3d(3, 4, 5);
  std::mt19937_64 rng(21);
  const Eigen::Matrix3d R = randomRotation(rng);
  EXPECT_THROW_WITH(fitSimilarity(x, 2.0 * R * x, ones(5), {}, {"p1", "p2", "p3", "p4", "p5"}),
                    CollinearPointsError, "landmarks [p1, p2, p3, p4, p5]: the source points are collinear");
  // Collinear in the target only.
  const Eigen::Matrix3Xd y = x;
  const Eigen::Matrix3Xd spread = Eigen::Matrix3Xd::Random(3, 5) * 50.0;
  EXPECT_THROW_WITH(fitSimilarity(spread, y, ones(5)), CollinearPointsError, "the target points are collinear");
}

TEST(Degenerate, NonFiniteCoordinates) {
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 4) * 100.0;
  Eigen::Matrix3Xd y = x;
  y(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW_WITH(fitSimilarity(x, y, ones(4), {}, {"a", "b", "c", "d"}), NonFiniteCoordinateError,
                    "landmark 'c': the target coordinates");
  x(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW_WITH(fitSimilarity(x, x, ones(4), {}, {"a", "b", "c", "d"}), NonFiniteCoordinateError,
                    "landmark 'a': the source coordinates (inf");
}

TEST(Degenerate, AllowWithThreeLandmarksCannotDecideHandedness) {
  std::mt19937_64 rng(22);
  const Known k = makeKnown(rng, 3, 100.0, 1.0, true);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, ones(3), options), HandednessUndecidableError,
                    "only 3 have weight > 0");
  EXPECT_THROW_WITH(fitSimilarity(k.x, k.y, ones(3), options), HandednessUndecidableError, "--reflection force");
}

TEST(Degenerate, AllowWithCoplanarLandmarksCannotDecideHandedness) {
  Eigen::Matrix3Xd x(3, 6);
  x << 0, 50, 0, 50, 20, 70,  //
      0, 0, 40, 40, 10, 90,   //
      7, 7, 7, 7, 7, 7;       // the plane z = 7
  std::mt19937_64 rng(23);
  const Eigen::Matrix3d R = randomRotation(rng);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  EXPECT_THROW_WITH(fitSimilarity(x, R * x, ones(6), options), HandednessUndecidableError,
                    "coplanar");
  // Forbid is fine with coplanar landmarks: the rotation is unique.
  const FitResult fit = fitSimilarity(x, R * x, ones(6));
  EXPECT_LT(maxDiff(fit.transform.rotation, R), 1e-12);
}

TEST(Degenerate, ForbidWithCoplanarMirroredDataIsTheEq24Case) {
  // A planar set and its mirror image through its own plane are related by a rotation.
  Eigen::Matrix3Xd x(3, 5);
  x << 0, 50, 0, 50, 20,  //
      0, 0, 40, 40, 10,   //
      0, 0, 0, 0, 0;
  const Eigen::Matrix3Xd y = reflectionMatrix(MirrorPlane::X) * x;
  const FitResult fit = fitSimilarity(x, y, ones(5));
  EXPECT_NEAR(fit.transform.determinant(), 1.0, 1e-12);
  EXPECT_LT(fit.rms, 1e-12);
}

TEST(Degenerate, AllowWarnsWhenHandednessIsWeak) {
  // Nearly planar (1 mm thick over 100 mm) with 2 mm noise: both candidates fit alike.
  std::mt19937_64 rng(24);
  Eigen::Matrix3Xd x = randomPoints(rng, 8, 100.0);
  x.row(2) *= 0.01;
  const Eigen::Matrix3Xd y = x + randomPoints(rng, 8, 4.0);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  const FitResult fit = fitSimilarity(x, y, ones(8), options);
  ASSERT_TRUE(fit.handedness.has_value());
  EXPECT_LT(fit.handedness->ratio(), 2.0);
  ASSERT_FALSE(fit.warnings.empty());
  EXPECT_NE(fit.warnings.back().message.find("handedness is weakly determined"), std::string::npos);
  EXPECT_EQ(fit.warnings.back().code, "fit.handedness_weak");
  EXPECT_EQ(fit.warnings.back().severity, Severity::Medium);
}

// Near-degenerate input gets either a correct result or the proper error, never a guess.
TEST(Degenerate, NearlyCollinearSetsAreFittedOrRefused) {
  std::mt19937_64 rng(26);
  const Eigen::Matrix3d R = randomRotation(rng);
  for (double thickness : {1e-2, 1e-4, 1e-6, 1e-12}) {
    Eigen::Matrix3Xd x = randomPoints(rng, 10, 100.0);
    x.row(1) *= thickness;  // spread 100 mm along x, 100 * thickness mm across
    x.row(2) *= thickness;
    const Eigen::Matrix3Xd y = 1.5 * R * x;
    // The principal variance ratio is thickness^2; below 1e-9 the set counts as collinear.
    if (thickness * thickness < 1e-9) {
      EXPECT_THROW_WITH(fitSimilarity(x, y, ones(10)), CollinearPointsError, "collinear");
      continue;
    }
    const FitResult fit = fitSimilarity(x, y, ones(10));
    // The rotation about the line is fixed by the thin spread: error ~ eps / thickness.
    EXPECT_LT(maxDiff(fit.transform.rotation, R), 1e-13 / thickness) << thickness;
    EXPECT_NEAR(fit.transform.scale, 1.5, 1e-12) << thickness;
  }
}

TEST(Degenerate, MismatchedSizesAreAnError) {
  EXPECT_THROW_WITH(fitSimilarity(Eigen::Matrix3Xd::Zero(3, 4), Eigen::Matrix3Xd::Zero(3, 5), ones(4)),
                    InvalidArgumentError, "4 source points, 5 target points");
}

TEST(Options, ParseNames) {
  EXPECT_EQ(parseReflectionMode("Allow"), ReflectionMode::Allow);
  EXPECT_EQ(parseMirrorPlane("z"), MirrorPlane::Z);
  EXPECT_EQ(parseFitMode("rigid"), FitMode::Rigid);
  EXPECT_THROW_WITH(parseReflectionMode("maybe"), InvalidArgumentError, "unknown reflection mode 'maybe'");
  EXPECT_THROW_WITH(parseMirrorPlane("w"), InvalidArgumentError, "use x, y or z");
}

}  // namespace
}  // namespace osteoscale

namespace osteoscale {
namespace {

// Real data: OpenSim scaled the gait2392 tibia isotropically by 0.988523 for subject01,
// and moved its muscle points with it (to 1e-6 m, i.e. 1e-3 mm).
TEST(BundledSpecimens, Gait2392TibiaRecoversOpenSimsScaleFactor) {
  const std::string root = OSTEOSCALE_SPECIMENS;
  const LandmarkSet generic = readLandmarksCsv(root + "/gait2392-right/tibia_r_attachments.csv");
  const LandmarkSet subject = readLandmarksCsv(root + "/gait2392-subject01/tibia_r_attachments.csv");
  EXPECT_EQ(generic.file_unit, LengthUnit::Metre);
  FitOptions options;
  options.reflection = ReflectionMode::Allow;
  const FitResult fit = fitSimilarity(matchLandmarks(generic, subject), options);
  EXPECT_EQ(fit.usedLandmarks(), 21);
  EXPECT_NEAR(fit.transform.scale, 0.988523, 2e-6);
  EXPECT_NEAR(fit.transform.determinant(), 1.0, 1e-12);
  EXPECT_FALSE(fit.handedness->mirror_chosen);
  EXPECT_LT(fit.transform.translation.norm(), 1e-3);       // mm
  EXPECT_LT(fit.helical_angles_deg.norm(), 1e-4);          // degrees
  EXPECT_LT(fit.rms, 1e-3);                                // the files' 1e-6 m rounding
  EXPECT_GT(fit.handedness->mirror_rms, 10.0);             // a mirror is clearly worse
}

}  // namespace
}  // namespace osteoscale
