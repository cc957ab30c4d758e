#include "metrics/validation.h"

#include <string>

#include "common/error.h"
#include "common/fields.h"

namespace grain {

void RequireCloud(const char* metric, const char* cloud, const Positionsd& points, const Eigen::VectorXd* weights) {
  const std::string prefix = std::string(metric) + ": cloud " + cloud;
  if (points.rows() == 0) throw UserError(prefix + " is empty");
  if (!points.allFinite()) throw UserError(prefix + " has NaN or infinite coordinates");
  if (points.cwiseAbs().maxCoeff() > kMaxCoordinate) {
    throw UserError(prefix + " has a coordinate of magnitude " + FormatNumber(points.cwiseAbs().maxCoeff()) +
                    " m; coordinates must be within " + FormatNumber(kMaxCoordinate) + " m");
  }
  if (weights == nullptr) return;
  if (weights->size() != points.rows()) {
    throw UserError(prefix + " has " + std::to_string(points.rows()) + " points but " +
                    std::to_string(weights->size()) + " weights");
  }
  if (!weights->allFinite() || (weights->array() < 0).any() || !(weights->sum() > 0)) {
    throw UserError(prefix + ": weights must be finite, non-negative and not all zero");
  }
}

}  // namespace grain
