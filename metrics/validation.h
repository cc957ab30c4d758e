#pragma once
// Input checks shared by the metrics: bad input is a UserError naming the metric, the
// cloud and the problem.
#include <Eigen/Core>

#include "common/positions.h"

namespace grain {

// Coordinates beyond this (m) are refused: squared distances must stay far from overflow.
constexpr double kMaxCoordinate = 1e12;

// Requires: points non-empty, every coordinate finite with |c| <= kMaxCoordinate; weights
// (when given) one per point, finite, non-negative, not all zero.
void RequireCloud(const char* metric, const char* cloud, const Positionsd& points,
                  const Eigen::VectorXd* weights = nullptr);

}  // namespace grain
