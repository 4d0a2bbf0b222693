#pragma once
/// @file simulation.h
/// The paper's Application 1 (Challis 1995, Fig. 2): how the accuracy of a rigid body's
/// attitude depends on the number of markers, by Monte Carlo simulation.
///
/// A cube of side 500 mm carries 36 markers (cubeMarkers()). Each trial draws a random
/// attitude whose helical angles lie in (-180, 180) degrees, maps the markers, adds
/// isotropic Gaussian noise of standard deviation sigma to every coordinate in both
/// frames, and fits a rigid transform with reflection forbidden to the first k markers,
/// for every k from 3 to 36.

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <vector>

namespace osteoscale {

/// The 36 marker positions on a cube of side @p side centred at the origin, 6 per face:
/// on each face a 2 x 3 grid at (+-side/4) along the face's first axis and (-side/3, 0,
/// +side/3) along its second. Markers are ordered so that consecutive ones fall on
/// different faces (marker i is on face i mod 6: +x, -x, +y, -y, +z, -z), so the first k
/// markers spread over the cube for every k.
Eigen::Matrix3Xd cubeMarkers(double side = 500.0);

struct AttitudeSimulationOptions {
  int min_markers = 3;
  int max_markers = 36;
  int trials = 100;
  double noise = 1.5;        ///< mm, standard deviation per coordinate (the paper's 0.0015 m)
  double cube_side = 500.0;  ///< mm
  std::uint64_t seed = 1995;
  int threads = 0;           ///< 0: all cores
  /// Called with the number of trials done so far, from one thread at a time.
  std::function<void(int done, int total)> progress;
};

/// The results for one number of markers.
struct AttitudeAccuracy {
  int markers = 0;
  /// Eq. (33): the mean over trials and over the three helical angles of |(CA - EA)/CA|.
  double ardiff = 0.0;
  /// The RMS over trials of the angle of R_estimated R_criterion^T, degrees: the
  /// attitude error itself, free of ARDIFF's blow-up for angles near zero.
  double rms_angle_error_deg = 0.0;
  int reflection_corrections = 0;  ///< trials in which the eq. 24 correction was needed
  int trials = 0;
};

/// Runs the simulation. Each trial draws from its own generator, seeded by (seed, trial),
/// so the results do not depend on the number of threads. The same noise realisation is
/// used for every marker count within a trial (common random numbers), so the counts
/// differ by their markers alone.
std::vector<AttitudeAccuracy> simulateAttitude(const AttitudeSimulationOptions& options);

}  // namespace osteoscale
