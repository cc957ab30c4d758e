#include "runner/run_command.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/store.h"
#include "models/mpm/simulator.h"
#include "reports/report.h"
#include "runner/baseline_stage.h"
#include "runner/commands.h"
#include "runner/config.h"
#include "runner/estimates.h"
#include "runner/executor.h"
#include "runner/model_stages.h"
#include "runner/provenance.h"
#include "runner/render_stages.h"
#include "runner/stages.h"
#include "runner/study_config.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kStages = {"simulate", "dataset", "baseline", "train",
                                          "evaluate", "plan",    "execute",  "render"};

// Checks across sections, and those that need the simulator: sizes that fit, a scene the sand
// can start in.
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

// The stage graph of a study: every job of every stage, known before anything runs (each
// job's hash follows from its config and its inputs' hashes).
struct StageGraph {
  std::vector<StageJob> simulate, dataset, baseline, train, evaluate, plan, execute, render;
  std::vector<std::pair<std::string, const std::vector<StageJob>*>> stages;  // in order, the present ones
};

// Builds the graph into `graph` (whose vectors `stages` points at).
void BuildStageGraph(const StudyFile& file, const Store& store, int log_every, StageGraph* graph) {
  const StudyConfig& study = file.study;
  const Sweep& sweep = file.sweep;
  StageGraph& g = *graph;
  g.simulate = SimulateJobs(study);
  g.dataset = {DatasetJob(study, g.simulate, store)};
  g.stages = {{"simulate", &g.simulate}, {"dataset", &g.dataset}};
  if (file.has_sweep) {
    // The baselines every model is measured against: once per dataset, from the base's C.
    g.baseline = {BaselineJob(study, sweep.points.front().config.model.C, g.dataset.front(), g.simulate, store)};
    g.train = TrainJobs(study, sweep, g.dataset.front(), store, log_every);
    g.evaluate = EvaluateJobs(study, sweep, g.train, g.dataset.front(), g.simulate, store);
    g.stages.emplace_back("baseline", &g.baseline);
    g.stages.emplace_back("train", &g.train);
    g.stages.emplace_back("evaluate", &g.evaluate);
  }
  if (file.has_planning) {
    g.plan = PlanJobs(study, file.planning, sweep, g.train, g.dataset.front(), store);
    g.execute = ExecuteJobs(study, file.planning, g.plan, store);
    g.stages.emplace_back("plan", &g.plan);
    g.stages.emplace_back("execute", &g.execute);
  }
  g.render = RenderJobs(g.evaluate, g.execute, store.StagePath("dataset", g.dataset.front().hash), store);
  if (!g.render.empty()) g.stages.emplace_back("render", &g.render);
}

// --out must be a folder this process can write: said at once, before any work.
void RequireWritableOut(const std::string& out) {
  std::error_code error;
  if (fs::exists(out, error) && !fs::is_directory(out, error)) {
    throw UserError("--out " + out + ": is a file; give a folder (it will hold store/ and studies/)");
  }
  fs::create_directories(fs::path(out) / "store", error);
  if (error) throw UserError("--out " + out + ": cannot create " + out + "/store: " + error.message());
  if (access((fs::path(out) / "store").c_str(), W_OK) != 0) {
    throw UserError("--out " + out + ": cannot write into it: " + std::strerror(errno));
  }
}

bool Forced(const RunRequest& request, const std::string& stage) {
  return std::find(request.force.begin(), request.force.end(), stage) != request.force.end();
}

// --dry-run: per stage, its jobs, how many the store holds, and the work left.
void PrintDryRun(const RunRequest& request, const StudyConfig& study, const StageGraph& graph, const Store& store,
                 int jobs) {
  std::printf("study %s: %s\n", study.name.c_str(), request.study_path.c_str());
  double wall = 0, core_seconds = 0;
  for (const auto& [stage, stage_jobs] : graph.stages) {
    int complete = 0;
    double remaining = 0;
    for (const StageJob& job : *stage_jobs) {
      if (store.IsComplete(job.stage, job.hash) && !Forced(request, stage)) {
        ++complete;
      } else {
        remaining += job.estimate_seconds;
      }
    }
    const double stage_wall = remaining / std::max<size_t>(1, std::min<size_t>(jobs, stage_jobs->size()));
    std::printf("  %-9s %3zu jobs, %3d in the store, about %.0f s of work left on %d jobs at once\n", stage.c_str(),
                stage_jobs->size(), complete, stage_wall, jobs);
    wall += stage_wall;
    core_seconds += remaining;
  }
  // Estimates are seconds on one core per job; a stage's jobs share the cores evenly.
  std::printf("  total     about %.2f hours of wall time on %d jobs at once, %.2f core-hours of work\n", wall / 3600,
              jobs, core_seconds / 3600);
}

// Runs the stages in order into the store and records what each did in `record`. Returns
// the exit code: 1 when a job could not be done (the stages after it are not run) or no
// usable dataset came out.
int RunStages(const RunRequest& request, const StageGraph& graph, const Store& store, int jobs, StudyRecord* record) {
  bool forcing = false;
  for (const auto& [stage, stage_jobs] : graph.stages) {
    ExecutorOptions options;
    options.jobs = jobs;
    options.threads = request.threads;
    // Forcing a stage forces the stages after it, which read its outputs.
    forcing = forcing || Forced(request, stage);
    options.force = forcing;
    options.progress_bar = isatty(fileno(stderr));
    const StageReport report = RunStage(stage, *stage_jobs, store, options);
    std::fprintf(stderr, "%s: %d jobs, %d already in the store, %d ok, %d failed, %d errors, %.1f s\n", stage.c_str(),
                 report.total, report.skipped, report.ok, report.failed, report.errors, report.seconds);
    for (const std::string& message : report.messages) std::fprintf(stderr, "  %s\n", message.c_str());
    StageRecord ran{stage, report.total, report.skipped, report.ok, report.failed, report.errors, report.seconds, {}};
    for (const StageJob& job : *stage_jobs) ran.paths.push_back(store.StagePath(job.stage, job.hash));
    record->stages.push_back(std::move(ran));
    if (report.errors > 0) return 1;                        // later stages need these outputs
    if (stage == "dataset" && report.failed > 0) return 1;  // no usable dataset
  }
  return 0;
}

