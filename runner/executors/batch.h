#pragma once
// The batch executor (docs/architecture.md, "Executors"): what every batch scheduler
// shares, over a Scheduler adaptor (runner/executors/scheduler.h). The whole stage graph is
// known before anything runs, so one submission sends every stage at once: per stage one
// array of the jobs the store lacks (and no earlier submission has queued or running), each
// task running `grain job STUDY STAGE HASH` in a fresh process, waiting (afterok) on the
// arrays of the stages it reads, and a last job (afterany) writing the record and report.
// The store must be on a filesystem every node sees.
//
// A study folder's files, under studies/<name>/<scheduler>/: <stage>-<n>.sh (the task
// scripts), report-<n>.sh, submissions.json (every submission: its stages' job ids and the
// hashes of their tasks); the tasks' logs in <store>/<stage>/.<scheduler>/, linked into the
// job's folder (as <scheduler>.log) when the job starts.
#include <memory>

#include "runner/executors/executor.h"
#include "runner/executors/scheduler.h"

namespace grain {

std::unique_ptr<Executor> MakeBatchExecutor(std::unique_ptr<Scheduler> scheduler, const ExecutorConfig& config);

// Whether `study_folder` holds submissions to the scheduler named `scheduler`.
bool HasSubmissions(const std::string& study_folder, const std::string& scheduler);

}  // namespace grain
