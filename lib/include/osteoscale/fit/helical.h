#pragma once
/// @file helical.h
/// Helical (finite screw) angles of a rotation, after Woltring (1991), as used in the
/// paper's Application 1: the vector theta * n, with n the unit axis and theta in [0, pi].

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace osteoscale {

/// The helical vector theta * n (radians) of a proper rotation @p rotation.
/// Accurate over the whole range: theta comes from atan2(|axial|, (tr R - 1)/2), which
/// does not lose precision near 0 or pi as acos((tr R - 1)/2) does; near pi the axis is
/// taken from the symmetric part (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) n n^T.
/// @throws InvalidArgumentError when det(rotation) is not close to +1.
Eigen::Vector3d helicalVector(const Eigen::Matrix3d& rotation);

/// The helical vector theta * n (radians) of the rotation of quaternion @p q, which need
/// not be of unit length (q and -q, and every positive multiple, give the same rotation).
/// theta = 2 atan2(|q_v|, |q_w|) is accurate over the whole range, like the matrix form,
/// without its case split near pi: the vector part gives the axis with its sign.
/// @throws InvalidArgumentError when q is zero or not finite.
Eigen::Vector3d helicalVector(const Eigen::Quaterniond& q);

/// The rotation with helical vector @p theta_n (radians), by Rodrigues' formula.
Eigen::Matrix3d rotationFromHelical(const Eigen::Vector3d& theta_n);

}  // namespace osteoscale
