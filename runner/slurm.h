#pragma once
// The Slurm executor (docs/architecture.md, "Executors"; issue 13). The whole stage graph is
// known before anything runs, so one submission sends every stage at once: per stage one
// `sbatch --array` of the jobs the store lacks, each task running `grain job STUDY STAGE
// HASH` in a fresh process, chained by `--dependency=afterok` on the arrays of the stages it
// reads, and a last job writing the report. The store must be on a filesystem every node sees.
//
// A study folder's Slurm files: slurm/<stage>-<n>.sh (the task scripts), slurm/submissions.json
// (every submission: its stages' array job ids and the hashes of their tasks), the tasks'
// logs in <store>/<stage>/.slurm/<array>_<task>.log, hard-linked into the job's folder as
// slurm.log when the job starts.
#include <map>
#include <string>
#include <vector>

#include "formats/store.h"
#include "runner/executor_config.h"
#include "runner/stage_graph.h"

namespace grain {

// One task of a submission, as squeue shows it now.
struct SlurmTask {
  std::string stage, hash;
  std::string id;     // "<array job>_<task>"
  std::string state;  // squeue's compact state: PD (queued), R (running), CG, ...; "" when gone
};

// Per task of every submission recorded in `study_folder`, by "<stage>/<hash>", the latest
// submission's; with its squeue state ("" for one no longer in the queue). Empty when the
// study was never submitted. Throws UserError when squeue cannot be asked.
std::map<std::string, SlurmTask> SubmittedTasks(const std::string& study_folder);
// The job ids of every submission (arrays and report jobs), for `grain cancel`.
std::vector<std::string> SubmittedJobIds(const std::string& study_folder);
// Of those, the ones squeue still shows.
std::vector<std::string> LiveJobIds(const std::vector<std::string>& ids);

// --dry-run's cluster part: per stage the tasks a submission would make, their cores, time
// limit and memory; the core-hours requested and estimated; the longest chain of
// dependent stages.
void PrintClusterCost(const StudyFile& file, const StageGraph& graph, const Store& store, const ExecutorConfig& config);

struct SubmitRequest {
  std::string out;                       // absolute
  std::string config;                    // the study file as the user named it
  std::vector<std::string> sets;         // its --set overrides
  bool wait = false;                     // block until every task has left the queue
  std::vector<std::string> sbatch_args;  // --sbatch-arg options, one word each (after executor.sbatch_args)
};

// Submits what the store lacks and no earlier submission has queued or running; prints the
// job ids. With nothing to submit, writes the record and report at once. Returns the exit
// code: 0 when submitted (with `wait`: when every job completed, failures recorded), 1
// when a submission failed or (with `wait`) a job ended without its result.
int SubmitStudy(const StudyFile& file, const StageGraph& graph, const Store& store, const ExecutorConfig& config,
                const SubmitRequest& request);

// The record of a run whose jobs ran on Slurm, and the report: what `grain job STUDY
// report` does, the submission's last job.
int FinishSubmittedStudy(const std::string& study_folder);

}  // namespace grain
