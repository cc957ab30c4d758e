#include "runner/pipeline/stage_graph.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "models/mpm/simulator.h"
#include "reports/report.h"
#include "runner/pipeline/baseline_stage.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/model_stages.h"
#include "runner/pipeline/plan_stages.h"
#include "runner/pipeline/provenance.h"
#include "runner/pipeline/render_stages.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

// The study folder's link to the dataset it used, when the dataset is usable; relative, so
// that the out folder can be moved whole.
void LinkDataset(const fs::path& study_folder, const Store& store, const StageJob& dataset) {
  const fs::path link = study_folder / "dataset";
  std::error_code error;
  fs::remove(link, error);
  const fs::path summary = fs::path(JobFolder(store, dataset)) / "summary.json";
  if (fs::is_regular_file(summary) && ReadSummaryHeader(summary.string()).ok()) {
    fs::create_directory_symlink(fs::path("..") / ".." / "store" / "dataset" / dataset.hash, link, error);
  }
}

// The record's sweep and planning parts: the models by name with their train and evaluate
// folders, the baseline, the plans with their executions.
void RecordResults(const StudyFile& file, const StageGraph& graph, const Store& store, StudyRecord* record) {
  if (file.has_sweep) {
    record->has_sweep = true;
    record->sweep_mode = ToString(file.sweep.mode);
    record->sweep_axes = file.sweep.axis_keys;
    for (size_t p = 0; p < file.sweep.points.size(); ++p) {
      const SweepPoint& point = file.sweep.points[p];
      ModelRecord model{point.name, point.axes, JobFolder(store, graph.Of(Stage::kTrain)[p]),
                        JobFolder(store, graph.Of(Stage::kEvaluate)[p])};
      if (file.sweep.replicates > 1) model.replicate_of = point.replicate_of, model.replicate = point.replicate;
      record->models.push_back(std::move(model));
    }
    record->baseline = JobFolder(store, graph.Of(Stage::kBaseline).front());
  }
  if (file.has_planning) {
    record->has_planning = true;
    record->dynamics = ToString(file.planning.dynamics);
    const std::vector<StageJob>& plan = graph.Of(Stage::kPlan);
    for (size_t p = 0; p < plan.size(); ++p) {
      record->plans.push_back(
          {plan[p].label, JobFolder(store, plan[p]), JobFolder(store, graph.Of(Stage::kExecute)[p])});
    }
  }
}

// Every (stage, hash) of a graph, in order.
std::vector<std::string> Addresses(const StageGraph& graph) {
  std::vector<std::string> out;
  for (Stage stage : graph.stages) {
    for (const StageJob& job : graph.Of(stage)) out.push_back(ToString(stage) + "/" + job.hash);
  }
  return out;
}

}  // namespace

bool StageGraph::Has(Stage stage) const { return std::find(stages.begin(), stages.end(), stage) != stages.end(); }

const StageJob* StageGraph::Job(Stage stage, const std::string& hash) const {
  for (const StageJob& job : Of(stage)) {
    if (job.hash == hash) return &job;
  }
  return nullptr;
}

void ValidateStudy(const StudyFile& file, const std::string& path) {
  const StudyConfig& study = file.study;
  if (file.has_sweep && study.dataset.valid + study.dataset.test == 0) {
    throw UserError(path +
                    ": dataset.valid and dataset.test are both 0: the sweep's models would have nothing "
                    "to be evaluated on");
  }
  CheckStudyFits(study, path);
  const MpmSimulator simulator(study.simulator, StudyScene(study));
  if (simulator.SampleSand().rows() == 0) {
    throw UserError(path + ": simulator.fill_height " + FormatNumber(study.simulator.fill_height) + " at dx " +
                    FormatNumber(study.simulator.dx) +
                    " gives no sand particles; raise fill_height or particles_per_cell");
  }
}

