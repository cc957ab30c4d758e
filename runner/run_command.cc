#include "runner/run_command.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/store.h"
#include "models/mpm/simulator.h"
#include "runner/config.h"
#include "runner/baseline_stage.h"
#include "runner/executor.h"
#include "runner/model_stages.h"
#include "reports/report.h"
#include "runner/render_stages.h"
#include "runner/provenance.h"
#include "runner/stages.h"
#include "runner/study_config.h"
#include <CLI/CLI.hpp>
#include "runner/commands.h"
#include "common/parallel.h"
#include <memory>

namespace grain {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kStages = {"simulate", "dataset", "baseline", "train", "evaluate", "plan", "execute", "render"};

// Checks that need the simulator: a scene the sand can start in.
void ValidateStudy(const StudyConfig& study, const std::string& path) {
  MpmScene scene;
  scene.scene = study.scene;
  const MpmSimulator simulator(study.simulator, scene);
  if (simulator.SampleSand().rows() == 0) {
    throw UserError(path + ": simulator.fill_height " + FormatNumber(study.simulator.fill_height) + " at dx " +
                    FormatNumber(study.simulator.dx) +
                    " gives no sand particles; raise fill_height or particles_per_cell");
  }
}

}  // namespace

int RunStudy(const RunRequest& request) {
  for (const std::string& stage : request.force) {
    if (std::find(kStages.begin(), kStages.end(), stage) == kStages.end()) {
      throw UserError("--force " + stage + ": unknown stage; valid stages: simulate, dataset, baseline, train, evaluate, plan, execute, render");
    }
  }
  const StudyFile file = LoadStudy(request.study_path, request.sets);
  const StudyConfig& study = file.study;
  const Sweep& sweep = file.sweep;
  const bool has_sweep = file.has_sweep;
  ValidateStudy(study, request.study_path);

  // Absolute here; run.json stores them relative to the out folder (formats/records.h).
  const Store store(fs::absolute(fs::path(request.out) / "store").string());
  const std::vector<StageJob> simulate = SimulateJobs(study);
  const std::vector<StageJob> dataset = {DatasetJob(study, simulate, store)};
  // The baselines every model is measured against: once per dataset, from the base's C.
  const std::vector<StageJob> baseline =
      has_sweep ? std::vector<StageJob>{BaselineJob(study, sweep.points.front().config.model.C, dataset.front(), simulate, store)}
                : std::vector<StageJob>{};
  const std::vector<StageJob> train = has_sweep ? TrainJobs(study, sweep, dataset.front(), store, request.log_every) : std::vector<StageJob>{};
  const std::vector<StageJob> evaluate =
      has_sweep ? EvaluateJobs(study, sweep, train, dataset.front(), simulate, store) : std::vector<StageJob>{};
  std::vector<std::pair<std::string, const std::vector<StageJob>*>> graph = {{"simulate", &simulate},
                                                                             {"dataset", &dataset}};
  if (has_sweep) {
    graph.emplace_back("baseline", &baseline);
    graph.emplace_back("train", &train);
    graph.emplace_back("evaluate", &evaluate);
  }
  const std::vector<StageJob> plan = file.has_planning
                                         ? PlanJobs(study, file.planning, sweep, train, dataset.front(), store)
                                         : std::vector<StageJob>{};
  const std::vector<StageJob> execute =
      file.has_planning ? ExecuteJobs(study, file.planning, plan, store) : std::vector<StageJob>{};
  if (file.has_planning) {
    graph.emplace_back("plan", &plan);
    graph.emplace_back("execute", &execute);
  }
  const std::vector<StageJob> render =
      RenderJobs(evaluate, execute, store.StagePath("dataset", dataset.front().hash), store);
  if (!render.empty()) graph.emplace_back("render", &render);

  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs = request.jobs > 0 ? request.jobs : cores;
  if (request.dry_run) {
    std::printf("study %s: %s\n", study.name.c_str(), request.study_path.c_str());
    double wall = 0, core_seconds = 0;
    for (const auto& [stage, stage_jobs] : graph) {
      int complete = 0;
      double remaining = 0;
      for (const StageJob& job : *stage_jobs) {
        const bool forced = std::find(request.force.begin(), request.force.end(), stage) != request.force.end();
        if (store.IsComplete(job.stage, job.hash) && !forced) {
          ++complete;
        } else {
          remaining += job.estimate_seconds;
        }
      }
      const double stage_wall = remaining / std::max<size_t>(1, std::min<size_t>(jobs, stage_jobs->size()));
      std::printf("  %-9s %3zu jobs, %3d in the store, about %.0f s of work left on %d jobs at once\n",
                  stage.c_str(), stage_jobs->size(), complete, stage_wall, jobs);
      wall += stage_wall;
      core_seconds += remaining;
    }
    // Estimates are seconds on one core per job; a stage's jobs share the cores evenly.
    std::printf("  total     about %.2f hours of wall time on %d jobs at once, %.2f core-hours of work\n", wall / 3600,
                jobs, core_seconds / 3600);
    return 0;
  }

  const fs::path study_folder = fs::path(request.out) / "studies" / study.name;
  fs::create_directories(study_folder);
  WriteFileAtomically((study_folder / "study.yaml").string(), StudyFileYaml(file));
  std::string overrides;
  for (const std::string& set : request.sets) overrides += set + "\n";
  WriteFileAtomically((study_folder / "overrides.txt").string(), overrides);

  int exit_code = 0;
  bool forcing = false;
  StudyRecord record;
  record.study = study.name;
  record.config = request.study_path;
  record.provenance = CurrentProvenance(request.threads, study.dataset.seed);
  for (const auto& [stage, stage_jobs] : graph) {
    ExecutorOptions options;
    options.jobs = jobs;
    options.threads = request.threads;
    // Forcing a stage forces the stages after it, which read its outputs.
    forcing = forcing || std::find(request.force.begin(), request.force.end(), stage) != request.force.end();
    options.force = forcing;
    options.progress_bar = isatty(fileno(stderr));
    const StageReport report = RunStage(stage, *stage_jobs, store, options);
    std::fprintf(stderr, "%s: %d jobs, %d already in the store, %d ok, %d failed, %d errors, %.1f s\n", stage.c_str(),
                 report.total, report.skipped, report.ok, report.failed, report.errors, report.seconds);
    for (const std::string& message : report.messages) std::fprintf(stderr, "  %s\n", message.c_str());
    StageRecord ran{stage, report.total, report.skipped, report.ok, report.failed, report.errors, report.seconds, {}};
    for (const StageJob& job : *stage_jobs) ran.paths.push_back(store.StagePath(job.stage, job.hash));
    record.stages.push_back(std::move(ran));
    if (report.errors > 0) {
      exit_code = 1;
      break;  // later stages need these outputs
    }
    if (stage == "dataset" && report.failed > 0) {
      exit_code = 1;  // no usable dataset
      break;
    }
  }
  // The dataset the study used, linked from its folder when there is one.
  const fs::path link = study_folder / "dataset";
  std::error_code error;
  fs::remove(link, error);
  const fs::path dataset_summary = fs::path(store.StagePath("dataset", dataset.front().hash)) / "summary.json";
  bool dataset_ok = false;
  if (fs::is_regular_file(dataset_summary)) {
    std::ifstream in(dataset_summary);
    dataset_ok = nlohmann::json::parse(in).value("status", "") == "ok";
  }
  if (dataset_ok) {
    // Relative, so that the out folder can be moved whole.
    fs::create_directory_symlink(fs::path("..") / ".." / "store" / "dataset" / dataset.front().hash, link, error);
  }
  // The sweep's models by name: their train and evaluate folders.
  if (has_sweep) {
    record.has_sweep = true;
    record.sweep_mode = sweep.mode;
    record.sweep_axes = sweep.axis_keys;
    for (size_t p = 0; p < sweep.points.size(); ++p) {
      record.models.push_back({sweep.points[p].name, sweep.points[p].axes, store.StagePath("train", train[p].hash),
                               store.StagePath("evaluate", evaluate[p].hash)});
    }
    record.baseline = store.StagePath("baseline", baseline.front().hash);
  }
  if (file.has_planning) {
    record.has_planning = true;
    record.dynamics = file.planning.dynamics;
    for (size_t p = 0; p < plan.size(); ++p) {
      record.plans.push_back({plan[p].label, store.StagePath("plan", plan[p].hash), store.StagePath("execute", execute[p].hash)});
    }
  }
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
