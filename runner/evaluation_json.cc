#include "runner/evaluation_json.h"

#include <string>

#include <nlohmann/json.hpp>

#include "formats/records.h"

namespace grain {

nlohmann::ordered_json MeanOrNull(const std::vector<double>& values) {
  if (values.empty()) return nullptr;
  double total = 0;
  for (double v : values) total += v;
  return total / static_cast<double>(values.size());
}

nlohmann::ordered_json TrajectoryJson(size_t index, const RolloutEvaluation& e) {
  nlohmann::ordered_json t;
  t["index"] = index;
  t["status"] = e.status;
  t["reason"] = e.reason;
  t["steps"] = e.steps;
  if (e.status == "ok") {
    t["mean_sinkhorn"] = e.mean_sinkhorn;
    t["final_sinkhorn"] = e.final_sinkhorn;
    t["final_w2"] = e.final_w2;
    if (!e.mse.empty()) {
      nlohmann::ordered_json at = nlohmann::json::object();
      for (const auto& [h, v] : e.mse_at) at[std::to_string(h)] = v;
      t["mse_at"] = at;
    }
    t["leaked"] = e.leaked;
    t["truth_leaked"] = e.truth_leaked;
  }
  t["sinkhorn"] = e.sinkhorn;
  t["mse"] = e.mse;
  return t;
}

nlohmann::ordered_json SplitJson(const nlohmann::ordered_json& per_trajectory) {
  return SplitJson(per_trajectory, nlohmann::ordered_json::object());
}

nlohmann::ordered_json SplitJson(const nlohmann::ordered_json& per_trajectory, const nlohmann::ordered_json& extra) {
  std::vector<double> means, finals, w2s;
  for (const auto& t : per_trajectory) {
    if (t.value("status", "") != "ok") continue;
    means.push_back(t["mean_sinkhorn"].get<double>());
    finals.push_back(t["final_sinkhorn"].get<double>());
    w2s.push_back(t["final_w2"].get<double>());
  }
  const auto mean = [](const std::vector<double>& values) -> std::optional<double> {
    const nlohmann::ordered_json m = MeanOrNull(values);
    if (m.is_null()) return std::nullopt;
    return m.get<double>();
  };
  SplitScores scores;
  scores.trajectories = static_cast<int>(per_trajectory.size());
  scores.ok = static_cast<int>(means.size());
  scores.mean_sinkhorn = mean(means);
  scores.final_sinkhorn = mean(finals);
  scores.final_w2 = mean(w2s);
  nlohmann::ordered_json split;
  WriteSplitScores(scores, &split);
  for (const auto& [key, value] : extra.items()) split[key] = value;
  split["per_trajectory"] = per_trajectory;
  return split;
}

}  // namespace grain
