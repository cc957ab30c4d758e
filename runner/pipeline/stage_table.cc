#include "runner/pipeline/stage_table.h"

#include <algorithm>

#include "common/error.h"
#include "runner/pipeline/baseline_stage.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/model_stages.h"
#include "runner/pipeline/plan_stages.h"
#include "runner/pipeline/render_stages.h"

namespace grain {
namespace {

bool Always(const StudyFile&) { return true; }
bool HasSweep(const StudyFile& file) { return file.has_sweep; }
bool HasPlanning(const StudyFile& file) { return file.has_planning; }

const StageJob& Dataset(const StageContext& c) { return c.inputs(Stage::kDataset).front(); }

std::vector<StageJob> BuildSimulate(const StageContext& c) { return SimulateJobs(c.file.study); }

std::vector<StageJob> BuildDataset(const StageContext& c) {
  return {DatasetJob(c.file.study, c.inputs(Stage::kSimulate), c.store)};
}

std::vector<StageJob> BuildBaseline(const StageContext& c) {
  // The baselines every model is measured against: once per dataset, from the base's C.
  return {BaselineJob(c.file.study, c.file.sweep.points.front().config.model.C, Dataset(c), c.inputs(Stage::kSimulate),
                      c.store)};
}

std::vector<StageJob> BuildTrain(const StageContext& c) {
  return TrainJobs(c.file.study, c.file.sweep, Dataset(c), c.store, c.log_every);
}

std::vector<StageJob> BuildEvaluate(const StageContext& c) {
  return EvaluateJobs(c.file.study, c.file.sweep, c.inputs(Stage::kTrain), Dataset(c), c.inputs(Stage::kSimulate),
                      c.store);
}

std::vector<StageJob> BuildPlan(const StageContext& c) {
  return PlanJobs(c.file.study, c.file.planning, c.file.sweep, c.inputs(Stage::kTrain), Dataset(c), c.store);
}

std::vector<StageJob> BuildExecute(const StageContext& c) {
  return ExecuteJobs(c.file.study, c.file.planning, c.inputs(Stage::kPlan), c.store);
}

std::vector<StageJob> BuildRender(const StageContext& c) {
  return RenderJobs(c.inputs(Stage::kEvaluate), c.inputs(Stage::kExecute), Dataset(c), c.store);
}

}  // namespace

const std::vector<StageJob>& StageInputs::operator()(Stage stage) const {
  GRAIN_CHECK(std::find(allowed_->begin(), allowed_->end(), stage) != allowed_->end());
  if (std::find(read_->begin(), read_->end(), stage) == read_->end()) read_->push_back(stage);
  return (*built_)[static_cast<size_t>(stage)];
}

const std::vector<StageSpec>& StageTable() {
  using S = Stage;
  static const std::vector<StageSpec> table = {
      {S::kSimulate, {}, Always, BuildSimulate, SimulateJobMemoryBytes},
      {S::kDataset, {S::kSimulate}, Always, BuildDataset, DatasetReaderMemoryBytes},
      {S::kBaseline, {S::kSimulate, S::kDataset}, HasSweep, BuildBaseline, DatasetReaderMemoryBytes},
      {S::kTrain, {S::kDataset}, HasSweep, BuildTrain, DatasetReaderMemoryBytes},
      {S::kEvaluate, {S::kSimulate, S::kDataset, S::kTrain}, HasSweep, BuildEvaluate, DatasetReaderMemoryBytes},
      {S::kPlan, {S::kDataset, S::kTrain}, HasPlanning, BuildPlan, DatasetReaderMemoryBytes},
      {S::kExecute, {S::kPlan}, HasPlanning, BuildExecute, DatasetReaderMemoryBytes},
      // Renders of the evaluations' rollouts and of the executed plans: none without either.
      {S::kRender, {S::kDataset, S::kEvaluate, S::kExecute}, Always, BuildRender, DatasetReaderMemoryBytes},
  };
  return table;
}

const StageSpec& SpecOf(Stage stage) {
  const StageSpec& spec = StageTable()[static_cast<size_t>(stage)];
  GRAIN_CHECK(spec.stage == stage);
  return spec;
}

std::string StageList() {
  std::string out;
  for (const StageSpec& spec : StageTable()) out += (out.empty() ? "" : ", ") + ToString(spec.stage);
  return out;
}

double JobMemoryBytes(const StudyConfig& study, Stage stage) { return SpecOf(stage).memory_bytes(study); }

}  // namespace grain
