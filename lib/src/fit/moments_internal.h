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

/// computeMoments() into @p moments (every member written), and what it found out. In
/// place: a fit writes its result's moments without a temporary to copy.
void computeMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target, const Eigen::VectorXd& weights,
                    MomentPassFacts& facts, CentredMoments& moments);

/// computeCheckedMoments() into @p moments, and what the pass found out.
void computeCheckedMoments(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                           const Eigen::VectorXd& weights, const std::vector<std::string>& names,
                           MomentPassFacts& facts, CentredMoments& moments);

}  // namespace osteoscale::detail
