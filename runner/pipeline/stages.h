#pragma once
// The stages of a study and their jobs (docs/architecture.md, "Data flow"): simulate, one job per
// trajectory; dataset, one job assembling the splits and their metadata.
#include <functional>
#include <string>
#include <vector>

#include "formats/store.h"
#include "formats/summaries.h"
#include "runner/pipeline/stage.h"
#include "runner/pipeline/study_config.h"
#include "scene/trajectory.h"

namespace grain {

// A job another job reads: its summary only, or its output files too.
struct JobInput {
  Stage stage = Stage::kSimulate;
  std::string hash;
  bool outputs = true;  // false: only its summary.json (a job pruned to its records serves it)
};

// One unit of work, addressed in the store by (stage, hash).
struct StageJob {
  Stage stage = Stage::kSimulate;
  std::string hash;              // of its resolved config, its inputs and the schema
  std::string label;             // for progress and logs, e.g. "train/00003 sinusoidal"
  double estimate_seconds = 0;   // expected run time on one core
  bool resumable = false;        // a killed run goes on from a saved state (train with checkpoint_every > 0)
  std::vector<JobInput> inputs;  // the stored jobs `run` reads
  // Writes the job's artefacts into `folder` and returns its summary (formats/summaries.h:
  // the executor stores it as summary.json). A numerical failure is a summary with status
  // "failed"; a thrown exception means the job could not be done (it is not stored and is
  // tried again next run).
  std::function<StageSummary(const std::string& folder)> run;
};

// The job's folder in the store, and whether the store holds its records (Store::IsComplete).
inline std::string JobFolder(const Store& store, const StageJob& job) {
  return store.StagePath(ToString(job.stage), job.hash);
}
inline bool JobComplete(const Store& store, const StageJob& job) {
  return store.IsComplete(ToString(job.stage), job.hash);
}
// The input entry for reading `job` (its outputs, or its summary only).
inline JobInput InputOf(const StageJob& job, bool outputs = true) { return {job.stage, job.hash, outputs}; }

struct TrajectorySpec {
  std::string split;  // train, valid, test or targets
  int index = 0;      // within the split
  TrajectoryFamily family = TrajectoryFamily::kCosineHold;
  uint64_t seed = 0;
};

// The trajectories of every split: training = per_family of each pouring family, then the
// noise-only and no-cup ones; valid, test and targets cycle through the pouring families
// with their own seeds (never a training trajectory).
std::vector<TrajectorySpec> AssignTrajectories(const DatasetConfig& dataset);

std::vector<StageJob> SimulateJobs(const StudyConfig& study);
// Requires: the simulate jobs of the same study, in AssignTrajectories order.
StageJob DatasetJob(const StudyConfig& study, const std::vector<StageJob>& simulate, const Store& store);

// The resolved YAML of a study section, as hashed.
std::string StageConfigText(const StudyConfig& study, const std::string& stage);

}  // namespace grain
