// The affine map and the thin-plate spline as linear smoothers (docs/models.md).

#include "linear_smoothers.h"

#include "osteoscale/core/error.h"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <cmath>
#include <limits>

namespace osteoscale::models_detail {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// [(x - c)/r; 1] per column: the polynomial basis in the solving frame.
Eigen::MatrixXd polynomialBasis(const DrivingSet& set) {
  const auto n = set.source.cols();
  Eigen::MatrixXd basis(4, n);
  basis.topRows(3) = (set.source.colwise() - set.centre) / set.radius;
  basis.row(3).setOnes();
  return basis;
}

/// T with [(p - c)/r; 1] = T [p; 1]: the transpose carries influences from the solving
/// frame's polynomial basis to mm.
Eigen::Matrix4d toSolvingFrame(const DrivingSet& set) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.topLeftCorner<3, 3>() /= set.radius;
  t.topRightCorner<3, 1>() = -set.centre / set.radius;
  return t;
}

/// [L | t] from the polynomial rows of an influence in mm (4 x n) and the targets.
Eigen::Matrix<double, 3, 4> affinePart(const Eigen::MatrixXd& polynomial_influence, const Eigen::Matrix3Xd& target) {
  const Eigen::MatrixXd coefficients = polynomial_influence * target.transpose();  // 4 x 3: [L^T; t^T]
  Eigen::Matrix<double, 3, 4> affine;
  affine.leftCols<3>() = coefficients.topRows(3).transpose();
  affine.col(3) = coefficients.row(3).transpose();
  return affine;
}

}  // namespace

DrivingSet drivingSet(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& noise) {
  DrivingSet set;
  set.source = source;
  set.target = target;
  set.noise = noise;
  const auto n = source.cols();
  if (n == 0) return set;
  const Eigen::VectorXd w2 = noise.cwiseInverse();
  set.centre = (source * w2) / w2.sum();
  const double spread = ((source.colwise() - set.centre).colwise().squaredNorm().transpose().cwiseProduct(w2)).sum() / w2.sum();
  set.radius = spread > 0.0 ? std::sqrt(spread) : 1.0;
  return set;
}

DrivingSet drivingSet(const LandmarkPairs& pairs) {
  std::vector<Eigen::Index> used;
  for (Eigen::Index j = 0; j < pairs.source.cols(); ++j) {
    if (pairs.weights(j) > 0.0) used.push_back(j);
  }
  const auto n = static_cast<Eigen::Index>(used.size());
  Eigen::Matrix3Xd source(3, n), target(3, n);
  Eigen::VectorXd noise(n);
  std::vector<std::string> names;
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index j = used[static_cast<std::size_t>(k)];
    source.col(k) = pairs.source.col(j);
    target.col(k) = pairs.target.col(j);
    noise(k) = 1.0 / (pairs.weights(j) * pairs.weights(j));
    names.push_back(pairs.names[static_cast<std::size_t>(j)]);
  }
  if (n > 0) noise /= noise.mean();
  DrivingSet set = drivingSet(source, target, noise);
  set.names = std::move(names);
  return set;
}

void requireAffineSpan(const DrivingSet& set, Eigen::Index minimum, const char* model) {
  const Eigen::Index n = set.source.cols();
  if (n < minimum) {
    throw TooFewLandmarksError(
        fmt::format("the {} model needs at least {} landmarks with weight > 0, but there are {}", model, minimum, n));
  }
  if (!set.source.allFinite() || !set.target.allFinite()) {
    throw InvalidArgumentError(fmt::format("the {} model was given non-finite coordinates", model));
  }
  const Eigen::Matrix3Xd centred = (set.source.colwise() - set.centre) / set.radius;
  const Eigen::Matrix3d scatter = centred * centred.transpose() / static_cast<double>(n);
  const Eigen::Vector3d spread = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvalues();
  // The thinnest extent against the widest, as a ratio of variances: under 1e-6 (a
  // thousandth in length) the affine part along it is fixed by noise, not by the bone.
  if (!(spread(0) > 1e-6 * spread(2))) {
    throw RankDeficientError(fmt::format(
        "the {} model's 12 affine parameters are not determined: the {} landmarks are coplanar or collinear (their "
        "thinnest extent is {:.2g} of their widest); use the similarity model, or add a landmark off their plane",
        model, n, std::sqrt(std::max(spread(0), 0.0) / spread(2))));
  }
}

namespace {

/// The affine least-squares coefficients per unit target, 4 x n, in the solving frame.
Eigen::MatrixXd affineCoefficients(const DrivingSet& set, const Eigen::MatrixXd& basis) {
  const Eigen::VectorXd w2 = set.noise.cwiseInverse();
  const Eigen::Matrix4d normal = basis * w2.asDiagonal() * basis.transpose();
  return normal.inverse() * basis * w2.asDiagonal();
}

}  // namespace

Smoother affineMapOnly(const DrivingSet& set) {
  Smoother s;
  s.influence = toSolvingFrame(set).transpose() * affineCoefficients(set, polynomialBasis(set));
  return s;
}

