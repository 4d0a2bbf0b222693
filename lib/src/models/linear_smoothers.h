#pragma once
// The affine least-squares map and the thin-plate spline as linear smoothers of the
// target points (private to models; docs/models.md). Both are solved in a frame centred
// on the driving points' weighted centroid c and scaled by their RMS radius r, so that
// the normal equations and the bordered spline system stay well conditioned at any
// offset; the results are converted back to mm.

#include "osteoscale/fit/fit.h"
#include "osteoscale/models/models.h"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace osteoscale::models_detail {

/// The driving points: the pairs with weight > 0, and the relative noise variance of
/// each, 1/w^2 over its mean.
struct DrivingSet {
  Eigen::Matrix3Xd source, target;
  Eigen::VectorXd noise;
  std::vector<std::string> names;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double radius = 1.0;
};

DrivingSet drivingSet(const LandmarkPairs& pairs);
DrivingSet drivingSet(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& noise);

/// Refuses coplanar or collinear driving points (the affine part is then not
/// determined), and too few of them.
void requireAffineSpan(const DrivingSet& set, Eigen::Index minimum, const char* model);

/// A solved smoother: y(p) = influence^T b(p) Y for the basis b(p) ([U(|p - c_k|)..;
/// p; 1] for the spline, [p; 1] for the affine map), and its leave-one-out algebra.
struct Smoother {
  Eigen::MatrixXd influence;  ///< rows: the basis in mm; columns: the driving points
  /// Per driving point i: its leave-one-out prediction y^(-i)(x_i) = sum_j g_ij y_j, with
  /// g_ii = 0 (docs/models.md); a row of NaN where the point cannot be left out (it alone
  /// fixes the map).
  Eigen::MatrixXd loo_weights;
};

/// The affine least-squares map of @p set: its influence, O(n).
Smoother affineMapOnly(const DrivingSet& set);

/// One driving point's leave-one-out prediction by a linear smoother, y^(-i)(x_i) =
/// sum_j g_ij y_j, with sum_j g_ij^2 noise_j; not determined where the point alone fixes
/// a direction of the map.
struct LeaveOneOutPrediction {
  bool determined = false;
  Eigen::Vector3d predicted = Eigen::Vector3d::Zero();
  double tre_factor2 = 0.0;
};

/// The affine map's leave-one-out predictions from its hat matrix's diagonal
/// (H = X^T (X W X^T)^-1 X W, e_i = r_i / (1 - H_ii)): O(n) in time and memory, so a fit
/// of 10^5 rows needs no n x n matrix.
std::vector<LeaveOneOutPrediction> affineLeaveOneOut(const DrivingSet& set);
/// A solved smoother's, from its weights.
std::vector<LeaveOneOutPrediction> leaveOneOutOf(const DrivingSet& set, const Smoother& smoother);

/// The most landmarks a thin-plate spline passes through: its dense (n + 4)^2 system,
/// solved in O(n^3), takes 0.1 GB and a few seconds at 2000.
constexpr Eigen::Index kMaxSplineCentres = 2000;
/// The thin-plate spline smoother for @p lambda: M = [K - lambda W^-1, P; P^T, 0],
/// Z = M^-1 [I; 0], and e_i = c_i / Z_ii.
Smoother splineSmoother(const DrivingSet& set, double lambda);

/// The model the smoother gives for the set's targets.
PointModel affineModel(const DrivingSet& set, const Smoother& smoother);
PointModel splineModel(const DrivingSet& set, const Smoother& smoother, double lambda, ModelKind kind);

/// sum_i |y_i - y^(-i)(x_i)|^2 of a smoother: what lambda is chosen by.
double pressOf(const DrivingSet& set, const Smoother& smoother);

/// The spline of @p set with lambda chosen on lambdaGrid() by pressOf(): the smoothest of
/// the lambdas with the smallest PRESS.
PointModel splineChoosingLambda(const DrivingSet& set, ModelKind kind);

/// Throws InvalidArgumentError when @p model's handedness is not what @p reflection allows.
void checkHandedness(const PointModel& model, ReflectionMode reflection);

}  // namespace osteoscale::models_detail
