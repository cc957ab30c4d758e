#pragma once
// `grain metric {sinkhorn,w2,chamfer} A.npy B.npy`: one distance between two point clouds.
#include <string>
#include <vector>

#include "common/fields.h"
#include "metrics/sinkhorn.h"

namespace grain {

// The config of `grain metric` (and of `grain config metric`).
struct MetricConfig {
  SinkhornOptions sinkhorn;  // options of the Sinkhorn divergence

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }

  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("sinkhorn", self.sinkhorn, "Sinkhorn divergence (GeomLoss semantics)");
  }
};

struct MetricRequest {
  std::string metric;  // sinkhorn, w2 or chamfer
  std::string path_a;  // .npy [N,3]
  std::string path_b;  // .npy [M,3]
  MetricConfig config;
  std::string gradient_path;   // sinkhorn only: write d value / d A as .npy [N,3] here
  std::string weights_a_path;  // optional .npy [N] weights of A (sinkhorn, chamfer)
  std::string weights_b_path;  // optional .npy [M] weights of B
};

// The metric names `grain metric` accepts.
const std::vector<std::string>& MetricNames();

// Reads both clouds, computes the metric and returns one JSON object (one line): metric,
// value, n_a, n_b, dim, seconds (compute only), threads, the metric's extras, and the
// provenance of the binary (version, commit, build type). Sinkhorn weights are normalised
// to sum 1 per cloud (the divergence compares distributions); Chamfer takes weighted means.
// Throws UserError for bad input, naming the file or value.
std::string RunMetric(const MetricRequest& request);

}  // namespace grain
