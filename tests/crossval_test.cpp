#include "osteoscale/crossval/crossval.h"
#include "osteoscale/report/crossval_report.h"
#include "osteoscale/fit/error_prediction.h"
#include "osteoscale/report/report.h"
#include "osteoscale/report/surface_report.h"
#include "report/json_documents.h"
#include "test_support.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace osteoscale {
namespace {

using testing::randomPoints;
using testing::randomRotation;

LandmarkPairs makePairs(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, Eigen::VectorXd w = {}) {
  LandmarkPairs pairs;
  pairs.source = x;
  pairs.target = y;
  pairs.weights = w.size() == 0 ? Eigen::VectorXd::Ones(x.cols()) : w;
  for (Eigen::Index i = 0; i < x.cols(); ++i) pairs.names.push_back("L" + std::to_string(i + 1));
  return pairs;
}

/// A noisy similarity correspondence with spread ~extent mm around a far-off centre.
LandmarkPairs noisyPairs(std::mt19937_64& rng, Eigen::Index n, double noise, bool mirror) {
  Eigen::Matrix3d R = randomRotation(rng);
  if (mirror) R = R * reflectionMatrix(MirrorPlane::Z);
  const Eigen::Matrix3Xd x = randomPoints(rng, n, 120.0, Eigen::Vector3d(300.0, -50.0, 800.0));
  const Eigen::Matrix3Xd y = ((1.1 * R * x).colwise() + Eigen::Vector3d(-40.0, 10.0, 5.0)) + randomPoints(rng, n, noise);
  return makePairs(x, y);
}

void expectFoldsAgree(const CrossValidationResult& fast, const CrossValidationResult& naive) {
  ASSERT_EQ(fast.folds.size(), naive.folds.size());
  for (std::size_t j = 0; j < fast.folds.size(); ++j) {
    const CrossValidationFold& a = fast.folds[j];
    const CrossValidationFold& b = naive.folds[j];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.degenerate, b.degenerate);
    EXPECT_EQ(a.mirrored, b.mirrored);
    if (a.degenerate) continue;
    const double scale = std::max(1.0, b.measured.norm());
    EXPECT_LT((a.predicted - b.predicted).norm(), 1e-9 * scale) << a.name;
    EXPECT_NEAR(a.distance, b.distance, 1e-9 * scale) << a.name;
    EXPECT_NEAR(a.predicted_tre, b.predicted_tre, 1e-6 * std::max(b.predicted_tre, 1e-3)) << a.name;
    EXPECT_NEAR(a.fold_rms, b.fold_rms, 1e-6 * std::max(b.fold_rms, 1e-3)) << a.name;
    EXPECT_EQ(a.flagged, b.flagged);
  }
}

TEST(Downdate, DowndatedMomentsAreThoseOfTheOtherLandmarks) {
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

TEST(LeaveOneOut, FastAndNaivePathsAgreeOnRandomConfigurations) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> weight(0.2, 2.0);
  for (int trial = 0; trial < 40; ++trial) {
    const bool mirror = trial % 2 == 1;
    LandmarkPairs pairs = noisyPairs(rng, 5 + trial, 3.0, mirror);
    for (Eigen::Index i = 0; i < pairs.weights.size(); ++i) pairs.weights(i) = weight(rng);
    CrossValidationOptions options;
    options.fit.reflection = mirror ? ReflectionMode::Allow : ReflectionMode::Forbid;
    options.fit.mode = trial % 3 == 0 ? FitMode::Rigid : FitMode::Similarity;
    const CrossValidationResult fast = leaveOneOut(pairs, options);
    const CrossValidationResult naive = leaveOneOutNaive(pairs, options);
    expectFoldsAgree(fast, naive);
    if (mirror) {
      for (const auto& fold : fast.folds) EXPECT_TRUE(fold.mirrored);  // each fold decided afresh
    }
  }
}

