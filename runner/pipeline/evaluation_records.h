#pragma once
// The records of scored rollouts, shared by the evaluate stage (one learned model) and the
// baseline stage (the cheap predictions), so that the report and `grain compare` read both
// alike (formats/summaries.h: TrajectoryRecord, SplitScores).
#include <cstddef>

#include "formats/summaries.h"
#include "models/gns/evaluate.h"

namespace grain {

// One trajectory's record: index, status, reason, steps; when ok its mean and final
// Sinkhorn and W2, MSE at the horizons (absent when not paired), leakage and containment;
// the per-frame series.
TrajectoryRecord TrajectoryOf(size_t index, const RolloutEvaluation& evaluation);

}  // namespace grain
