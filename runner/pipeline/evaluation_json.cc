#include "runner/pipeline/evaluation_json.h"

#include <algorithm>
#include <cmath>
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
  t["status"] = ToString(e.status);
  t["reason"] = e.reason;
  t["steps"] = e.steps;
  if (e.status == JobStatus::kOk) {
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
    if (!e.cavity_outside.empty()) {
      t["mean_cavity_outside"] =
          std::isnan(e.mean_cavity_outside) ? nlohmann::ordered_json() : nlohmann::ordered_json(e.mean_cavity_outside);
      t["resting_samples"] = e.resting_samples;
      t["resting_bias_z_g"] = e.resting_bias_z_g;
      t["resting_bias_norm_g"] = e.resting_bias_norm_g;
      t["resting_drift"] = e.resting_drift;
      t["contact_samples"] = e.contact_samples;
      if (e.contact_samples > 0) {
        t["resting_stiffness"] = e.resting_stiffness;
        t["resting_balance"] =
            std::isnan(e.resting_balance) ? nlohmann::ordered_json() : nlohmann::ordered_json(e.resting_balance);
      }
      nlohmann::ordered_json share = nlohmann::json::array();
      for (double v : e.cavity_outside)
        share.push_back(std::isnan(v) ? nlohmann::ordered_json() : nlohmann::ordered_json(v));
      t["cavity_outside"] = share;
    }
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
  // Containment (issue 22), where the rollouts had a cup: the most sand any rollout leaked
  // through the wall, and the split's mean cavity share and resting-sand bias.
  std::vector<double> cavity, bias, drift, stiffness;
  int most_leaked = -1;
  for (const auto& t : per_trajectory) {
    if (t.value("status", "") != "ok" || !t.contains("mean_cavity_outside")) continue;
    most_leaked = std::max(most_leaked, t["leaked"].get<int>());
    if (t["mean_cavity_outside"].is_number()) cavity.push_back(t["mean_cavity_outside"].get<double>());
    if (t["resting_samples"].get<int>() > 0) {
      bias.push_back(t["resting_bias_z_g"].get<double>());
      drift.push_back(t["resting_drift"].get<double>());
    }
    if (t.value("contact_samples", 0) > 0) stiffness.push_back(t["resting_stiffness"].get<double>());
  }
  if (most_leaked >= 0) {
    split["most_leaked"] = most_leaked;
    split["mean_cavity_outside"] = MeanOrNull(cavity);
    split["resting_bias_z_g"] = MeanOrNull(bias);
    split["resting_drift"] = MeanOrNull(drift);
    split["resting_stiffness"] = MeanOrNull(stiffness);
  }
  for (const auto& [key, value] : extra.items()) split[key] = value;
  split["per_trajectory"] = per_trajectory;
  return split;
}

}  // namespace grain