TEST(LeaveOneOut, FastAndNaiveAgreeInForceModeOverManyFoldsWithMissingLandmarks) {
  // Several chunks of folds solved four at a time, a reflected source, weights 0 among them.
  std::mt19937_64 rng(43);
  for (Eigen::Index n : {7, 65, 150}) {
    LandmarkPairs pairs = noisyPairs(rng, n, 2.0, true);
    for (Eigen::Index i = 3; i < n; i += 11) pairs.weights(i) = 0.0;
    for (MirrorPlane plane : {MirrorPlane::X, MirrorPlane::Z}) {
      CrossValidationOptions options;
      options.fit.reflection = ReflectionMode::Force;
      options.fit.mirror_plane = plane;
      const CrossValidationResult fast = leaveOneOut(pairs, options);
      const CrossValidationResult naive = leaveOneOutNaive(pairs, options);
      expectFoldsAgree(fast, naive);
      for (const auto& fold : fast.folds) EXPECT_TRUE(fold.mirrored);
      EXPECT_EQ(fast.summary.folds, naive.summary.folds);
      EXPECT_NEAR(fast.summary.distance.median, naive.summary.distance.median, 1e-9);
    }
  }
}

TEST(LeaveOneOut, FastAndNaiveAgreeWhenFoldsPickDifferentEigenvectorColumns) {
  // A rotation whose quaternion has two equal largest components (w = x): with noise, the
  // folds of one batch take their eigenvector from different adjugate columns.
  std::mt19937_64 rng(44);
  const Eigen::Matrix3d R = Eigen::Quaterniond(1.0, 1.0, 0.1, 0.05).normalized().toRotationMatrix();
  for (int trial = 0; trial < 40; ++trial) {
    // Few landmarks and much noise: the folds differ by more than the two components do.
    const Eigen::Index n = 6 + trial % 4;
    const Eigen::Matrix3Xd x = randomPoints(rng, n, 100.0);
    const Eigen::Matrix3Xd y = (0.9 * R * x).colwise() + Eigen::Vector3d(5.0, 6.0, 7.0) + randomPoints(rng, n, 8.0);
    const LandmarkPairs pairs = makePairs(x, y);
    expectFoldsAgree(leaveOneOut(pairs), leaveOneOutNaive(pairs));
  }
}

// The predicted error is what a fold's distance should be, RMS: over many draws of
// Gaussian landmark noise, the mean of distance^2 / predicted_error^2 is 1, and the median
// of distance / predicted_error is that of a 3D Gaussian's length over its RMS, 0.888
// (sqrt(2.366 / 3)); 0.889 here. The old predicted TRE leaves out the held-out landmark's
// own noise and falls short of both: the distances are a median 1.83 x it.
TEST(PredictedError, LeaveOneOutConfirmsItOnGaussianTruth) {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> gaussian(0.0, 1.0);  // mm per axis
  std::vector<double> ratios, squares, tre_ratios;
  for (int draw = 0; draw < 400; ++draw) {
    const Eigen::Matrix3d R = randomRotation(rng);
    const Eigen::Matrix3Xd x = randomPoints(rng, 8, 120.0, Eigen::Vector3d(300.0, -50.0, 800.0));
    Eigen::Matrix3Xd y = (1.1 * R * x).colwise() + Eigen::Vector3d(-40.0, 10.0, 5.0);
    for (Eigen::Index i = 0; i < y.cols(); ++i) y.col(i) += testing::draw3(gaussian, rng);
    const CrossValidationResult cv = leaveOneOut(makePairs(x, y));
    EXPECT_EQ(cv.fle_source, "leave-one-out");
    for (const CrossValidationFold& f : cv.folds) {
      ratios.push_back(f.distance / f.predicted_error);
      squares.push_back(ratios.back() * ratios.back());
      tre_ratios.push_back(f.distance / f.predicted_tre);
    }
  }
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  double mean_square = 0.0;
  for (double q : squares) mean_square += q / static_cast<double>(squares.size());
  EXPECT_NEAR(median(ratios), 0.888, 0.06);
  EXPECT_NEAR(mean_square, 1.0, 0.15);  // 1.09 here: the median of 7 other folds runs a little low
  EXPECT_GT(median(tre_ratios), 1.3);  // the old prediction is optimistic
}

