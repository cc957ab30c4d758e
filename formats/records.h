#pragma once
// The records a study writes besides its data (docs/architecture.md, "Records"): the
// provenance and header every stage's summary.json carries, and the study record run.json.
// Their keys live in records.cc only: the runner writes them through these structs, the report
// and `grain compare` read them back through them.
//
// run.json's schema:
//   1  (before issue 11) no "schema" key; store paths absolute.
//   2  "schema": 2; every store path relative to the out folder (the folder holding store/
//      and studies/), so a study can be moved, committed (results/) and re-reported.
// Readers take both; a path of schema 1 that no longer exists is looked up under the out
// folder's store/ (a study moved whole).
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/fields.h"
#include "common/job_status.h"

namespace grain {

constexpr int kStudyRecordSchema = 2;

// Where a summary's numbers came from (CONTRIBUTING.md, habit 8): build, machine, threads, seed.
struct Provenance {
  std::string version, commit, build_type, cpu;
  int threads = 0;
  unsigned long long seed = 0;
  int schema_version = 0;  // the store's layout (formats/store.h)
  std::map<std::string, std::string> dependencies;
};

// The head of every stage's summary.json.
struct SummaryHeader {
  std::string stage;
  JobStatus status = JobStatus::kOk;
  std::string reason;  // why it failed; "" when ok
  bool ok() const { return status == JobStatus::kOk; }
};

// One stage of the last `grain run`: what the executor did, and every job's store folder.
struct StageRecord {
  std::string name;  // simulate, dataset, baseline, train, evaluate, plan, execute, render
  int jobs = 0, skipped = 0, ok = 0, failed = 0, errors = 0;
  double seconds = 0;
  std::vector<std::string> paths;  // absolute in memory; relative to the out folder on disk
  // In memory only (not in run.json): one line per failed or erroneous job, as the
  // executor that ran the stage said it.
  std::vector<std::string> messages;
};

// A model of the sweep by name: its train and evaluate folders.
struct ModelRecord {
  std::string name;
  std::vector<std::string> axes;  // the axes this point moves off the base; empty for the base
  std::string train, evaluate;
  std::string replicate_of;  // the sweep point this model is a replicate of (its name; itself for
                             // the first replicate); empty in records from before replicates
  int replicate = 0;         // 0 .. sweep.replicates - 1: trained with train.seed + replicate
};

// One plan of Table I and its execution in the simulator.
struct PlanEntry {
  std::string label;
  std::string plan, execute;
};

// run.json: the study and where its every result is.
struct StudyRecord {
  int schema = kStudyRecordSchema;
  std::string study;
  std::string config;  // the study file as the user named it
  // ContentHash of the study.yaml written beside run.json by the same run ("" in records of
  // older grains): a report refuses a study.yaml that another run wrote.
  std::string study_yaml_hash;
  Provenance provenance;
  std::vector<StageRecord> stages;  // in the order they ran
  bool has_sweep = false;
  std::string sweep_mode;
  std::vector<std::string> sweep_axes;
  std::vector<ModelRecord> models;
  std::string baseline;  // the baseline stage's folder; "" without a sweep
  bool has_planning = false;
  std::string dynamics;
  std::vector<PlanEntry> plans;

  const StageRecord* Stage(const std::string& name) const;
};

// The JSON text of `record`, its store paths written relative to `out_folder`.
std::string StudyRecordJson(const StudyRecord& record, const std::string& out_folder);

// Reads `study_folder`/run.json (schema 1 or 2), its paths made absolute. Throws UserError
// naming the file (and the key) for a missing, malformed, newer or foreign record.
StudyRecord ReadStudyRecord(const std::string& study_folder);

// The out folder of a study folder (<out>/studies/<name>).
std::string OutFolderOf(const std::string& study_folder);

// Provenance as JSON text, and the header of a summary file (the reader throws UserError
// naming the file and the key when one is missing or of the wrong type). The stages'
// summaries themselves: formats/summaries.h.
std::string ProvenanceToJson(const Provenance& provenance);
SummaryHeader ReadSummaryHeader(const std::string& summary_path);

}  // namespace grain
