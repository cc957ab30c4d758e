#pragma once
// The render stage (issue 6): pictures of the evaluated models and of the plans, from their
// stage outputs, for the report. One job per evaluate job and per execute job.
#include <string>
#include <vector>

#include "formats/store.h"
#include "runner/pipeline/stages.h"

namespace grain {

// Evaluate job: the first test rollout's last frame against the simulator's (overlay, front
// and top; side by side, front) and a front-view video of that rollout.
// Execute job: the planned final sand (as the dynamics predicted) and the executed one, each
// over the target, front and top.
std::vector<StageJob> RenderJobs(const std::vector<StageJob>& evaluate, const std::vector<StageJob>& execute,
                                 const StageJob& dataset, const Store& store);

}  // namespace grain