// Why a median check of distance / predicted error on 8 folds proves nothing: each fold's
// FLE comes from the other 7 folds' distances, whose median lies next to the whole set's
// middle, so the median ratio is 0.888 x (sqrt(k) + 1/sqrt(k)) / 2 >= 0.888, with k the
// ratio of the two middle distances, for any distances at all. Equal distances give
// exactly 0.888 (sqrt(0.788657), the median of a chi-square of 3 over its mean), and no
// data can push it below.
TEST(PredictedError, TheMedianRatioOfEightFoldsIsAnIdentityNotACheck) {
  const auto medianRatio = [](const std::vector<double>& distances) {
    const std::vector<double> q(distances.size(), 0.0);  // no TRE term: the identity is in the FLE
    const std::vector<double> fle = crossValidatedFleWithoutEach(distances, q);
    std::vector<double> ratios;
    for (std::size_t j = 0; j < distances.size(); ++j) ratios.push_back(distances[j] / fle[j]);
    std::sort(ratios.begin(), ratios.end());
    return 0.5 * (ratios[3] + ratios[4]);
  };
  EXPECT_NEAR(medianRatio(std::vector<double>(8, 5.0)), std::sqrt(0.788657), 1e-12);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> any(0.01, 100.0);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> distances(8);
    for (double& d : distances) d = any(rng);
    EXPECT_GE(medianRatio(distances), std::sqrt(0.788657) - 1e-9);
  }
}

TEST(PredictedError, AGivenFleIsUsedAsIs) {
  std::mt19937_64 rng(5);
  CrossValidationOptions options;
  options.fle = 2.0;
  const CrossValidationResult cv = leaveOneOut(noisyPairs(rng, 10, 1.0, false), options);
  EXPECT_EQ(cv.fle_source, "given");
  EXPECT_DOUBLE_EQ(cv.fle, 2.0);
  for (const CrossValidationFold& f : cv.folds) {
    EXPECT_NEAR(f.predicted_error, 2.0 * std::sqrt(1.0 + f.tre_factor2), 1e-12);
  }
}

TEST(LeaveOneOut, NoiseFreeKnownTruthGivesZeroErrors) {
  std::mt19937_64 rng(42);
  const LandmarkPairs pairs = noisyPairs(rng, 8, 0.0, true);
  CrossValidationOptions options;
  options.fit.reflection = ReflectionMode::Allow;
  const CrossValidationResult result = leaveOneOut(pairs, options);
  ASSERT_EQ(result.folds.size(), 8u);
  for (const auto& fold : result.folds) {
    EXPECT_LT(fold.distance, 1e-9) << fold.name;  // coordinates ~1e3 mm: ~1e-12 relative
    // The fold RMS comes from the moment identity E/W = sy2 - s^2 sx2, whose cancellation
    // leaves ~sqrt(eps) x the spread (120 mm): about 1e-6 mm here.
    EXPECT_LT(fold.predicted_tre, 1e-5);
    EXPECT_FALSE(fold.flagged);
    EXPECT_LT(fold.relative_difference.maxCoeff(), 1e-11);
  }
  EXPECT_LT(result.summary.distance.max, 1e-9);
}

TEST(LeaveOneOut, ALandmarkMovedByTenMillimetresIsFlaggedAndNoOther) {
  std::mt19937_64 rng(43);
  LandmarkPairs pairs = noisyPairs(rng, 12, 1.0, false);  // ±0.5 mm uniform noise
  pairs.target.col(4) += Eigen::Vector3d(6.0, -8.0, 0.0);  // 10 mm
  const CrossValidationResult result = leaveOneOut(pairs);
  for (const auto& fold : result.folds) {
    EXPECT_EQ(fold.flagged, fold.name == "L5") << fold.name << " distance " << fold.distance;
  }
  EXPECT_EQ(result.summary.flagged_folds, 1);
  EXPECT_GT(result.folds[4].distance, 9.0);
}