// The study folder's link to the dataset it used, when the dataset is usable; relative, so
// that the out folder can be moved whole.
void LinkDataset(const fs::path& study_folder, const Store& store, const StageJob& dataset) {
  const fs::path link = study_folder / "dataset";
  std::error_code error;
  fs::remove(link, error);
  const fs::path summary = fs::path(store.StagePath("dataset", dataset.hash)) / "summary.json";
  if (fs::is_regular_file(summary) && ReadSummaryHeader(summary.string()).ok()) {
    fs::create_directory_symlink(fs::path("..") / ".." / "store" / "dataset" / dataset.hash, link, error);
  }
}

// The record's sweep and planning parts: the models by name with their train and evaluate
// folders, the baseline, the plans with their executions.
void RecordResults(const StudyFile& file, const StageGraph& graph, const Store& store, StudyRecord* record) {
  if (file.has_sweep) {
    record->has_sweep = true;
    record->sweep_mode = file.sweep.mode;
    record->sweep_axes = file.sweep.axis_keys;
    for (size_t p = 0; p < file.sweep.points.size(); ++p) {
      record->models.push_back({file.sweep.points[p].name, file.sweep.points[p].axes,
                                store.StagePath("train", graph.train[p].hash),
                                store.StagePath("evaluate", graph.evaluate[p].hash)});
    }
    record->baseline = store.StagePath("baseline", graph.baseline.front().hash);
  }
  if (file.has_planning) {
    record->has_planning = true;
    record->dynamics = ToString(file.planning.dynamics);
    for (size_t p = 0; p < graph.plan.size(); ++p) {
      record->plans.push_back({graph.plan[p].label, store.StagePath("plan", graph.plan[p].hash),
                               store.StagePath("execute", graph.execute[p].hash)});
    }
  }
}

}  // namespace

int RunStudy(const RunRequest& request) {
  for (const std::string& stage : request.force) {
    if (std::find(kStages.begin(), kStages.end(), stage) == kStages.end()) {
      throw UserError(
          "--force " + stage +
          ": unknown stage; valid stages: simulate, dataset, baseline, train, evaluate, plan, execute, render");
    }
  }
  const StudyFile file = LoadStudy(request.study_path, request.sets);
  ValidateStudy(file, request.study_path);
  if (!request.dry_run) RequireWritableOut(request.out);
  // Absolute here; run.json stores them relative to the out folder (formats/records.h).
  const Store store(fs::absolute(fs::path(request.out) / "store").string());
  StageGraph graph;
  BuildStageGraph(file, store, request.log_every, &graph);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs = request.jobs > 0 ? request.jobs : cores;
  if (request.dry_run) {
    PrintDryRun(request, file.study, graph, store, jobs);
    return 0;
  }

  const fs::path study_folder = fs::path(request.out) / "studies" / file.study.name;
  fs::create_directories(study_folder);
  StudyRecord record;
  record.study = file.study.name;
  record.config = request.study_path;
  const std::string study_yaml = StudyFileYaml(file);
  record.study_yaml_hash = ContentHash({study_yaml});
  record.provenance = CurrentProvenance(request.threads, file.study.dataset.seed);
  int exit_code = RunStages(request, graph, store, jobs, &record);
  LinkDataset(study_folder, store, graph.dataset.front());
  RecordResults(file, graph, store, &record);
  // The study's config and its record together, after the stages: a run killed half-way
  // leaves the last finished run's pair (a report never shows old results under a new
  // config), and the record's hash of study.yaml tells a pair that two runs wrote apart.
  WriteFileAtomically((study_folder / "study.yaml").string(), study_yaml);
  std::string overrides;
  for (const std::string& set : request.sets) overrides += set + "\n";
  WriteFileAtomically((study_folder / "overrides.txt").string(), overrides);
  WriteFileAtomically((study_folder / "run.json").string(), StudyRecordJson(record, request.out));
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

Command AddRunCommand(CLI::App* app) {
  auto request = std::make_shared<RunRequest>();
  CLI::App* run = app->add_subcommand(
      "run", "run a study: simulate, dataset, baseline, train, evaluate, plan, execute, render (cached stages)");
  run->add_option("study", request->study_path, "the study YAML, e.g. configs/smoke.yaml")->required();
  run->add_option("--out", request->out, "output folder holding store/ and studies/ (default out)");
  run->add_option("--jobs", request->jobs, "jobs at once (default: the number of cores)")->check(CLI::Range(1, 1024));
  run->add_option("--set", request->sets, "override a study key: --set simulator.dx=0.01")
      ->type_name("KEY=VALUE")
      ->take_all();
  run->add_flag("--dry-run", request->dry_run, "print the stage graph, what is stored and an estimate");
  run->add_option("--force", request->force,
                  "redo the jobs of this stage and the stages after it (simulate, dataset, baseline, train, evaluate, "
                  "plan, execute, render)");
  run->add_option("--log-every", request->log_every,
                  "train jobs write step, loss, rate, steps/s and ETA to job.log every N steps (default 100)")
      ->check(CLI::Range(1, 1 << 30));
  return {run, [request] {
            request->threads = ThreadCount();
            return RunStudy(*request);
          }};
}

}  // namespace grain
