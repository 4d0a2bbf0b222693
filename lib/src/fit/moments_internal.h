#pragma once
// The moment pass as the checked fit uses it. Private to the fit module.

#include "osteoscale/fit.h"

#include <string>
#include <vector>

namespace osteoscale::detail {

/// What the moment pass found out about the weights on the way.
struct MomentPassFacts {
  /// Some weight had its sign bit set (w < 0, or -0): only then are the weights searched
  /// for a negative one, so a fit needs no second pass over them.
  bool negative_sign_seen = false;
  /// Every weight is the same w > 0, so the residual pass may leave them out.
  bool equal_weights = false;
};

/// computeMoments(), and what it found out.
CentredMoments computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                              const Eigen::VectorXd& weights, MomentPassFacts& facts);

/// computeCheckedMoments(), and what the pass found out.
CentredMoments computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                                     const Eigen::VectorXd& weights, const std::vector<std::string>& names,
                                     MomentPassFacts& facts);

}  // namespace osteoscale::detail