/// A long bone's landmarks (spreads 15, 15 and 120 mm) mapped by a similarity, with a
/// Gaussian picking error of RMS @p fle mm per point on the subject, as
/// scripts/loo-flag-thresholds.py draws them.
LandmarkPairs gaussianPairs(std::mt19937_64& rng, Eigen::Index n, double fle) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Matrix3Xd x(3, n), y(3, n);
  const Eigen::Matrix3d R = randomRotation(rng);
  for (Eigen::Index i = 0; i < n; ++i) {
    x.col(i) = testing::draw3(normal, rng).cwiseProduct(Eigen::Vector3d(15.0, 15.0, 120.0));
    const Eigen::Vector3d e = testing::draw3(normal, rng);
    y.col(i) = 1.1 * R * x.col(i) + Eigen::Vector3d(5.0, 5.0, 5.0) + fle / std::sqrt(3.0) * e;
  }
  return makePairs(x, y);
}

/// sqrt(q / 3), q the upper @p tail quantile of a chi-square of 3 degrees of freedom: the
/// ratio d / e that one fold exceeds with probability @p tail when its error e is known.
double knownErrorRatio(double tail) {
  const auto survival = [](double q) {  // P(chi2_3 > q)
    return std::erfc(std::sqrt(q / 2.0)) + std::sqrt(2.0 * q / M_PI) * std::exp(-q / 2.0);
  };
  double lo = 0.0, hi = 100.0;
  for (int k = 0; k < 200; ++k) (survival(0.5 * (lo + hi)) > tail ? lo : hi) = 0.5 * (lo + hi);
  return std::sqrt(0.5 * (lo + hi) / 3.0);
}

// The flag rule's calibration: sets with no misplaced landmark show a flag in 5 % of
// cases at every n. 1,000 sets give the rate to +-0.7 % (one binomial SD), so the bounds
// hold it to 5 +-2.5 %. The wrong estimator beside it, Bonferroni's ratio for folds whose
// error were known (not measured from the other folds), flags clean sets far more often:
// the calibration can tell the two apart.
TEST(LeaveOneOutFlags, ASetWithNoMisplacedLandmarkShowsAFlagInFivePercentOfCases) {
  std::mt19937_64 rng(2026);
  CrossValidationOptions options;
  options.flag_min_distance = 0.0;  // the ratio alone
  for (Eigen::Index n : {6, 12, 100}) {
    const int sets = 1000;
    int flagged = 0, flagged_by_known_error = 0;
    const double bonferroni = knownErrorRatio(0.05 / static_cast<double>(n));
    for (int t = 0; t < sets; ++t) {
      const CrossValidationResult result = leaveOneOut(gaussianPairs(rng, n, 1.0), options);
      flagged += result.summary.flagged_folds > 0 ? 1 : 0;
      const bool beyond = std::any_of(result.folds.begin(), result.folds.end(), [&](const CrossValidationFold& f) {
        return f.error_ratio > bonferroni;
      });
      flagged_by_known_error += beyond ? 1 : 0;
    }
    const double rate = flagged / static_cast<double>(sets);
    EXPECT_GT(rate, 0.025) << "n = " << n;
    EXPECT_LT(rate, 0.075) << "n = " << n;
    std::printf("n = %d: %.3f of clean sets flagged; %.3f by the ratio of a known error\n", static_cast<int>(n), rate,
                flagged_by_known_error / static_cast<double>(sets));
    // Only where few folds measure the FLE does its uncertainty matter: at n = 100 the two
    // rules are close (6 % against 5 %).
    if (n <= 12) EXPECT_GT(flagged_by_known_error / static_cast<double>(sets), 0.075) << "n = " << n;
  }
}

