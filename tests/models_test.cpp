#include "osteoscale/models/models.h"
#include "osteoscale/fit/error_prediction.h"
#include "osteoscale/report/model_report.h"
#include "report/json_documents.h"
#include "test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace osteoscale {
namespace {

/// @p n points in a tibia-sized box (80 x 70 x 340 mm) far from the origin, as a
/// segmented bone's frame would put them.
Eigen::Matrix3Xd boxPoints(Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  Eigen::Matrix3Xd x(3, n);
  for (Eigen::Index i = 0; i < n; ++i) x.col(i) = Eigen::Vector3d(600, 420, 320) + testing::draw3(u, rng).cwiseProduct(Eigen::Vector3d(80, 70, 340));
  return x;
}

LandmarkPairs pairsOf(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y) {
  LandmarkPairs p;
  p.source = x;
  p.target = y;
  p.weights = Eigen::VectorXd::Ones(x.cols());
  for (Eigen::Index i = 0; i < x.cols(); ++i) p.names.push_back("p" + std::to_string(i));
  return p;
}

Eigen::Matrix3Xd withNoise(Eigen::Matrix3Xd y, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, sigma);
  for (Eigen::Index i = 0; i < y.cols(); ++i) y.col(i) += testing::draw3(g, rng);
  return y;
}

Eigen::Matrix<double, 3, 4> knownAffine(bool mirror) {
  Eigen::Matrix<double, 3, 4> a;
  Eigen::Matrix3d l = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1.0, -0.4).normalized()).toRotationMatrix() *
                      Eigen::Vector3d(1.12, 0.91, 1.04).asDiagonal();
  l(0, 2) += 0.08;  // a shear
  if (mirror) l.row(0) *= -1.0;
  a << l, Eigen::Vector3d(-40.0, 15.0, 70.0);
  return a;
}

Eigen::Matrix3Xd applyAffine(const Eigen::Matrix<double, 3, 4>& a, const Eigen::Matrix3Xd& x) {
  return (a.leftCols<3>() * x).colwise() + a.col(3);
}

/// A smooth non-homogeneous deformation outside every model's family: the known affine
/// map plus a bend of the shaft, quadratic along its length (8 mm at the ends).
Eigen::Matrix3Xd bent(const Eigen::Matrix3Xd& x) {
  Eigen::Matrix3Xd y = applyAffine(knownAffine(false), x);
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    const double t = (x(2, i) - 320.0) / 170.0;
    y(0, i) += 8.0 * t * t;
    y(1, i) += 3.0 * t * t * t;
  }
  return y;
}

