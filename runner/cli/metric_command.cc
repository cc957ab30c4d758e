#include "runner/cli/metric_command.h"

#include <algorithm>
#include <chrono>
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "common/error.h"
#include "common/parallel.h"
#include "formats/npy.h"
#include "metrics/chamfer.h"
#include "metrics/wasserstein.h"
#include "runner/cli/commands.h"
#include "runner/pipeline/config.h"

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
    Eigen::VectorXd weights =
        path.empty() ? Eigen::VectorXd::Ones(points.rows()) : ReadWeights(path, static_cast<size_t>(points.rows()));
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

Command AddMetricCommand(CLI::App* app) {
  struct Flags {
    MetricRequest request;
    ConfigFlags config;
    std::string blur, scaling, p;
    bool no_debias = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* metric = app->add_subcommand("metric", "distance between two point clouds (.npy [N,3])");
  metric->add_option("metric", f->request.metric, "sinkhorn, w2 or chamfer")->required();
  metric->add_option("a", f->request.path_a, "first cloud, .npy float32/float64 [N,3]")->required();
  metric->add_option("b", f->request.path_b, "second cloud, .npy float32/float64 [M,3]")->required();
  metric->add_option("--blur", f->blur, "sinkhorn: final blur in metres (default 0.05)");
  metric->add_option("--scaling", f->scaling, "sinkhorn: epsilon-scaling ratio in (0,1) (default 0.5)");
  metric->add_option("--p", f->p, "sinkhorn: ground cost exponent, 1 or 2 (default 2)");
  metric->add_flag("--no-debias", f->no_debias, "sinkhorn: entropic OT cost without debiasing");
  metric->add_option("--gradient", f->request.gradient_path,
                     "sinkhorn: write d value / d a as .npy [N,3] to this file");
  metric->add_option("--weights-a", f->request.weights_a_path,
                     "sinkhorn, chamfer: weights of a, .npy [N] (default uniform)");
  metric->add_option("--weights-b", f->request.weights_b_path,
                     "sinkhorn, chamfer: weights of b, .npy [M] (default uniform)");
  AddConfigFlags(metric, &f->config);
  return {metric, [f, metric] {
            // Flags are overrides like --set, so they are checked and reported the same way.
            std::vector<std::string> sets = f->config.sets;
            if (metric->count("--blur") > 0) sets.push_back("sinkhorn.blur=" + f->blur);
            if (metric->count("--scaling") > 0) sets.push_back("sinkhorn.scaling=" + f->scaling);
            if (metric->count("--p") > 0) sets.push_back("sinkhorn.p=" + f->p);
            if (f->no_debias) sets.push_back("sinkhorn.debias=false");
            f->request.config = LoadConfig<MetricConfig>(f->config.file, sets);
            std::cout << RunMetric(f->request) << std::endl;
            if (!std::cout) throw UserError("cannot write the result to standard output");
            return 0;
          }};
}

}  // namespace grain