// A landmark far from the others (an ankle landmark beside seven at the knee) is predicted
// by a long lever, so its fold's distance is large for a well-placed landmark too. Its
// predicted error says so; three times the median distance does not, and the earlier rule
// (the default until now) flagged it in most sets.
TEST(LeaveOneOutFlags, AFarLandmarkIsNotFlaggedForItsLeverage) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int sets = 200;
  int flagged = 0, flagged_by_median = 0;
  CrossValidationOptions by_median;
  by_median.flag_factor = 3.0;
  for (int t = 0; t < sets; ++t) {
    Eigen::Matrix3Xd x = randomPoints(rng, 8, 40.0);
    x.col(7) = Eigen::Vector3d(0.0, 0.0, -350.0);
    const Eigen::Matrix3d R = randomRotation(rng);
    Eigen::Matrix3Xd y(3, 8);
    for (Eigen::Index i = 0; i < 8; ++i) {
      y.col(i) = R * x.col(i) + testing::draw3(normal, rng) / std::sqrt(3.0);
    }
    const LandmarkPairs pairs = makePairs(x, y);
    flagged += leaveOneOut(pairs).folds[7].flagged ? 1 : 0;
    flagged_by_median += leaveOneOut(pairs, by_median).folds[7].flagged ? 1 : 0;
  }
  EXPECT_LT(flagged, sets / 10);
  EXPECT_GT(flagged_by_median, sets / 2);
}

// ... and a landmark misplaced by 6 mm among twelve picked to 1 mm RMS is flagged in
// nearly every set, with hardly any other landmark beside it.
TEST(LeaveOneOutFlags, AMisplacedLandmarkIsFlaggedAgainstItsPredictedError) {
  std::mt19937_64 rng(99);
  const int sets = 200;
  int found = 0, others = 0;
  for (int t = 0; t < sets; ++t) {
    LandmarkPairs pairs = gaussianPairs(rng, 12, 1.0);
    pairs.target.col(3) += 6.0 * randomRotation(rng).col(0);
    const CrossValidationResult result = leaveOneOut(pairs);
    found += result.folds[3].flagged ? 1 : 0;
    others += static_cast<int>(result.summary.flagged_folds) - (result.folds[3].flagged ? 1 : 0);
    EXPECT_GT(result.folds[3].error_ratio, 2.0) << "set " << t;
  }
  EXPECT_GT(found, sets * 95 / 100);
  EXPECT_LT(others, sets / 10);
}

TEST(LeaveOneOut, ADegenerateFoldIsReportedNotSkipped) {
  // Four landmarks on a line and one off it: without the fifth, the rest are collinear.
  Eigen::Matrix3Xd x(3, 5);
  x << 0, 10, 20, 30, 5,  //
      0, 0, 0, 0, 40,     //
      0, 0, 0, 0, 25;
  const LandmarkPairs pairs = makePairs(x, 2.0 * x);
  const CrossValidationResult result = leaveOneOut(pairs);
  ASSERT_EQ(result.folds.size(), 5u);
  EXPECT_TRUE(result.folds[4].degenerate);
  EXPECT_NE(result.folds[4].degenerate_reason.find("the fold without 'L5'"), std::string::npos);
  EXPECT_NE(result.folds[4].degenerate_reason.find("collinear"), std::string::npos);
  for (int j = 0; j < 4; ++j) EXPECT_FALSE(result.folds[j].degenerate);
  EXPECT_EQ(result.summary.degenerate_folds, 1);
  const CrossValidationResult naive = leaveOneOutNaive(pairs);
  EXPECT_TRUE(naive.folds[4].degenerate);
  const std::string markdown = formatCrossValidationMarkdown(result, "t");
  EXPECT_NE(markdown.find("| 5 L5 | degenerate |"), std::string::npos) << markdown;
  EXPECT_NE(markdown.find("1 degenerate"), std::string::npos);
}

TEST(LeaveOneOut, MissingLandmarksAreNeitherFoldsNorUsed) {
  std::mt19937_64 rng(44);
  LandmarkPairs pairs = noisyPairs(rng, 8, 2.0, false);
  pairs.weights(2) = 0.0;
  pairs.target.col(2).setConstant(std::numeric_limits<double>::quiet_NaN());
  const CrossValidationResult result = leaveOneOut(pairs);
  ASSERT_EQ(result.folds.size(), 7u);
  for (const auto& fold : result.folds) EXPECT_NE(fold.name, "L3");
  // The same as deleting the landmark.
  LandmarkPairs removed;
  removed.source.resize(3, 7);
  removed.target.resize(3, 7);
  removed.source << pairs.source.leftCols(2), pairs.source.rightCols(5);
  removed.target << pairs.target.leftCols(2), pairs.target.rightCols(5);
  removed.weights = Eigen::VectorXd::Ones(7);
  removed.names = {"L1", "L2", "L4", "L5", "L6", "L7", "L8"};
  const CrossValidationResult reference = leaveOneOut(removed);
  for (std::size_t j = 0; j < 7; ++j) {
    EXPECT_NEAR(result.folds[j].distance, reference.folds[j].distance, 1e-9);
  }
}