std::vector<LeaveOneOutPrediction> affineLeaveOneOut(const DrivingSet& set) {
  // With H = B^T G, G = (B W B^T)^-1 B W: y^(-i)(x_i) = (yhat_i - H_ii y_i) / (1 - H_ii),
  // and sum_j g_ij^2 noise_j = (b_i^T M b_i - H_ii^2 noise_i) / (1 - H_ii)^2 with
  // M = G diag(noise) G^T (docs/models.md): no row of H is formed.
  const Eigen::MatrixXd basis = polynomialBasis(set);  // 4 x n
  const Eigen::MatrixXd g = affineCoefficients(set, basis);
  const Eigen::Matrix<double, 4, 3> coefficients = g * set.target.transpose();
  const Eigen::Matrix4d spread = g * set.noise.asDiagonal() * g.transpose();
  std::vector<LeaveOneOutPrediction> folds(static_cast<std::size_t>(set.source.cols()));
  for (Eigen::Index i = 0; i < set.source.cols(); ++i) {
    LeaveOneOutPrediction& fold = folds[static_cast<std::size_t>(i)];
    const Eigen::Vector4d b = basis.col(i);
    const double leverage = b.dot(g.col(i));
    const double free = 1.0 - leverage;
    if (!(free > 1e-10)) continue;  // the point alone fixes a direction of the map: no prediction without it
    fold.determined = true;
    fold.predicted = (coefficients.transpose() * b - leverage * set.target.col(i)) / free;
    fold.tre_factor2 = (b.dot(spread * b) - leverage * leverage * set.noise(i)) / (free * free);
  }
  return folds;
}

std::vector<LeaveOneOutPrediction> leaveOneOutOf(const DrivingSet& set, const Smoother& smoother) {
  std::vector<LeaveOneOutPrediction> folds(static_cast<std::size_t>(set.source.cols()));
  for (Eigen::Index i = 0; i < set.source.cols(); ++i) {
    const Eigen::VectorXd g = smoother.loo_weights.row(i).transpose();
    if (!g.allFinite()) continue;
    LeaveOneOutPrediction& fold = folds[static_cast<std::size_t>(i)];
    fold.determined = true;
    fold.predicted = set.target * g;
    fold.tre_factor2 = g.cwiseAbs2().dot(set.noise);
  }
  return folds;
}

Smoother splineSmoother(const DrivingSet& set, double lambda) {
  const auto n = set.source.cols();
  if (n > kMaxSplineCentres) {
    throw InvalidArgumentError(fmt::format(
        "the thin-plate spline passes through every one of its {} landmarks: its {} x {} system takes {:.1f} GB and "
        "a solve of order n^3; above {} landmarks use the affine or similarity model, or thin the landmarks",
        n, n + 4, n + 4, 8.0 * static_cast<double>((n + 4) * (n + 4)) * 3.0 / 1e9, kMaxSplineCentres));
  }
  Eigen::MatrixXd system = Eigen::MatrixXd::Zero(n + 4, n + 4);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < i; ++j) {
      system(i, j) = system(j, i) = (set.source.col(i) - set.source.col(j)).norm();  // U(r) = r
    }
    // U(r) = r is conditionally negative definite in 3D (-r/8pi is the biharmonic's
    // fundamental solution), so the bending energy is -c^T K c and the smoothing enters
    // as K - lambda W^-1 (docs/models.md).
    system(i, i) = -lambda * set.noise(i);
  }
  const Eigen::MatrixXd basis = polynomialBasis(set);
  system.topRightCorner(n, 4) = basis.transpose();
  system.bottomLeftCorner(4, n) = basis;
  Eigen::MatrixXd unit = Eigen::MatrixXd::Zero(n + 4, n);
  unit.topRows(n).setIdentity();
  // Partial pivoting: the kernel block and the polynomial border differ in scale by
  // lambda, which is no singularity; a singular system shows as non-finite entries.
  const Eigen::MatrixXd z = system.partialPivLu().solve(unit);  // (n + 4) x n
  if (!z.allFinite()) {
    throw RankDeficientError(fmt::format("the thin-plate spline system of the {} landmarks is singular", n));
  }
  Smoother s;
  s.influence.resize(n + 4, n);
  s.influence.topRows(n) = z.topRows(n);
  s.influence.bottomRows(4) = toSolvingFrame(set).transpose() * z.bottomRows(4);
  s.loo_weights = Eigen::MatrixXd::Zero(n, n);
  const double scale = z.topRows(n).diagonal().cwiseAbs().maxCoeff();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double zii = z(i, i);
    if (!(std::abs(zii) > 1e-12 * scale)) {
      s.loo_weights.row(i).setConstant(kNaN);
      continue;
    }
    s.loo_weights.row(i) = -z.row(i).head(n) / zii;  // y^(-i)(x_i) = -sum_{j != i} Z_ij y_j / Z_ii
    s.loo_weights(i, i) = 0.0;
  }
  return s;
}

