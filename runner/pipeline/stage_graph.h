#pragma once
// A study's stage graph (docs/architecture.md, "Data flow"): every job of every stage, known
// before anything runs, since each job's hash follows from its config and its inputs'
// hashes. `grain run` hands it to an executor; `grain job` finds one job in it by address;
// `grain status` counts it against the store.
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "formats/records.h"
#include "formats/store.h"
#include "runner/pipeline/stage_table.h"
#include "runner/pipeline/stages.h"
#include "runner/pipeline/study_file.h"

namespace grain {

struct StageGraph {
  std::vector<std::vector<StageJob>> jobs = std::vector<std::vector<StageJob>>(kStageCount);  // by Stage
  std::vector<Stage> stages;  // the present ones (StageTable's, with jobs), in order

  const std::vector<StageJob>& Of(Stage stage) const { return jobs[static_cast<size_t>(stage)]; }
  bool Has(Stage stage) const;
  const StageJob* Job(Stage stage, const std::string& hash) const;  // nullptr when absent
};

// The jobs a run does, and why the store's own copy is not served (docs/architecture.md,
// "The store and the records"): those the store does not hold (absent, or damaged: set aside
// when run), every job of a forced stage and of the stages after it, and the jobs the store
// holds as records only (pruned) whose outputs a job that runs reads, redone first.
struct WorkList {
  struct Entry {
    StoredJob stored;             // what the store holds of it
    bool needed_outputs = false;  // records only, redone for a job that reads its outputs
  };
  std::vector<std::map<std::string, Entry>> jobs = std::vector<std::map<std::string, Entry>>(kStageCount);  // hash ->
  bool Runs(Stage stage, const std::string& hash) const { return jobs[static_cast<size_t>(stage)].count(hash) > 0; }
};
// `forced`: stage names (`grain run --force`).
WorkList JobsToRun(const StageGraph& graph, const Store& store, const std::vector<std::string>& forced = {});

// Checks across sections, and those that need the simulator: sizes that fit, a scene the
// sand can start in. Throws UserError naming `path`.
void ValidateStudy(const StudyFile& file, const std::string& path);

// Builds the graph of `file` against `store`, stage by stage from StageTable(). `read`, when
// given, gets per stage (by Stage) the stages its builder read.
StageGraph BuildStageGraph(const StudyFile& file, const Store& store, int log_every,
                           std::vector<std::vector<Stage>>* read = nullptr);

// The study folder's files of a submission, written before any job runs: the resolved study
// (submitted.yaml), from which `grain job` and `grain status` rebuild the graph.
std::string SubmittedStudyPath(const std::string& study_folder);
// Writes it, and submitted.json (the study file as the user named it, the --set overrides,
// the threads per job and --log-every), and checks that the study read back has the same graph.
void WriteSubmittedStudy(const StudyFile& file, const StageGraph& graph, const Store& store,
                         const std::string& study_folder, const std::string& config,
                         const std::vector<std::string>& sets, int threads_per_job, int log_every);
// Reads it (UserError naming the folder when there is none: no run was started there).
StudyFile LoadSubmittedStudy(const std::string& study_folder);
struct SubmittedInvocation {
  std::string config;
  std::vector<std::string> sets;
  int threads_per_job = 1;  // each job's threads, as submitted
  int log_every = 100;      // train jobs' progress lines, as submitted (--log-every)
};
SubmittedInvocation ReadSubmittedInvocation(const std::string& study_folder);

// A started run rebuilt from its study folder (OUT/studies/NAME): the study, how it was
// submitted, the out folder (absolute), its store and the graph. What `grain job`, `grain
// status` and the report job work from. Throws UserError when the folder is not one.
struct SubmittedStudy {
  explicit SubmittedStudy(const std::string& study_folder);
  StudyFile file;
  SubmittedInvocation invocation;
  std::string out;
  Store store;
  StageGraph graph;
};

// After the stages: the study folder's dataset link, study.yaml, overrides.txt and run.json
// (`record` completed with the sweep and planning parts), written together, then the
// report. Returns 0, or 1 when the report could not be written (said on stderr). Prints the
// report's and the record's paths.
int FinishStudy(const StudyFile& file, const StageGraph& graph, const Store& store, const std::string& out,
                const std::vector<std::string>& sets, StudyRecord record);

// The record of a run whose jobs ran elsewhere (on a batch scheduler), and the report: what
// `grain job STUDY report` does, a submission's last job. 1 when a job has no result.
int FinishSubmittedStudy(const std::string& study_folder);

// The record of the stages as the store holds them now (for a study whose jobs ran
// elsewhere, e.g. on Slurm): per stage its jobs, complete ok, failed, and not complete
// (errors); seconds summed from the jobs' logs.
std::vector<StageRecord> StoredStageRecords(const StageGraph& graph, const Store& store);

}  // namespace grain