TEST(LeaveOneOut, NeedsFourLandmarks) {
  std::mt19937_64 rng(45);
  const LandmarkPairs pairs = noisyPairs(rng, 3, 1.0, false);
  EXPECT_THROW_WITH(leaveOneOut(pairs), TooFewLandmarksError, "at least 4 landmarks");
}

TEST(LeaveOneOut, Table1Layout) {
  std::mt19937_64 rng(46);
  const LandmarkPairs pairs = noisyPairs(rng, 6, 2.0, false);
  const CrossValidationResult result = leaveOneOut(pairs);
  const std::string markdown = formatCrossValidationMarkdown(result, "Tibia");
  EXPECT_NE(markdown.find("## Tibia"), std::string::npos);
  EXPECT_NE(markdown.find("| Point excluded/predicted | x | y | z | distance (mm) | predicted TRE (mm) |"),
            std::string::npos);
  const auto& f = result.folds[0];
  const std::string first_row = fmt::format("| 1 L1 | {:.3f} | {:.3f} | {:.3f} | {:.2f} | {:.2f} |",
                                            f.relative_difference.x(), f.relative_difference.y(),
                                            f.relative_difference.z(), f.distance, f.predicted_tre);
  EXPECT_NE(markdown.find(first_row), std::string::npos) << markdown;
  double mean_x = 0.0;
  for (const auto& fold : result.folds) mean_x += fold.relative_difference.x() / 6.0;
  EXPECT_NEAR(result.summary.relative_difference[0].mean, mean_x, 1e-15);
  EXPECT_NE(markdown.find(fmt::format("| Mean | {:.3f} |", mean_x)), std::string::npos);
  for (const char* row : {"| Median |", "| Max |", "| RMS |"}) EXPECT_NE(markdown.find(row), std::string::npos);
}

TEST(LeaveOneOut, SummaryStatistics) {
  std::mt19937_64 rng(47);
  const CrossValidationResult result = leaveOneOut(noisyPairs(rng, 7, 3.0, false));
  std::vector<double> d;
  double sum = 0.0, sum2 = 0.0;
  for (const auto& fold : result.folds) {
    d.push_back(fold.distance);
    sum += fold.distance;
    sum2 += fold.distance * fold.distance;
  }
  std::sort(d.begin(), d.end());
  EXPECT_NEAR(result.summary.distance.mean, sum / 7.0, 1e-12);
  EXPECT_EQ(result.summary.distance.median, d[3]);
  EXPECT_EQ(result.summary.distance.max, d[6]);
  EXPECT_NEAR(result.summary.distance.rms, std::sqrt(sum2 / 7.0), 1e-12);
}

// ---- Predicted TRE (Fitzpatrick, West & Maurer 1998)

/// The statistics of one quantity by sorting: the brute-force reference.
FoldStatistics sortedStatistics(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  FoldStatistics s;
  for (double x : v) s.mean += x, s.rms += x * x;
  s.mean /= static_cast<double>(n);
  s.rms = std::sqrt(s.rms / static_cast<double>(n));
  s.max = v.back();
  s.median = n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  return s;
}

