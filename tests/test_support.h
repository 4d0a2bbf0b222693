#pragma once
// Shared helpers for the numeric tests: seeded random rotations and point clouds, and
// an assertion on exception type and message (as fmt's EXPECT_THROW_MSG).

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "osteoscale/core/statistics.h"

#include <random>
#include <string>

namespace osteoscale::testing {

/// Three draws of @p distribution as a vector, in one order whatever the compiler
/// (randomDraws(): a constructor's arguments are evaluated in an unspecified order).
template <class Distribution>
Eigen::Vector3d draw3(Distribution& distribution, std::mt19937_64& rng) {
  const auto d = randomDraws<3>(distribution, rng);
  return Eigen::Vector3d(d[0], d[1], d[2]);
}

/// A uniformly distributed proper rotation (normalised Gaussian quaternion).
inline Eigen::Matrix3d randomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  const auto d = randomDraws<4>(normal, rng);
  Eigen::Quaterniond q(d[0], d[1], d[2], d[3]);
  q.normalize();
  return q.toRotationMatrix();
}

/// N points uniformly in a cube of side @p extent centred at @p centre.
inline Eigen::Matrix3Xd randomPoints(std::mt19937_64& rng, Eigen::Index n, double extent,
                                     const Eigen::Vector3d& centre = Eigen::Vector3d::Zero()) {
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  Eigen::Matrix3Xd points(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    points.col(i) = centre + extent * draw3(uniform, rng);
  }
  return points;
}

}  // namespace osteoscale::testing

/// Expects @p statement to throw @p exception_type with a message containing @p fragment.
#define EXPECT_THROW_WITH(statement, exception_type, fragment)                                    \
  do {                                                                                            \
    try {                                                                                         \
      statement;                                                                                  \
      ADD_FAILURE() << "expected " #exception_type " from " #statement;                           \
    } catch (const exception_type& e) {                                                           \
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)                          \
          << "message: " << e.what() << "\nexpected to contain: " << (fragment);                 \
    } catch (const std::exception& e) {                                                           \
      ADD_FAILURE() << "expected " #exception_type ", got another exception: " << e.what();       \
    }                                                                                             \
  } while (false)
