#pragma once
// Chamfer distance between point clouds (the metric of earlier particle-manipulation work
// that the paper contrasts with, Sec. III-C).
#include "common/positions.h"

namespace grain {

struct ChamferResult {
  double value = 0;   // m^2; a_to_b + b_to_a
  double a_to_b = 0;  // m^2; mean over a of the squared distance to the nearest point of b
  double b_to_a = 0;  // m^2; mean over b of the squared distance to the nearest point of a
};

// Nearest neighbours by k-d tree (nanoflann), queries in parallel.
// Requires: a and b non-empty with finite coordinates; throws UserError otherwise.
ChamferResult ChamferDistance(const Positionsd& a, const Positionsd& b);

// The same with weighted means: a_to_b = sum_i wa_i d_i / sum_i wa_i, likewise b_to_a.
// Requires: as above, and weights of sizes N and M, finite, non-negative, not all zero.
ChamferResult ChamferDistance(const Positionsd& a, const Eigen::VectorXd& a_weights, const Positionsd& b,
                              const Eigen::VectorXd& b_weights);

}  // namespace grain