TEST(LeaveOneOut, SummaryStatisticsMatchSortingForEvenAndOddCountsAndNonFiniteValues) {
  std::mt19937_64 rng(48);
  for (Eigen::Index n : {8, 9, 37, 64, 101}) {
    LandmarkPairs pairs = noisyPairs(rng, n, 3.0, false);
    // A measured coordinate of 0: that fold's relative difference on z is NaN, and only
    // that value is left out of the z statistics.
    pairs.target(2, 1) = 0.0;
    const CrossValidationResult result = leaveOneOut(pairs);
    const auto column = [&](auto quantity) {
      std::vector<double> v;
      for (const auto& fold : result.folds) v.push_back(quantity(fold));
      return v;
    };
    const auto expectSame = [&](const FoldStatistics& a, const FoldStatistics& b, const char* what) {
      EXPECT_NEAR(a.mean, b.mean, 1e-12 * (1.0 + b.max)) << what << " n = " << n;
      EXPECT_EQ(a.median, b.median) << what << " n = " << n;
      EXPECT_EQ(a.max, b.max) << what << " n = " << n;
      EXPECT_NEAR(a.rms, b.rms, 1e-12 * (1.0 + b.max)) << what << " n = " << n;
    };
    const CrossValidationSummary& s = result.summary;
    expectSame(s.distance, sortedStatistics(column([](const auto& f) { return f.distance; })), "distance");
    expectSame(s.predicted_tre, sortedStatistics(column([](const auto& f) { return f.predicted_tre; })), "TRE");
    for (int k = 0; k < 3; ++k) {
      expectSame(s.relative_difference[k],
                 sortedStatistics(column([k](const auto& f) { return f.relative_difference(k); })), "relative");
      expectSame(s.absolute_error[k], sortedStatistics(column([k](const auto& f) { return std::abs(f.error(k)); })),
                 "absolute");
    }
    EXPECT_TRUE(std::isnan(result.folds[1].relative_difference(2)));
  }
}

// The O(n) FLE of all folds but one against leaving each out and taking the median anew,
// to the bit: odd and even counts, ties at the middle, and entries without an estimate.
TEST(PredictedError, TheFleWithoutEachFoldIsTheMedianOfTheOthersToTheBit) {
  std::mt19937_64 rng(34);
  std::uniform_real_distribution<double> uniform(0.0, 5.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::size_t ties_at_the_middle = 0;
  for (std::size_t n : {1, 2, 3, 4, 5, 8, 9, 36, 37}) {
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<double> distances(n), factors(n);
      for (std::size_t i = 0; i < n; ++i) {
        // Every third trial draws from four values only, so that the middle is tied.
        distances[i] = trial % 3 == 0 ? std::floor(uniform(rng)) : uniform(rng);
        factors[i] = trial % 3 == 0 ? 0.25 : uniform(rng) / 10.0;
        if (trial % 4 == 1 && i % 5 == 2) distances[i] = nan;  // a degenerate fold
      }
      const std::vector<double> fast = crossValidatedFleWithoutEach(distances, factors);
      ASSERT_EQ(fast.size(), n);
      for (std::size_t j = 0; j < n; ++j) {
        std::vector<double> others = distances;
        others[j] = nan;
        const double naive = crossValidatedFle(others, factors);
        if (std::isnan(naive)) {
          EXPECT_TRUE(std::isnan(fast[j])) << "n " << n << " fold " << j;
        } else {
          EXPECT_EQ(fast[j], naive) << "n " << n << " trial " << trial << " fold " << j;
        }
        ties_at_the_middle += trial % 3 == 0 && n > 4 && fast[j] == crossValidatedFle(distances, factors) ? 1 : 0;
      }
    }
  }
  EXPECT_GT(ties_at_the_middle, 0u);  // the tied case was reached
}

