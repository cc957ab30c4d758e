#include "metrics/chamfer.h"

#include <nanoflann.hpp>

#include "common/error.h"
#include "metrics/validation.h"

namespace grain {
namespace {

// nanoflann's view of a cloud of positions.
struct CloudAdaptor {
  const Positionsd& points;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points.rows()); }
  double kdtree_get_pt(size_t index, size_t dim) const {
    return points(static_cast<Eigen::Index>(index), static_cast<Eigen::Index>(dim));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Tree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>, CloudAdaptor, 3, uint32_t>;

// Weighted mean over `queries` of the squared distance to the nearest point of `targets`.
double MeanNearestSquared(const Positionsd& queries, const Eigen::VectorXd& weights, const Positionsd& targets) {
  const CloudAdaptor adaptor{targets};
  const Tree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  Eigen::VectorXd squared(queries.rows());
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const double query[3] = {queries(i, 0), queries(i, 1), queries(i, 2)};
    uint32_t index = 0;
    tree.knnSearch(query, 1, &index, &squared(i));
  }
  // Summed in one fixed order, so the value does not depend on the thread count.
  return weights.dot(squared) / weights.sum();
}

}  // namespace

ChamferResult ChamferDistance(const Positionsd& a, const Eigen::VectorXd& a_weights, const Positionsd& b,
                              const Eigen::VectorXd& b_weights) {
  RequireCloud("Chamfer distance", "a", a, &a_weights);
  RequireCloud("Chamfer distance", "b", b, &b_weights);
  ChamferResult result;
  result.a_to_b = MeanNearestSquared(a, a_weights, b);
  result.b_to_a = MeanNearestSquared(b, b_weights, a);
  result.value = result.a_to_b + result.b_to_a;
  return result;
}

ChamferResult ChamferDistance(const Positionsd& a, const Positionsd& b) {
  return ChamferDistance(a, Eigen::VectorXd::Ones(a.rows()), b, Eigen::VectorXd::Ones(b.rows()));
}

}  // namespace grain
