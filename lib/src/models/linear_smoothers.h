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

/// The affine least-squares smoother of @p set (H = X^T (X W X^T)^-1 X W, e_i = r_i / (1 - H_ii)).
Smoother affineSmoother(const DrivingSet& set);
/// Its influence alone, without the leave-one-out algebra: O(n), where the smoother's
/// n x n weights would not fit a few thousand surface pairs (an affine ICP) in memory.
Smoother affineMapOnly(const DrivingSet& set);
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