// The fit JSON with its landmarks formatted one at a time is formatJson(fitToJson()) to
// the byte: names that need escaping or are not UTF-8, a missing landmark (nulls), keys
// added before and after "landmarks", and fits of 3 to 500 landmarks.
TEST(FitJson, TheLandmarksFormattedOneAtATimeAreTheWholeDocumentToTheByte) {
  std::mt19937_64 rng(30);
  for (Eigen::Index n : {3, 4, 17, 500}) {
    LandmarkPairs pairs = noisyPairs(rng, n, 0.5, n % 2 == 1);
    pairs.names[0] = "quote \" back\\slash\ttab \xe9 not UTF-8";
    pairs.names[1] = "caf\xc3\xa9 \xe2\x80\x94 dash";
    if (n > 3) pairs.weights(2) = 0.0;
    const FitResult fit = fitSimilarity(pairs, FitOptions{});
    nlohmann::json json = fitToJsonWithoutLandmarks(fit, {"a.csv", "b.csv"});
    json["aardvark"] = {{"first", 1}};  // a key before "landmarks"
    json["zebra"] = nlohmann::json::array();
    nlohmann::json whole = fitToJson(fit, {"a.csv", "b.csv"});
    whole["aardvark"] = json["aardvark"];
    whole["zebra"] = json["zebra"];
    EXPECT_EQ(formatFitJson(json, fit), formatJson(whole)) << n;
    // With a surface refinement's fields on the first landmarks, as addSurfaceRefinement
    // adds them (one not finite).
    const std::vector<double> discrepancy{1.5, std::numeric_limits<double>::quiet_NaN(), 29.25};
    const std::vector<bool> inconsistent{false, false, true};
    for (std::size_t i = 0; i < discrepancy.size(); ++i) {
      whole["landmarks"][i]["surface_discrepancy"] =
          std::isfinite(discrepancy[i]) ? nlohmann::json(discrepancy[i]) : nlohmann::json(nullptr);
      whole["landmarks"][i]["inconsistent"] = static_cast<bool>(inconsistent[i]);
    }
    EXPECT_EQ(formatFitJson(json, fit, {&discrepancy, &inconsistent}), formatJson(whole)) << n;
  }
}

TEST(PredictedTre, AtTheCentroidItIsFleOverRootN) {
  Eigen::Matrix3Xd x(3, 6);
  x << 50, -50, 0, 0, 0, 0,  //
      0, 0, 30, -30, 0, 0,   //
      0, 0, 0, 0, 20, -20;
  const CentredMoments m = computeMoments(x, x, Eigen::VectorXd::Ones(6));
  const FiducialConfiguration config = FiducialConfiguration::fromSourceMoments(m);
  EXPECT_NEAR(config.predictTre(Eigen::Vector3d::Zero(), 2.0), 2.0 / std::sqrt(6.0), 1e-12);
  // Farther from the centroid, larger.
  EXPECT_GT(config.predictTre(Eigen::Vector3d(0, 0, 100), 2.0), config.predictTre(Eigen::Vector3d(0, 0, 10), 2.0));
}

TEST(PredictedTre, FleFromFreCountsTheFittedParameters) {
  EXPECT_NEAR(estimateFle(1.0, 6, FitMode::Rigid), 1.0 / std::sqrt(1.0 - 2.0 / 6.0), 1e-15);
  EXPECT_NEAR(estimateFle(1.0, 7, FitMode::Similarity), 1.0 / std::sqrt(1.0 - 7.0 / 21.0), 1e-15);
}

// Brute force: the RMS TRE over many noisy rigid fits matches the prediction.
TEST(PredictedTre, MatchesMonteCarloForRigidFits) {
  std::mt19937_64 rng(48);
  Eigen::Matrix3Xd x(3, 6);
  x << 40, -30, 10, 0, 25, -15,  //
      0, 20, -35, 15, 5, -5,     //
      10, -10, 0, 30, -25, 5;
  const Eigen::Vector3d target(60.0, 80.0, -40.0);
  const double fle = 1.5;  // per-point RMS (isotropic, sigma = fle / sqrt(3) per axis)
  std::normal_distribution<double> noise(0.0, fle / std::sqrt(3.0));
  FitOptions rigid;
  rigid.mode = FitMode::Rigid;
  double sum2 = 0.0;
  const int trials = 4000;
  for (int t = 0; t < trials; ++t) {
    Eigen::Matrix3Xd y = x;
    for (Eigen::Index i = 0; i < y.size(); ++i) y.data()[i] += noise(rng);
    const FitResult fit = fitSimilarity(x, y, Eigen::VectorXd::Ones(6), rigid);
    sum2 += (fit.transform.apply(target) - target).squaredNorm();
  }
  const double measured = std::sqrt(sum2 / trials);
  const CentredMoments m = computeMoments(x, x, Eigen::VectorXd::Ones(6));
  const double predicted = FiducialConfiguration::fromSourceMoments(m).predictTre(target, fle);
  EXPECT_NEAR(measured, predicted, 0.1 * predicted);
}

}  // namespace
}  // namespace osteoscale
