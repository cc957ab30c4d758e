#pragma once
// The local executor (docs/architecture.md, "Executors"): a stage's jobs, `jobs` at a time, each
// with its share of the threads (threads / min(jobs, the jobs pending), at least 1), skipping
// what the store holds complete (a damaged job is set aside and redone). `RunStage` is also what a batch task runs on
// its one job
// (`grain job`).
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "formats/records.h"
#include "formats/store.h"
#include "runner/executors/executor.h"
#include "runner/pipeline/stages.h"

namespace grain {

struct ExecutorOptions {
  int jobs = 1;                        // jobs at once
  int threads = 1;                     // threads in all, shared by the jobs running
  bool force = false;                  // redo complete jobs of this stage
  std::set<std::string> redo;          // hashes of jobs held as records only (pruned) to do again:
                                       // a job that runs reads their outputs (JobsToRun)
  bool progress_bar = false;           // a redrawn bar (a terminal) rather than a line per job
  double progress_seconds = 30;        // how often the last line of each running job's job.log
                                       // is shown, when it changed (0: never)
  std::string note;                    // added to each job's "start" line in job.log (e.g. a batch task's id)
  std::string attach_log;              // a file hard-linked into each job's folder when it starts (a batch
                                       // task's own log), when it exists,
  std::string attach_as = "task.log";  // under this name
};

// Every job of `jobs` must be of `stage`. The record's counts: `skipped` already in the store,
// `ok`, `failed` (stored), `errors` (not stored, retried next run), with a message for each
// failed or erroneous job; its paths are the jobs' store folders.
StageRecord RunStage(Stage stage, const std::vector<StageJob>& jobs, const Store& store,
                     const ExecutorOptions& options);

// This machine's executor: the stages in order, each stage's jobs through RunStage.
std::unique_ptr<Executor> MakeLocalExecutor();

// Whether another process holds the job's claim (a job running now, on this machine or, on
// a filesystem with shared locks, any).
bool Claimed(const Store& store, const StageJob& job);

}  // namespace grain
