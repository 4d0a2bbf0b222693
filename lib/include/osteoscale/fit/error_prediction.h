#pragma once
/// @file error_prediction.h
/// Predicted target registration error (TRE) at a point that was never measured, after
/// Fitzpatrick, West & Maurer (1998), IEEE TMI 17(5):694-702, for N fiducials with
/// isotropic fiducial localisation error (FLE):
///
///     <TRE^2(r)> = <FLE^2>/N * (1 + (1/3) sum_k d_k^2 / f_k^2)          (FWM eq. 46)
///     <FRE^2>    = (1 - 2/N) <FLE^2>                                      (FWM eq. 10, rigid)
///
/// d_k is the distance of r from principal axis k of the fiducial configuration and
/// f_k the RMS distance of the fiducials from that axis.

#include "osteoscale/fit/fit.h"

#include <Eigen/Core>

#include <vector>

namespace osteoscale {

/// The TRE of FiducialConfiguration::predictTre straight from the source moments, without
/// their eigen-decomposition: with M = tr(S) I - S, whose eigenvalues are the f_k^2,
///     sum_k d_k^2 / f_k^2 = tr(M^-1) |p|^2 - p^T M^-1 p,   p = point - centroid,
/// because d_k^2 = |p|^2 - p_k^2 in principal coordinates. Infinite where M is singular
/// (collinear fiducials). What leave-one-out evaluates once per fold.
double predictTre(const CentredMoments& moments, const Eigen::Vector3d& point, double fle);

/// predictTre(moments, point, estimateFle(fre, moments.count, mode)) in one step, with one
/// square root: TRE^2 = FRE^2 / ((1 - p/3N) N) (1 + sum/3). NaN where estimateFle is.
double predictTreFromFre(const CentredMoments& moments, const Eigen::Vector3d& point, double fre, FitMode mode);

/// sum_k d_k^2 / f_k^2 of FWM eq. 46 at @p point, by the closed form of predictTre().
double axisRatioSum(const CentredMoments& moments, const Eigen::Vector3d& point);

/// 1 / ((1 - p/3N) N): TRE^2 = FRE^2 x this x (1 + axisRatioSum / 3). NaN without
/// residual degrees of freedom. Leave-one-out computes it once, for all its folds.
double treFactorPerFre2(Eigen::Index n, FitMode mode);

/// RMS FLE estimated from a fit's RMS residual (FRE). The rigid expectation
/// FRE^2 = (1 - 2/N) FLE^2 counts 6 fitted parameters against 3N coordinates; a
/// similarity fit has 7, so FRE^2 = (1 - p/(3N)) FLE^2 with p = 6 or 7.
/// Returns NaN when the fit has no residual degrees of freedom.
double estimateFle(double fre, Eigen::Index n, FitMode mode);

/// (TRE / FLE)^2 at @p point: (1/N)(1 + sum_k d_k^2 / f_k^2 / 3), FWM eq. 46.
double treFactor2(const CentredMoments& moments, const Eigen::Vector3d& point);

/// The expected squared discrepancy of a point predicted through a fit, over FLE^2:
/// 1 + treFactor2. The point's own discrepancy (a picking error, or how the two bones'
/// shapes differ there) adds to the transform's error at it (docs/math.md, "Predicted
/// error").
inline double predictionFactor2(double tre_factor2) { return 1.0 + tre_factor2; }

/// The "FLE" that leave-one-out measures, mm: how far a point predicted through the fit
/// lies from its partner, per unit of sqrt(predictionFactor2). From folds' distances d_j
/// and their treFactor2 q_j: median_j(d_j^2 / (1 + q_j^2)) / m3, where m3 = 0.7887 is the
/// median of a chi-square of 3 degrees of freedom over its mean, so that for Gaussian
/// discrepancies the estimate is unbiased in its square and robust to one mis-picked
/// landmark. Non-finite entries are skipped; NaN when none is left.
double crossValidatedFle(const std::vector<double>& distances, const std::vector<double>& tre_factor2s);

/// crossValidatedFle() of every entry's distances but its own, for each entry, in O(n):
/// the median over all but one estimate is one of the order statistics next to the whole
/// set's middle. Equal to the bit to crossValidatedFle() with entry j set to NaN; an entry
/// whose own estimate is not finite gets the FLE of all.
std::vector<double> crossValidatedFleWithoutEach(const std::vector<double>& distances,
                                                 const std::vector<double>& tre_factor2s);

/// How many times its predicted error a leave-one-out distance must be for the fold to be
/// flagged, among @p folds folds: the 95th percentile of max_j d_j / e_j over sets of
/// Gaussian discrepancies with no misplaced landmark, the FLE of e_j measured from the
/// other folds, so that such a set shows a flag in 5 % of cases at every n (docs/math.md,
/// "Flagged landmarks"; scripts/loo-flag-thresholds.py measured it). NaN below 4 folds.
double looFlagRatio(std::size_t folds);

}  // namespace osteoscale
