#include "runner/metric_command.h"

#include <algorithm>
#include <chrono>

#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "common/error.h"
#include "common/parallel.h"
#include "formats/npy.h"
#include "metrics/chamfer.h"
#include "metrics/wasserstein.h"

namespace grain {

const std::vector<std::string>& MetricNames() {
  static const std::vector<std::string> names = {"sinkhorn", "w2", "chamfer"};
  return names;
}

std::string RunMetric(const MetricRequest& request) {
  const auto& names = MetricNames();
  if (std::find(names.begin(), names.end(), request.metric) == names.end()) {
    throw UserError("unknown metric '" + request.metric + "'; valid metrics: sinkhorn, w2, chamfer");
  }
  if (!request.gradient_path.empty() && request.metric != "sinkhorn") {
    throw UserError("--gradient is available for the sinkhorn metric only");
  }
  std::string why;
  if (!request.config.IsValid(&why)) throw UserError(why);

  const bool weighted = !request.weights_a_path.empty() || !request.weights_b_path.empty();
  if (weighted && request.metric == "w2") {
    throw UserError("exact W2 takes uniform weights; for weighted clouds use `grain metric sinkhorn`");
  }
  const Positionsd a = ReadPositions(request.path_a);
  const Positionsd b = ReadPositions(request.path_b);
  // Uniform unless given, then normalised to sum 1.
  const auto weights_of = [](const std::string& path, const Positionsd& points) {
    Eigen::VectorXd weights = path.empty() ? Eigen::VectorXd::Ones(points.rows())
                                           : ReadWeights(path, static_cast<size_t>(points.rows()));
    return Eigen::VectorXd(weights / weights.sum());
  };
  const Eigen::VectorXd a_weights = weights_of(request.weights_a_path, a);
  const Eigen::VectorXd b_weights = weights_of(request.weights_b_path, b);

  nlohmann::ordered_json out;
  out["metric"] = request.metric;
  out["value"] = nullptr;
  out["n_a"] = a.rows();
  out["n_b"] = b.rows();
  out["dim"] = 3;
  out["seconds"] = nullptr;
  out["threads"] = ThreadCount();

  const auto start = std::chrono::steady_clock::now();
  if (request.metric == "sinkhorn") {
    const SinkhornOptions& options = request.config.sinkhorn;
    const SinkhornResult result = SinkhornDivergence(a, a_weights, b, b_weights, options,
                                                     /*gradient=*/!request.gradient_path.empty());
    out["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out["value"] = result.value;
    out["epsilon_steps"] = result.epsilons.size();
    out["blur"] = options.blur;
    out["scaling"] = options.scaling;
    out["p"] = options.p;
    out["debias"] = options.debias;
    out["diameter"] = result.diameter;
    out["transport_cost"] = result.transport_cost;
    if (options.marginal_tolerance > 0) {  // only measured in the converged mode
      out["final_iterations"] = result.final_iterations;
      out["marginal_error"] = result.marginal_error;
      out["converged"] = result.converged;
    }
    if (!request.gradient_path.empty()) {
      WritePositions(request.gradient_path, result.gradient);
      out["gradient"] = request.gradient_path;
    }
  } else if (request.metric == "w2") {
    const ExactW2Result result = ExactW2(a, b);
    out["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out["value"] = result.w2;
    out["w2_squared"] = result.w2_squared;
    out["cost_sum"] = result.cost_sum;
  } else {
    const ChamferResult result = ChamferDistance(a, a_weights, b, b_weights);
    out["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out["value"] = result.value;
    out["a_to_b"] = result.a_to_b;
    out["b_to_a"] = result.b_to_a;
  }
  if (weighted) {
    out["weights_a"] = request.weights_a_path.empty() ? "uniform" : request.weights_a_path;
    out["weights_b"] = request.weights_b_path.empty() ? "uniform" : request.weights_b_path;
  }
  out["provenance"] = {{"version", BuildVersion()}, {"commit", BuildCommit()}, {"build_type", BuildType()}};
  return out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

}  // namespace grain