TEST(Affine, RecoversAKnownAffineMapExactly) {
  const Eigen::Matrix3Xd x = boxPoints(9, 1);
  const PointModel m = fitAffine(pairsOf(x, applyAffine(knownAffine(false), x)), ReflectionMode::Forbid);
  EXPECT_EQ(m.kind, ModelKind::Affine);
  EXPECT_LT((m.affine - knownAffine(false)).cwiseAbs().maxCoeff(), 1e-9);
  const Eigen::Matrix3Xd elsewhere = boxPoints(20, 2);
  EXPECT_LT((m.apply(elsewhere) - applyAffine(knownAffine(false), elsewhere)).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_FALSE(m.mirrored());
}

TEST(Affine, AMirrorIsRefusedByForbidAndKeptByAllow) {
  const Eigen::Matrix3Xd x = boxPoints(9, 3);
  const LandmarkPairs pairs = pairsOf(x, applyAffine(knownAffine(true), x));
  EXPECT_THROW_WITH(fitAffine(pairs, ReflectionMode::Forbid), InvalidArgumentError, "the affine map mirrors");
  const PointModel m = fitAffine(pairs, ReflectionMode::Allow);
  EXPECT_TRUE(m.mirrored());
  EXPECT_LT(m.determinant(), 0.0);
  EXPECT_THROW_WITH(fitAffine(pairsOf(x, applyAffine(knownAffine(false), x)), ReflectionMode::Force),
                    InvalidArgumentError, "does not mirror");
}

TEST(Models, DegenerateLandmarksGetAClearErrorForEachModel) {
  const Eigen::Matrix3Xd x = boxPoints(8, 4);
  EXPECT_THROW_WITH(fitAffine(pairsOf(x.leftCols(3), x.leftCols(3)), ReflectionMode::Allow), TooFewLandmarksError,
                    "the affine model needs at least 4 landmarks with weight > 0, but there are 3");
  EXPECT_THROW_WITH(fitThinPlateSpline(pairsOf(x.leftCols(4), x.leftCols(4)), 0.0, ReflectionMode::Allow),
                    TooFewLandmarksError, "the tps model needs at least 5");
  Eigen::Matrix3Xd flat = x;
  flat.row(1).setConstant(420.0);  // all in one plane
  EXPECT_THROW_WITH(fitAffine(pairsOf(flat, flat), ReflectionMode::Allow), RankDeficientError,
                    "the 8 landmarks are coplanar or collinear");
  EXPECT_THROW_WITH(fitThinPlateSpline(pairsOf(flat, flat), 1.0, ReflectionMode::Allow), RankDeficientError,
                    "coplanar or collinear");
  EXPECT_THROW_WITH(fitThinPlateSpline(pairsOf(x, x), -1.0, ReflectionMode::Allow), InvalidArgumentError,
                    "must be finite and not negative");
  EXPECT_THROW_WITH(leaveOneOutModel(pairsOf(x.leftCols(4), x.leftCols(4)), ModelKind::Affine, {}),
                    TooFewLandmarksError, "affine leave-one-out model needs at least 5");
}

TEST(ThinPlateSpline, InterpolatesExactlyAtLambdaZero) {
  const Eigen::Matrix3Xd x = boxPoints(12, 5);
  const Eigen::Matrix3Xd y = bent(x);
  const PointModel m = fitThinPlateSpline(pairsOf(x, y), 0.0, ReflectionMode::Forbid);
  // The bordered system is solved in mm with a 340 mm spread: round-off is 1e-10 mm.
  EXPECT_LT((m.apply(x) - y).cwiseAbs().maxCoeff(), 1e-8);
  // And the affine part carries no kernel: sum_k c_k = 0 and sum_k c_k x_k^T = 0.
  EXPECT_LT(m.coefficients.rowwise().sum().cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((m.coefficients * x.transpose()).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(ThinPlateSpline, TendsToTheAffineLeastSquaresFitAsLambdaGrows) {
  std::mt19937_64 rng(6);
  const Eigen::Matrix3Xd x = boxPoints(12, 7);
  const LandmarkPairs pairs = pairsOf(x, withNoise(bent(x), 1.0, rng));
  const PointModel affine = fitAffine(pairs, ReflectionMode::Forbid);
  const Eigen::Matrix3Xd elsewhere = boxPoints(30, 8);
  double previous = std::numeric_limits<double>::infinity();
  for (const double lambda : {1e2, 1e4, 1e6, 1e8}) {
    const PointModel tps = fitThinPlateSpline(pairs, lambda, ReflectionMode::Forbid);
    const double gap = (tps.apply(elsewhere) - affine.apply(elsewhere)).cwiseAbs().maxCoeff();
    EXPECT_LT(gap, previous) << lambda;  // closer with every step
    previous = gap;
  }
  EXPECT_LT(previous, 1e-3);  // mm, at lambda = 1e8 (the kernel's mean is ~190 mm)
}

TEST(LeaveOneOut, TheAffineClosedFormNeedsNoNByNMatrixAndEqualsRefitsOnTwentyThousandRows) {
  // 20,000 rows: the n x n leave-one-out weights were 3.2 GB and 26 s in `fit`; the
  // closed form from the hat matrix's diagonal is O(n). Sampled folds against refits
  // without the row.
  std::mt19937_64 rng(12);
  const Eigen::Index n = 20000;
  const Eigen::Matrix3Xd x = boxPoints(n, 12);
  LandmarkPairs pairs = pairsOf(x, withNoise(applyAffine(knownAffine(false), x), 1.0, rng));
  pairs.weights(5) = 0.5;
  const CrossValidationResult closed = leaveOneOutModel(pairs, ModelKind::Affine, {});
  ASSERT_EQ(closed.folds.size(), static_cast<std::size_t>(n));
  for (const Eigen::Index i : {Eigen::Index{0}, Eigen::Index{5}, Eigen::Index{7777}, n - 1}) {
    LandmarkPairs others;
    others.source.resize(3, n - 1);
    others.target.resize(3, n - 1);
    others.weights.resize(n - 1);
    for (Eigen::Index j = 0, k = 0; j < n; ++j) {
      if (j == i) continue;
      others.source.col(k) = pairs.source.col(j);
      others.target.col(k) = pairs.target.col(j);
      others.weights(k) = pairs.weights(j);
      others.names.push_back(pairs.names[static_cast<std::size_t>(j)]);
      ++k;
    }
    const Eigen::Vector3d refit = fitAffine(others, ReflectionMode::Forbid).apply(Eigen::Vector3d(x.col(i)));
    EXPECT_LT((closed.folds[static_cast<std::size_t>(i)].predicted - refit).norm(), 1e-9) << "fold " << i;
  }
}

TEST(ThinPlateSpline, MoreLandmarksThanASplineCanHoldAreRefusedAndAutoGoesOnWithoutIt) {
  // 2,001 landmarks: a spline through each is a dense 2005^2 system solved in O(n^3);
  // beyond 2,000 it is refused with the count and what to use, and auto leaves it out.
  std::mt19937_64 rng(13);
  const Eigen::Matrix3Xd x = boxPoints(2001, 13);
  const LandmarkPairs pairs = pairsOf(x, withNoise(applyAffine(knownAffine(false), x), 1.0, rng));
  EXPECT_THROW_WITH(fitThinPlateSplineChoosingLambda(pairs, ReflectionMode::Forbid), InvalidArgumentError,
                    "every one of its 2001 landmarks");
  const ModelSelection selection = selectModel(pairs, fitSimilarity(pairs), {});
  for (const ModelCandidate& c : selection.candidates) {
    if (c.kind != ModelKind::Tps) continue;
    EXPECT_FALSE(c.available);
    EXPECT_NE(c.reason.find("above 2000 landmarks use the affine or similarity model"), std::string::npos) << c.reason;
  }
  EXPECT_EQ(selection.candidates[selection.chosen].kind, ModelKind::Affine);
}

TEST(LeaveOneOut, TheClosedFormsEqualNaiveRefits) {
  std::mt19937_64 rng(9);
  const Eigen::Matrix3Xd x = boxPoints(10, 10);
  LandmarkPairs pairs = pairsOf(x, withNoise(bent(x), 0.7, rng));
  pairs.weights(3) = 0.5;  // a less trusted landmark
  pairs.weights(6) = 2.0;
  struct Case {
    ModelKind kind;
    double lambda;
  };
  for (const Case c : {Case{ModelKind::Affine, 0.0}, Case{ModelKind::Tps, 0.0}, Case{ModelKind::Tps, 40.0}}) {
    const CrossValidationResult closed = leaveOneOutModel(pairs, c.kind, {}, nullptr, c.lambda);
    const CrossValidationResult naive = leaveOneOutModelNaive(pairs, c.kind, {}, c.lambda);
    ASSERT_EQ(closed.folds.size(), naive.folds.size());
    for (std::size_t i = 0; i < closed.folds.size(); ++i) {
      ASSERT_FALSE(closed.folds[i].degenerate);
      EXPECT_LT((closed.folds[i].predicted - naive.folds[i].predicted).norm(), 1e-7)
          << modelKindName(c.kind) << " " << c.lambda << " fold " << i;
      EXPECT_NEAR(closed.folds[i].tre_factor2, naive.folds[i].tre_factor2, 1e-6 * naive.folds[i].tre_factor2);
    }
    EXPECT_NEAR(closed.summary.distance.median, naive.summary.distance.median, 1e-7);
  }
}

// The error model against a brute-force twin: refit under many draws of target noise and
// measure the mean squared error of the mapped point. 4000 draws give its mean square to
// about 2 %; the bound is 10 %.
TEST(Models, ThePredictedTreMatchesTheScatterOfRefitsUnderNoise) {
  const Eigen::Matrix3Xd x = boxPoints(10, 11);
  const Eigen::Matrix3Xd y = bent(x);
  const Eigen::Vector3d point(610.0, 400.0, 420.0);
  const double sigma = 1.0;
  for (const double lambda : {-1.0, 0.0, 50.0}) {  // -1: affine
    const auto fit = [&](const Eigen::Matrix3Xd& target) {
      return lambda < 0.0 ? fitAffine(pairsOf(x, target), ReflectionMode::Forbid)
                          : fitThinPlateSpline(pairsOf(x, target), lambda, ReflectionMode::Forbid);
    };
    const PointModel clean = fit(y);
    std::mt19937_64 rng(12);
    double sum2 = 0.0;
    const int draws = 4000;
    for (int d = 0; d < draws; ++d) sum2 += (fit(withNoise(y, sigma, rng)).apply(point) - clean.apply(point)).squaredNorm();
    const double fle2 = 3.0 * sigma * sigma;  // RMS 3D error per landmark, squared
    EXPECT_NEAR(sum2 / draws / fle2, clean.treFactor2(point), 0.1 * clean.treFactor2(point)) << lambda;
  }
}

TEST(Models, AFitJsonRoundTripsEveryModel) {
  std::mt19937_64 rng(13);
  const Eigen::Matrix3Xd x = boxPoints(10, 14);
  const LandmarkPairs pairs = pairsOf(x, withNoise(bent(x), 0.5, rng));
  const FitResult similarity = fitSimilarity(pairs, FitOptions{});
  const Eigen::Matrix3Xd elsewhere = boxPoints(15, 15);
  for (const ModelKind kind : {ModelKind::Affine, ModelKind::Tps}) {
    ModelSelectionOptions options;
    options.model = kind;
    const ModelSelection selection = selectModel(pairs, similarity, options);
    nlohmann::json json = nlohmann::json::object();
    addModelSelection(json, selection);
    const PointModel again = pointModelFromFitJson(nlohmann::json::parse(json.dump()), similarity.transform, "fit.json");
    const PointModel& original = selection.choice().model;
    EXPECT_EQ(again.kind, kind);
    EXPECT_LT((again.apply(elsewhere) - original.apply(elsewhere)).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_NEAR(again.treFactor2(elsewhere.col(0)), original.treFactor2(elsewhere.col(0)), 1e-9);
    EXPECT_EQ(json.at("model"), std::string(modelKindName(kind)));
    EXPECT_TRUE(json.at("models")[0].at("chosen").get<bool>());
  }
  nlohmann::json broken = {{"model", "tps"}, {"tps", {{"lambda", 1.0}}}};
  EXPECT_THROW_WITH(pointModelFromFitJson(broken, similarity.transform, "broken.json"), ParseError,
                    "broken.json: the fit's 'tps' has no 'affine' array");
  EXPECT_THROW_WITH(pointModelFromFitJson({{"model", "spline"}}, similarity.transform, "b.json"), ParseError,
                    "unknown model 'spline'");
}

/// The mean distance of @p model's mapped points from the truth's.
double meanError(const PointModel& model, const Eigen::Matrix3Xd& points, const Eigen::Matrix3Xd& truth) {
  return (model.apply(points) - truth).colwise().norm().mean();
}

// A similarity truth: 10 landmarks with 1 mm noise, over 100 draws. auto must cost the
// attachments less than 5 % on average against the similarity fit itself (seen: it keeps
// the similarity in all 100; with seeds 1-5 as well).
TEST(Auto, ASimilarityTruthLosesLessThanFivePercentOnAverage) {
  const Eigen::Matrix3Xd x = boxPoints(10, 16);
  const Eigen::Matrix3Xd attachments = boxPoints(40, 17);
  SimilarityTransform truth;
  truth.scale = 0.93;
  truth.rotation = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1.0, 0.3, -0.2).normalized()).toRotationMatrix();
  truth.translation = Eigen::Vector3d(-30.0, 10.0, 25.0);
  std::mt19937_64 rng(18);
  double ratio_sum = 0.0;
  int similarity_kept = 0;
  const int draws = 100;
  for (int d = 0; d < draws; ++d) {
    const LandmarkPairs pairs = pairsOf(x, withNoise(truth.apply(x), 1.0, rng));
    const FitResult similarity = fitSimilarity(pairs, FitOptions{});
    const ModelSelection selection = selectModel(pairs, similarity, {});
    similarity_kept += selection.choice().kind == ModelKind::Similarity;
    ratio_sum += meanError(selection.choice().model, attachments, truth.apply(attachments)) /
                 meanError(PointModel::fromSimilarity(similarity), attachments, truth.apply(attachments));
  }
  RecordProperty("similarity kept", similarity_kept);
  EXPECT_LT(ratio_sum / draws, 1.05);
  EXPECT_GE(similarity_kept, 95);
}

// A non-homogeneous truth (anisotropic scale, shear and a bend), 12 landmarks with
// 0.5 mm noise: auto must not keep the similarity, and its attachments' median error must
// be at most half the similarity's.
TEST(Auto, ANonHomogeneousTruthIsNotLeftToTheSimilarity) {
  const Eigen::Matrix3Xd x = boxPoints(12, 19);
  const Eigen::Matrix3Xd attachments = boxPoints(40, 20);
  std::mt19937_64 rng(21);
  for (int d = 0; d < 10; ++d) {
    const LandmarkPairs pairs = pairsOf(x, withNoise(bent(x), 0.5, rng));
    const FitResult similarity = fitSimilarity(pairs, FitOptions{});
    const ModelSelection selection = selectModel(pairs, similarity, {});
    EXPECT_NE(selection.choice().kind, ModelKind::Similarity) << selection.rule;
    const auto median = [&](const PointModel& m) {
      std::vector<double> e;
      for (Eigen::Index i = 0; i < attachments.cols(); ++i) {
        e.push_back((m.apply(Eigen::Vector3d(attachments.col(i))) - bent(attachments.col(i))).norm());
      }
      std::nth_element(e.begin(), e.begin() + 20, e.end());
      return e[20];
    };
    EXPECT_LT(median(selection.choice().model), 0.5 * median(PointModel::fromSimilarity(similarity))) << selection.rule;
  }
}

TEST(Auto, WorksOnAMirrorPairWithReflectionAllowed) {
  std::mt19937_64 rng(22);
  const Eigen::Matrix3Xd x = boxPoints(10, 23);
  const LandmarkPairs pairs = pairsOf(x, withNoise(applyAffine(knownAffine(true), x), 0.5, rng));
  FitOptions allow;
  allow.reflection = ReflectionMode::Allow;
  const ModelSelection selection = selectModel(pairs, fitSimilarity(pairs, allow), {});
  EXPECT_TRUE(selection.choice().model.mirrored());
  EXPECT_NE(selection.choice().kind, ModelKind::Similarity);  // an anisotropic truth
  // With reflection forbidden the mirroring models are not available, and say why.
  const ModelSelection forbid = selectModel(pairs, fitSimilarity(pairs, FitOptions{}), {});
  EXPECT_FALSE(forbid.candidates[1].available);
  EXPECT_NE(forbid.candidates[1].reason.find("the affine map mirrors"), std::string::npos);
}

}  // namespace
}  // namespace osteoscale