WorkList JobsToRun(const StageGraph& graph, const Store& store, const std::vector<std::string>& forced) {
  WorkList work;
  std::map<std::pair<Stage, std::string>, StoredJob> records_only;  // held, outputs not served
  bool forcing = false;
  for (Stage stage : graph.stages) {
    forcing = forcing || std::find(forced.begin(), forced.end(), ToString(stage)) != forced.end();
    for (const StageJob& job : graph.Of(stage)) {
      const StoredJob stored = store.Check(ToString(stage), job.hash);
      const bool held = stored.state == StoredState::kWhole || stored.state == StoredState::kRecordsOnly;
      if (forcing || !held) work.jobs[static_cast<size_t>(stage)][job.hash] = {stored, false};
      if (stored.state == StoredState::kRecordsOnly) records_only[{stage, job.hash}] = stored;
    }
  }
  // Backwards: a job that runs needs the outputs of its inputs; a job of an earlier stage
  // held as records only is then redone (and needs its own inputs' outputs in turn).
  for (auto stage = graph.stages.rbegin(); stage != graph.stages.rend(); ++stage) {
    for (const StageJob& job : graph.Of(*stage)) {
      if (!work.Runs(*stage, job.hash)) continue;
      for (const JobInput& input : job.inputs) {
        if (!input.outputs || work.Runs(input.stage, input.hash)) continue;
        const auto held = records_only.find({input.stage, input.hash});
        if (held != records_only.end()) work.jobs[static_cast<size_t>(input.stage)][input.hash] = {held->second, true};
      }
    }
  }
  return work;
}

StageGraph BuildStageGraph(const StudyFile& file, const Store& store, int log_every,
                           std::vector<std::vector<Stage>>* read) {
  StageGraph graph;
  std::vector<std::vector<Stage>> reads(kStageCount);
  for (const StageSpec& spec : StageTable()) {
    if (!spec.present(file)) continue;
    const size_t at = static_cast<size_t>(spec.stage);
    const StageContext context{file, store, log_every, StageInputs(&graph.jobs, &spec.inputs, &reads[at])};
    graph.jobs[at] = spec.build(context);
    if (!graph.jobs[at].empty()) graph.stages.push_back(spec.stage);
  }
  if (read != nullptr) *read = std::move(reads);
  return graph;
}

std::string SubmittedStudyPath(const std::string& study_folder) {
  return (fs::path(study_folder) / "submitted.yaml").string();
}

void WriteSubmittedStudy(const StudyFile& file, const StageGraph& graph, const Store& store,
                         const std::string& study_folder, const std::string& config,
                         const std::vector<std::string>& sets, int threads_per_job, int log_every) {
  const std::string path = SubmittedStudyPath(study_folder);
  fs::create_directories(study_folder);
  WriteFileAtomically(path, StudyFileYaml(file));
  WriteFileAtomically(
      (fs::path(study_folder) / "submitted.json").string(),
      nlohmann::json{{"config", config}, {"sets", sets}, {"threads_per_job", threads_per_job}, {"log_every", log_every}}
              .dump(1) +
          "\n");
  // A worker rebuilds its job from this file: it must give the very same addresses.
  GRAIN_CHECK(Addresses(BuildStageGraph(LoadStudy(path, {}), store, 100)) == Addresses(graph));
}

StudyFile LoadSubmittedStudy(const std::string& study_folder) {
  const std::string path = SubmittedStudyPath(study_folder);
  if (!fs::is_regular_file(path)) {
    throw UserError(study_folder +
                    ": not a study folder of a started run (it has no submitted.yaml; give "
                    "OUT/studies/NAME of a `grain run`)");
  }
  return LoadStudy(path, {});
}

