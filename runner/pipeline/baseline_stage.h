#pragma once
// The `baseline` stage (issue 10): the cheap predictions every learned model of a study is
// measured against, scored on the evaluated splits (valid, test) with the evaluate stage's
// metrics. One job per dataset: it does not depend on any model, so every evaluation of
// the study (and every study on the same dataset) reads the same stored result.
//   at_rest     the sand stays where it is at frame C;
//   rigid       the sand moves with the cup from frame C on (its recorded pose);
//   mpm_coarse  grain's MPM at twice the grid spacing on the same cup trajectory (a
//               physics surrogate with its own, coarser sampling of the sand: Sinkhorn and
//               W2 compare clouds of different sizes; position MSE is not defined).
#include <string>
#include <vector>

#include "formats/store.h"
#include "runner/pipeline/stages.h"

namespace grain {

// The names of the baselines, in the order the summary and the report list them.
const std::vector<std::string>& BaselineNames();

// Requires: `simulate` the study's simulate jobs (AssignTrajectories order) and `dataset`
// their dataset job. `C` is the frame the predictions start from (the sweep base's C).
StageJob BaselineJob(const StudyConfig& study, int C, const StageJob& dataset, const std::vector<StageJob>& simulate,
                     const Store& store);

}  // namespace grain
