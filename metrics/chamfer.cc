#include "metrics/chamfer.h"

#include <nanoflann.hpp>

#include "common/error.h"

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

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>,
                                                 CloudAdaptor, 3, uint32_t>;

// Mean over `queries` of the squared distance to the nearest point of `targets`.
double MeanNearestSquared(const Positionsd& queries, const Positionsd& targets) {
  const CloudAdaptor adaptor{targets};
  const Tree tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  double sum = 0;
#pragma omp parallel for schedule(static) reduction(+ : sum)
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const double query[3] = {queries(i, 0), queries(i, 1), queries(i, 2)};
    uint32_t index = 0;
    double squared = 0;
    tree.knnSearch(query, 1, &index, &squared);
    sum += squared;
  }
  return sum / static_cast<double>(queries.rows());
}

}  // namespace

ChamferResult ChamferDistance(const Positionsd& a, const Positionsd& b) {
  if (a.rows() == 0 || b.rows() == 0) throw UserError("Chamfer distance: a cloud is empty");
  if (!a.allFinite() || !b.allFinite()) {
    throw UserError("Chamfer distance: a cloud has NaN or infinite coordinates");
  }
  ChamferResult result;
  result.a_to_b = MeanNearestSquared(a, b);
  result.b_to_a = MeanNearestSquared(b, a);
  result.value = result.a_to_b + result.b_to_a;
  return result;
}

}  // namespace grain