SubmittedInvocation ReadSubmittedInvocation(const std::string& study_folder) {
  const std::string path = (fs::path(study_folder) / "submitted.json").string();
  SubmittedInvocation invocation;
  try {
    const nlohmann::json json = nlohmann::json::parse(ReadWholeFile(path));
    invocation.config = json.at("config").get<std::string>();
    invocation.sets = json.at("sets").get<std::vector<std::string>>();
    invocation.threads_per_job = json.at("threads_per_job").get<int>();
    invocation.log_every = json.at("log_every").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw UserError(path + ": not the record of a submission: " + e.what());
  }
  return invocation;
}

SubmittedStudy::SubmittedStudy(const std::string& study_folder)
    : file(LoadSubmittedStudy(study_folder)),
      invocation(ReadSubmittedInvocation(study_folder)),
      out(fs::absolute(fs::path(study_folder) / ".." / "..").lexically_normal().string()),
      store((fs::path(out) / "store").string()),
      graph(BuildStageGraph(file, store, invocation.log_every)) {}

int FinishStudy(const StudyFile& file, const StageGraph& graph, const Store& store, const std::string& out,
                const std::vector<std::string>& sets, StudyRecord record) {
  const fs::path study_folder = fs::path(out) / "studies" / file.study.name;
  fs::create_directories(study_folder);
  const std::string study_yaml = StudyFileYaml(file);
  record.study_yaml_hash = ContentHash({study_yaml});
  LinkDataset(study_folder, store, graph.Of(Stage::kDataset).front());
  RecordResults(file, graph, store, &record);
  // The study's config and its record together, after the stages: a run killed half-way
  // leaves the last finished run's pair (a report never shows old results under a new
  // config), and the record's hash of study.yaml tells a pair that two runs wrote apart.
  WriteFileAtomically((study_folder / "study.yaml").string(), study_yaml);
  std::string overrides;
  for (const std::string& set : sets) overrides += set + "\n";
  WriteFileAtomically((study_folder / "overrides.txt").string(), overrides);
  WriteFileAtomically((study_folder / "run.json").string(), StudyRecordJson(record, out));
  int exit_code = 0;
  // The report, the last stage: from the summaries just written.
  try {
    WriteStudyReport(study_folder.string(), DefaultWebAssets());
    std::printf("%s\n", (study_folder / "report.html").string().c_str());
  } catch (const UserError& e) {
    std::fprintf(stderr, "report: not written: %s\n", e.what());
    exit_code = 1;
  }
  std::printf("%s\n", (study_folder / "run.json").string().c_str());
  return exit_code;
}

std::vector<StageRecord> StoredStageRecords(const StageGraph& graph, const Store& store) {
  std::vector<StageRecord> records;
  for (Stage stage : graph.stages) {
    const std::vector<StageJob>& jobs = graph.Of(stage);
    StageRecord record;
    record.name = ToString(stage);
    record.jobs = static_cast<int>(jobs.size());
    for (const StageJob& job : jobs) {
      const std::string folder = JobFolder(store, job);
      record.paths.push_back(folder);
      if (!JobComplete(store, job)) {
        ++record.errors;
        continue;
      }
      ++(ReadSummaryHeader((fs::path(folder) / "summary.json").string()).ok() ? record.ok : record.failed);
      const double seconds = StoredJobSeconds(folder);
      if (std::isfinite(seconds)) record.seconds += seconds;
    }
    records.push_back(std::move(record));
  }
  return records;
}

int FinishSubmittedStudy(const std::string& study_folder) {
  const SubmittedStudy submitted(study_folder);
  const SubmittedInvocation& invocation = submitted.invocation;
  StudyRecord record;
  record.study = submitted.file.study.name;
  record.config = invocation.config;
  record.provenance = CurrentProvenance(invocation.threads_per_job, submitted.file.study.dataset.seed);
  record.stages = StoredStageRecords(submitted.graph, submitted.store);
  int errors = 0;
  for (const StageRecord& stage : record.stages) errors += stage.errors;
  const int code =
      FinishStudy(submitted.file, submitted.graph, submitted.store, submitted.out, invocation.sets, record);
  return errors > 0 ? 1 : code;
}

}  // namespace grain
