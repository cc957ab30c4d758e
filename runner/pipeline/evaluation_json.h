#pragma once
// The JSON records of scored rollouts, shared by the evaluate stage (one learned model)
// and the baseline stage (the cheap predictions): the same keys, so that the report and
// `grain compare` read both alike.
#include <cstddef>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "models/gns/evaluate.h"

namespace grain {

// One trajectory: index, status, reason, steps; when ok its mean, final Sinkhorn and W2,
// MSE at the horizons (absent when not paired), leakage; the per-frame series.
nlohmann::ordered_json TrajectoryJson(size_t index, const RolloutEvaluation& evaluation);

// A split from its trajectories' records: how many, how many ok, and the means over the
// ok ones of mean_sinkhorn, final_sinkhorn and final_w2 (null when none is ok), and the
// records themselves as per_trajectory.
nlohmann::ordered_json SplitJson(const nlohmann::ordered_json& per_trajectory);
// The same with `extra`'s keys (an object) after the means, before per_trajectory.
nlohmann::ordered_json SplitJson(const nlohmann::ordered_json& per_trajectory, const nlohmann::ordered_json& extra);

// The mean, or null when there is nothing to average.
nlohmann::ordered_json MeanOrNull(const std::vector<double>& values);

}  // namespace grain
