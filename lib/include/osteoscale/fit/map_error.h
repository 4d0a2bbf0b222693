#pragma once
/// @file map_error.h
/// The error of a bone's map at a point it was never given (an atlas attachment, a mesh
/// vertex, a joint centre): what the two surfaces say of the map there (docs/math.md,
/// "The error of the map at a mapped point").
///
/// Under the map, each specimen surface sample x_i lands at a signed distance delta_i from
/// the subject's surface, along its normal n_i there. A map that is off by u(x) at x moves
/// x_i off the surface by n_i . u(x_i). A smooth correction field u(x) = F [x - o; 1],
/// fitted to the delta_i (robustly, so that a local bump does not pull it), gives the map's
/// error at x in all three directions, the tangential ones the distances cannot see
/// included. What the field leaves, the local disagreement of the surfaces, adds along the
/// normal, averaged over the surface around x. The field's own uncertainty is the spread
/// of its refits with one surface patch left out at a time (a jackknife over patches,
/// since neighbouring samples are correlated).

#include <Eigen/Core>

#include <vector>

namespace osteoscale {

/// The error of the map at one point, mm.
struct MapError {
  double value = 0.0;           ///< RMS, mm; NaN when nothing is known
  bool extrapolated = false;    ///< the point lies farther from the specimen's surface than the model looks
  double surface_distance = 0.0;  ///< from the point to the nearest surface sample, mm
};

struct SurfaceErrorModel {
  /// u(x) = field [x - origin; 1], mm, in the subject's frame: the correction the subject's
  /// surface asks of the map at specimen point x.
  Eigen::Matrix<double, 3, 4> field = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  /// The field refitted without each surface patch in turn.
  std::vector<Eigen::Matrix<double, 3, 4>> jackknife;
  Eigen::Matrix3Xd samples;  ///< specimen surface points, mm, in its frame
  /// Per sample: the squared normal disagreement the field leaves, mm^2 (tangential_only:
  /// the whole squared error there); NaN for a sample left out (no partner on the subject:
  /// a cut shaft, a hole).
  Eigen::VectorXd local2;
  /// The width of the surface neighbourhood the local disagreement is averaged over, mm.
  double kernel = 5.0;
  /// A map driven by surface correspondences (tps-surface) has pulled the surfaces together
  /// along their normals: its error is then all in local2 (its own normal disagreement and
  /// its sliding along the surface, per sample), the field is zero, and only the jackknife
  /// spread of the field of the map it started from is added.
  bool tangential_only = false;

  bool empty() const { return samples.cols() == 0; }
  /// The error of the map at specimen point @p x. Beyond 2 kernels from the surface the
  /// local term grows with the square of the distance and the point is marked extrapolated:
  /// never smaller than at the surface.
  MapError errorAt(const Eigen::Vector3d& x) const;
};

}  // namespace osteoscale
