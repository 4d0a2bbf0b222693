#include "osteoscale/core/error.h"
#include "osteoscale/simulation/simulation.h"
#include "test_support.h"

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

namespace osteoscale {
namespace {

TEST(CubeMarkers, ThirtySixDistinctPointsOnTheCubeSpreadFromTheFirst) {
  const Eigen::Matrix3Xd m = cubeMarkers(500.0);
  ASSERT_EQ(m.cols(), 36);
  for (Eigen::Index i = 0; i < 36; ++i) {
    EXPECT_NEAR(m.col(i).cwiseAbs().maxCoeff(), 250.0, 1e-12) << i;  // on a face
    for (Eigen::Index j = 0; j < i; ++j) EXPECT_GT((m.col(i) - m.col(j)).norm(), 1.0) << i << " " << j;
  }
  // The first 4 are not coplanar, so every count from 4 can tell a rotation apart.
  const Eigen::Matrix3Xd first4 = m.leftCols(4).colwise() - m.leftCols(4).rowwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(first4 * first4.transpose());
  EXPECT_GT(solver.eigenvalues()(0), 1.0);
}

AttitudeSimulationOptions moderate() {
  AttitudeSimulationOptions options;
  options.trials = 200;
  options.seed = 42;
  return options;
}

TEST(AttitudeSimulation, ErrorFallsWithTheNumberOfMarkers) {
  const std::vector<AttitudeAccuracy> r = simulateAttitude(moderate());
  ASSERT_EQ(r.size(), 34u);
  const AttitudeAccuracy& three = r[0];
  const AttitudeAccuracy& four = r[1];
  const AttitudeAccuracy& all = r.back();
  EXPECT_EQ(three.markers, 3);
  EXPECT_EQ(all.markers, 36);
  EXPECT_LT(four.ardiff, three.ardiff);
  EXPECT_LT(all.ardiff, four.ardiff);
  EXPECT_LT(four.rms_angle_error_deg, three.rms_angle_error_deg);
  EXPECT_LT(all.rms_angle_error_deg, four.rms_angle_error_deg);
  // With 3 markers the set is always coplanar, so the unconstrained optimum is a
  // reflection about half the time and eq. 24 must correct it; with more, never here.
  EXPECT_GT(three.reflection_corrections, 0.3 * three.trials);
  EXPECT_LT(three.reflection_corrections, 0.7 * three.trials);
  EXPECT_EQ(all.reflection_corrections, 0);
  for (const AttitudeAccuracy& a : r) EXPECT_EQ(a.trials, 200);
}

TEST(AttitudeSimulation, DeterministicWhateverTheThreads) {
  AttitudeSimulationOptions options = moderate();
  options.trials = 40;
  options.threads = 1;
  const auto one = simulateAttitude(options);
  options.threads = 3;
  const auto three = simulateAttitude(options);
  for (std::size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].ardiff, three[i].ardiff);
    EXPECT_EQ(one[i].rms_angle_error_deg, three[i].rms_angle_error_deg);
    EXPECT_EQ(one[i].reflection_corrections, three[i].reflection_corrections);
  }
  options.seed = 43;
  EXPECT_NE(simulateAttitude(options)[0].ardiff, one[0].ardiff);
}

TEST(AttitudeSimulation, NoiseFreeAttitudesAreExact) {
  AttitudeSimulationOptions options = moderate();
  options.noise = 0.0;
  options.trials = 30;
  for (const AttitudeAccuracy& a : simulateAttitude(options)) {
    EXPECT_LT(a.ardiff, 1e-9) << a.markers;
    EXPECT_LT(a.rms_angle_error_deg, 1e-9) << a.markers;
  }
}

TEST(AttitudeSimulation, BadOptionsAreErrors) {
  AttitudeSimulationOptions options;
  options.min_markers = 2;
  EXPECT_THROW_WITH(simulateAttitude(options), InvalidArgumentError, "markers 2-36");
  options.min_markers = 3;
  options.max_markers = 40;
  EXPECT_THROW_WITH(simulateAttitude(options), InvalidArgumentError, "the cube carries 36");
  options.max_markers = 36;
  options.trials = 0;
  EXPECT_THROW_WITH(simulateAttitude(options), InvalidArgumentError, "trials must be at least 1");
}

}  // namespace
}  // namespace osteoscale
