#include "osteoscale/fit/helical.h"
#include "osteoscale/core/error.h"
#include "test_support.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace osteoscale {
namespace {

Eigen::Matrix3d rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

TEST(Helical, RoundTripOverTheWholeRange) {
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> angle(0.0, M_PI);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector3d axis = testing::draw3(normal, rng).normalized();
    const double theta = angle(rng);
    const Eigen::Vector3d theta_n = helicalVector(rotation(theta, axis));
    EXPECT_LT((theta_n - theta * axis).norm(), 1e-12) << "theta " << theta;
    EXPECT_LT((rotationFromHelical(theta_n) - rotation(theta, axis)).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST(Helical, NearZero) {
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
  for (double theta : {0.0, 1e-14, 1e-10, 1e-7, 1e-5, 1e-3}) {
    const Eigen::Vector3d theta_n = helicalVector(rotation(theta, axis));
    EXPECT_LT((theta_n - theta * axis).norm(), 1e-15 + 1e-12 * theta) << theta;
  }
}

TEST(Helical, NearOneEightyDegrees) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 0.4, -0.8).normalized();
  for (double gap : {0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.1}) {
    const double theta = M_PI - gap;
    const Eigen::Vector3d theta_n = helicalVector(rotation(theta, axis));
    // At exactly pi the sign of n is arbitrary: theta n and -theta n are the same rotation.
    const double error = gap == 0.0 ? std::min((theta_n - theta * axis).norm(), (theta_n + theta * axis).norm())
                                    : (theta_n - theta * axis).norm();
    EXPECT_LT(error, 1e-9) << "gap " << gap;
  }
}

TEST(HelicalOfQuaternion, AgreesWithTheMatrixFormOverTheWholeRange) {
  std::mt19937_64 rng(37);
  std::uniform_real_distribution<double> angle(0.0, M_PI);
  std::uniform_real_distribution<double> length(1e-3, 1e3);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 2000; ++trial) {
    const Eigen::Vector3d axis = testing::draw3(normal, rng).normalized();
    const double theta = angle(rng);
    const Eigen::Quaterniond unit(Eigen::AngleAxisd(theta, axis));
    // Neither the length nor the sign of q changes the rotation, or its helical vector.
    const double factor = (trial % 2 == 0 ? 1.0 : -1.0) * length(rng);
    const Eigen::Quaterniond q(factor * unit.w(), factor * unit.x(), factor * unit.y(), factor * unit.z());
    const Eigen::Vector3d theta_n = helicalVector(q);
    EXPECT_LT((theta_n - theta * axis).norm(), 1e-12) << "theta " << theta << ", factor " << factor;
    EXPECT_LT((theta_n - helicalVector(rotation(theta, axis))).norm(), 1e-12) << "theta " << theta;
  }
}

TEST(HelicalOfQuaternion, NearZeroAndNearOneEightyDegrees) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 0.4, -0.8).normalized();
  for (double theta : {0.0, 1e-300, 1e-14, 1e-7, 1e-3}) {
    const Eigen::Vector3d theta_n = helicalVector(Eigen::Quaterniond(Eigen::AngleAxisd(theta, axis)));
    EXPECT_LT((theta_n - theta * axis).norm(), 1e-300 + 1e-15 * theta) << theta;
  }
  for (double gap : {1e-12, 1e-9, 1e-6, 1e-3}) {
    const double theta = M_PI - gap;
    const Eigen::Vector3d theta_n = helicalVector(Eigen::Quaterniond(Eigen::AngleAxisd(theta, axis)));
    // No case split near pi: the vector part keeps the axis and its sign to rounding.
    EXPECT_LT((theta_n - theta * axis).norm(), 1e-14) << "gap " << gap;
  }
  // Just past pi the same rotation is reached the other way round, about -n.
  const Eigen::Vector3d past = helicalVector(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI + 1e-6, axis)));
  EXPECT_LT((past + (M_PI - 1e-6) * axis).norm(), 1e-14);
}

TEST(HelicalOfQuaternion, RejectsZeroAndNonFinite) {
  EXPECT_THROW_WITH(helicalVector(Eigen::Quaterniond(0, 0, 0, 0)), InvalidArgumentError, "(0, 0, 0, 0)");
  EXPECT_THROW_WITH(helicalVector(Eigen::Quaterniond(NAN, 0, 0, 0)), InvalidArgumentError, "quaternion");
}

TEST(Helical, RejectsAMirror) {
  Eigen::Matrix3d mirror = Eigen::Matrix3d::Identity();
  mirror(0, 0) = -1.0;
  EXPECT_THROW_WITH(helicalVector(mirror), InvalidArgumentError, "det R = -1");
}

}  // namespace
}  // namespace osteoscale