PointModel affineModel(const DrivingSet& set, const Smoother& smoother) {
  PointModel model;
  model.kind = ModelKind::Affine;
  model.affine = affinePart(smoother.influence, set.target);
  model.centres = set.source;  // the driving points, for the error model
  model.influence = smoother.influence;
  model.noise = set.noise;
  return model;
}

PointModel splineModel(const DrivingSet& set, const Smoother& smoother, double lambda, ModelKind kind) {
  const auto n = set.source.cols();
  PointModel model;
  model.kind = kind;
  model.centres = set.source;
  model.coefficients = set.target * smoother.influence.topRows(n).transpose();  // 3 x n: (Z_top Y^T)^T
  model.affine = affinePart(smoother.influence.bottomRows(4), set.target);
  model.lambda = lambda;
  model.noise = set.noise;
  if (kind == ModelKind::Tps) model.influence = smoother.influence;
  return model;
}

double pressOf(const DrivingSet& set, const Smoother& smoother) {
  const Eigen::Matrix3Xd predicted = set.target * smoother.loo_weights.transpose();
  double sum = 0.0;
  for (Eigen::Index i = 0; i < set.source.cols(); ++i) {
    const double d2 = (predicted.col(i) - set.target.col(i)).squaredNorm();
    sum += std::isfinite(d2) ? d2 : std::numeric_limits<double>::infinity();
  }
  return sum;
}

PointModel splineChoosingLambda(const DrivingSet& set, ModelKind kind) {
  double best_press = std::numeric_limits<double>::infinity(), best_lambda = 0.0;
  Smoother best;
  for (const double lambda : lambdaGrid(set.source)) {
    Smoother s = splineSmoother(set, lambda);
    const double press = pressOf(set, s);
    // The grid rises, so <= keeps the smoothest of equal PRESS.
    if (press <= best_press * (1.0 + 1e-12)) {
      best_press = press;
      best_lambda = lambda;
      best = std::move(s);
    }
  }
  if (best.influence.size() == 0) best = splineSmoother(set, best_lambda);
  return splineModel(set, best, best_lambda, kind);
}

void checkHandedness(const PointModel& model, ReflectionMode reflection) {
  const double det = model.determinant();
  const std::string_view name = modelKindName(model.kind);
  if (det < 0.0 && reflection == ReflectionMode::Forbid) {
    throw InvalidArgumentError(fmt::format(
        "the {} map mirrors (det of its linear part {:.4g}): the bones are mirror images; pass --reflection allow "
        "(reflection = \"allow\"), or use the similarity model",
        name, det));
  }
  if (det > 0.0 && reflection == ReflectionMode::Force) {
    throw InvalidArgumentError(fmt::format(
        "the {} map does not mirror (det of its linear part {:.4g}), but the reflection is forced; pass --reflection "
        "allow",
        name, det));
  }
}

}  // namespace osteoscale::models_detail

namespace osteoscale {

std::vector<double> lambdaGrid(const Eigen::Matrix3Xd& centres) {
  const auto n = centres.cols();
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < i; ++j) sum += (centres.col(i) - centres.col(j)).norm();
  }
  const double mean = n > 1 ? sum / (0.5 * static_cast<double>(n * (n - 1))) : 1.0;
  std::vector<double> grid{0.0};
  for (int k = -16; k <= 12; ++k) grid.push_back(mean * std::pow(10.0, k / 4.0));
  return grid;
}

PointModel fitAffine(const LandmarkPairs& pairs, ReflectionMode reflection) {
  const models_detail::DrivingSet set = models_detail::drivingSet(pairs);
  models_detail::requireAffineSpan(set, 4, "affine");
  PointModel model = models_detail::affineModel(set, models_detail::affineMapOnly(set));
  models_detail::checkHandedness(model, reflection);
  return model;
}

PointModel fitThinPlateSpline(const LandmarkPairs& pairs, double lambda, ReflectionMode reflection) {
  if (!(lambda >= 0.0) || !std::isfinite(lambda)) {
    throw InvalidArgumentError(fmt::format("the thin-plate spline's lambda {} must be finite and not negative", lambda));
  }
  const models_detail::DrivingSet set = models_detail::drivingSet(pairs);
  models_detail::requireAffineSpan(set, 5, "tps");
  PointModel model = models_detail::splineModel(set, models_detail::splineSmoother(set, lambda), lambda, ModelKind::Tps);
  models_detail::checkHandedness(model, reflection);
  return model;
}

PointModel fitThinPlateSplineChoosingLambda(const LandmarkPairs& pairs, ReflectionMode reflection) {
  const models_detail::DrivingSet set = models_detail::drivingSet(pairs);
  models_detail::requireAffineSpan(set, 5, "tps");
  PointModel model = models_detail::splineChoosingLambda(set, ModelKind::Tps);
  models_detail::checkHandedness(model, reflection);
  return model;
}

}  // namespace osteoscale
