// The `grain` command line (CLI11). Bad input of any kind ends with a message on stderr
// and exit code 2 (docs/architecture.md, "Errors").
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "common/error.h"
#include "formats/atomic_file.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "runner/config.h"
#include "runner/metric_command.h"
#include "runner/model_commands.h"
#include "runner/plan_stages.h"
#include "reports/render.h"
#include "reports/compare.h"
#include "reports/report.h"
#include "formats/dataset.h"
#include "runner/run_command.h"
#include "runner/study_config.h"

namespace grain {
namespace {

constexpr int kUserErrorExit = 2;

std::string VersionText() {
  return std::string("grain ") + BuildVersion() + " (commit " + BuildCommit() + ", " +
         BuildType() + " build)";
}

struct ConfigFlags {
  std::string file;                // --config
  std::vector<std::string> sets;  // --set key=value, in order
};

void AddConfigFlags(CLI::App* command, ConfigFlags* flags) {
  command->add_option("--config", flags->file, "YAML config file (strict: unknown keys are errors)");
  command->add_option("--set", flags->sets, "override a config key: --set sinkhorn.blur=0.01")
      ->type_name("KEY=VALUE")
      ->take_all();
}

int Main(int argc, char** argv) {
  CLI::App app{"grain: batch experiment runner and benchmark harness for learned granular "
               "manipulation"};
  app.set_version_flag("--version", VersionText(), "print version, git commit and build type");
  app.require_subcommand(1);
  app.fallthrough();
  int threads = 0;
  app.add_option("--threads", threads,
                 "threads for parallel kernels (default: OMP_NUM_THREADS, else all cores)")
      ->check(CLI::Range(1, 1024));

  // grain metric
  CLI::App* metric = app.add_subcommand("metric", "distance between two point clouds (.npy [N,3])");
  MetricRequest request;
  ConfigFlags metric_flags;
  std::string blur, scaling, p;
  bool no_debias = false;
  metric->add_option("metric", request.metric, "sinkhorn, w2 or chamfer")->required();
  metric->add_option("a", request.path_a, "first cloud, .npy float32/float64 [N,3]")->required();
  metric->add_option("b", request.path_b, "second cloud, .npy float32/float64 [M,3]")->required();
  metric->add_option("--blur", blur, "sinkhorn: final blur in metres (default 0.05)");
  metric->add_option("--scaling", scaling, "sinkhorn: epsilon-scaling ratio in (0,1) (default 0.5)");
  metric->add_option("--p", p, "sinkhorn: ground cost exponent, 1 or 2 (default 2)");
  metric->add_flag("--no-debias", no_debias, "sinkhorn: entropic OT cost without debiasing");
  metric->add_option("--gradient", request.gradient_path,
                     "sinkhorn: write d value / d a as .npy [N,3] to this file");
  metric->add_option("--weights-a", request.weights_a_path,
                     "sinkhorn, chamfer: weights of a, .npy [N] (default uniform)");
  metric->add_option("--weights-b", request.weights_b_path,
                     "sinkhorn, chamfer: weights of b, .npy [M] (default uniform)");
  AddConfigFlags(metric, &metric_flags);

  // grain config
  CLI::App* config = app.add_subcommand("config", "print a resolved config as YAML");
  std::string schema, output;
  ConfigFlags config_flags;
  config->add_option("schema", schema, "which config: metric or study")->required();
  config->add_option("-o,--output", output, "write to this file instead of stdout");
  AddConfigFlags(config, &config_flags);

  // grain run
  CLI::App* run = app.add_subcommand("run", "run a study: simulate, dataset, baseline, train, evaluate, plan, execute, render (cached stages)");
  RunRequest run_request;
  run->add_option("study", run_request.study_path, "the study YAML, e.g. configs/smoke.yaml")->required();
  run->add_option("--out", run_request.out, "output folder holding store/ and studies/ (default out)");
  run->add_option("--jobs", run_request.jobs, "jobs at once (default: the number of cores)")
      ->check(CLI::Range(1, 1024));
  run->add_option("--set", run_request.sets, "override a study key: --set simulator.dx=0.01")
      ->type_name("KEY=VALUE")
      ->take_all();
  run->add_flag("--dry-run", run_request.dry_run, "print the stage graph, what is stored and an estimate");
  run->add_option("--force", run_request.force, "redo the jobs of this stage (simulate, dataset, baseline, train, evaluate, plan, execute, render)");
  run->add_option("--log-every", run_request.log_every,
                  "train jobs write step, loss, rate, steps/s and ETA to job.log every N steps (default 100)")
      ->check(CLI::Range(1, 1 << 30));

  // grain train / rollout / evaluate: one learned-model stage by hand.
  ModelCommandRequest model_request;
  CLI::App* train = app.add_subcommand("train", "train one GNS on a dataset folder (outside the store)");
  train->add_option("dataset", model_request.dataset, "dataset folder (train.h5, valid.h5, metadata.json)")->required();
  train->add_option("--config", model_request.config, "model point YAML with model: and train: sections");
  train->add_option("--set", model_request.sets, "override a key of --config: --set model.K=4")
      ->type_name("KEY=VALUE")
      ->take_all();
  train->add_option("--study", model_request.study, "take the model from this study's sweep (with --point)");
  train->add_option("--point", model_request.point, "the sweep point's name, e.g. base or K=4");
  train->add_option("--out", model_request.out, "folder for model.safetensors and summary.json")->required();
  train->add_option("--log-every", model_request.log_every, "a progress line on stderr every N steps (default 100)")
      ->check(CLI::Range(1, 1 << 30));
  CLI::App* rollout = app.add_subcommand("rollout", "roll a checkpoint out along one dataset trajectory");
  rollout->add_option("checkpoint", model_request.checkpoint, "model.safetensors")->required();
  rollout->add_option("dataset", model_request.dataset, "dataset folder")->required();
  rollout->add_option("--split", model_request.split, "train, valid, test or targets (default test)");
  rollout->add_option("--index", model_request.index, "trajectory of the split (default 0)");
  rollout->add_option("--config", model_request.config, "check the checkpoint is this model point");
  rollout->add_option("--out", model_request.out, "the rollout as a one-trajectory .h5 split")->required();
  CLI::App* evaluate = app.add_subcommand("evaluate", "evaluate a checkpoint on a dataset's valid and test splits");
  evaluate->add_option("checkpoint", model_request.checkpoint, "model.safetensors")->required();
  evaluate->add_option("dataset", model_request.dataset, "dataset folder")->required();
  evaluate->add_option("--config", model_request.config, "check the checkpoint is this model point");
  evaluate->add_option("--study", model_request.study, "the study whose cup counts leakage (default: the paper's)");
  evaluate->add_option("--out", model_request.out, "folder for summary.json and the rollouts")->required();

  // grain plan: one plan by hand.
  CLI::App* plan = app.add_subcommand("plan", "plan one cup trajectory toward a target (CMA-ES, NLopt)");
  PlanInputs plan_inputs;
  std::string plan_study, plan_out, plan_method = "cmaes", plan_dynamics;
  std::vector<std::string> plan_sets;
  uint64_t plan_seed = 1;
  plan->add_option("dataset", plan_inputs.dataset, "dataset folder (its targets split and start state)")->required();
  plan->add_option("--study", plan_study, "the study: scene, simulator and its planning section")->required();
  plan->add_option("--case", plan_inputs.target_case, "the targets split's trajectory whose final sand is the target");
  plan->add_option("--target", plan_inputs.target_file, "a target sand distribution instead, .npy [N, 3]");
  plan->add_option("--checkpoint", plan_inputs.checkpoint, "plan through this GNS checkpoint");
  plan->add_option("--dynamics", plan_dynamics, "mpm: plan through the simulator itself");
  plan->add_option("--planner", plan_method, "cmaes or nlopt:<ALGORITHM> (default cmaes)");
  plan->add_option("--seed", plan_seed, "planner seed (default 1)");
  plan->add_option("--start", plan_inputs.start,
                   "start from these scaled via-points (2 Q values: rotations / pi, then translations / 0.11) "
                   "instead of the fitted sinusoidal training trajectory")
      ->delimiter(',');
  plan->add_option("--set", plan_sets, "override a study key: --set planning.planner.budget=100")
      ->type_name("KEY=VALUE")
      ->take_all();
  plan->add_option("--out", plan_out, "a new folder for summary.json and the final sand")->required();

  // grain render: one frame of a split or rollout file as a PNG.
  CLI::App* render = app.add_subcommand("render", "render one frame of a dataset split or rollout (.h5) as a PNG");
  std::string render_input, render_view = "front", render_out;
  int render_index = 0, render_frame = -1, render_width = 800, render_height = 600;
  render->add_option("input", render_input, "a split or rollout file (.h5), or a dataset folder (its test.h5)")->required();
  render->add_option("--index", render_index, "trajectory in the file (default 0)");
  render->add_option("--frame", render_frame, "frame (default the last)");
  render->add_option("--view", render_view, "front or top (default front)");
  render->add_option("--width", render_width, "pixels (default 800)")->check(CLI::Range(16, 8192));
  render->add_option("--height", render_height, "pixels (default 600)")->check(CLI::Range(16, 8192));
  render->add_option("--out", render_out, "the PNG to write")->required();

  // grain report: the study's HTML report.
  CLI::App* report = app.add_subcommand("report", "write STUDY_DIR/report.html from a study's run");
  std::string report_folder;
  report->add_option("study", report_folder, "a study folder, out/studies/<name>")->required();

  // grain compare: two studies' metrics, for CI.
  CLI::App* compare = app.add_subcommand("compare", "compare two studies' metrics; exit 1 on a regression");
  std::string compare_base, compare_new, compare_tolerance, compare_out;
  compare->add_option("base", compare_base, "the baseline study folder")->required();
  compare->add_option("new", compare_new, "the new study folder")->required();
  compare->add_option("--tolerance", compare_tolerance, "YAML: metric name or prefix -> relative tolerance (default 0.1)");
  compare->add_option("--out", compare_out, "folder for compare.html")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Name an unknown command rather than CLI11's "A subcommand is required".
    for (int i = 1; i < argc; ++i) {
      const std::string word = argv[i];
      if (word == "--threads") {
        ++i;
        continue;
      }
      if (word.empty() || word[0] == '-') continue;
      if (app.get_subcommands([&](CLI::App* c) { return c->get_name() == word; }).empty()) {
        std::cerr << "grain: error: unknown command '" << word
                  << "'; valid commands: run, train, rollout, evaluate, plan, render, report, compare, metric, config (see grain --help)" << std::endl;
        return kUserErrorExit;
      }
      break;
    }
    app.exit(e);
    return kUserErrorExit;
  }

  try {
    if (threads > 0) SetThreadCount(threads);
    if (metric->parsed()) {
      // Flags are overrides like --set, so they are checked and reported the same way.
      std::vector<std::string> sets = metric_flags.sets;
      if (metric->count("--blur") > 0) sets.push_back("sinkhorn.blur=" + blur);
      if (metric->count("--scaling") > 0) sets.push_back("sinkhorn.scaling=" + scaling);
      if (metric->count("--p") > 0) sets.push_back("sinkhorn.p=" + p);
      if (no_debias) sets.push_back("sinkhorn.debias=false");
      request.config = LoadConfig<MetricConfig>(metric_flags.file, sets);
      std::cout << RunMetric(request) << std::endl;
      if (!std::cout) throw UserError("cannot write the result to standard output");
      return 0;
    }
    if (plan->parsed()) {
      if (plan_dynamics.empty() == plan_inputs.checkpoint.empty()) {
        throw UserError("give the dynamics: --checkpoint MODEL.safetensors or --dynamics mpm");
      }
      if (!plan_dynamics.empty() && plan_dynamics != "mpm") {
        throw UserError("--dynamics " + plan_dynamics + ": valid: mpm (or give --checkpoint for a GNS)");
      }
      plan_inputs.mpm = plan_dynamics == "mpm";
      const StudyFile file = LoadStudy(plan_study, plan_sets);
      PlannerConfig planner = file.planning.planner;
      planner.method = plan_method;
      planner.seed = plan_seed;
      std::string why;
      if (!planner.IsValid(&why)) throw UserError("--planner: " + why);
      std::error_code error;
      if (std::filesystem::exists(plan_out, error) && !std::filesystem::is_empty(plan_out, error)) {
        throw UserError("--out " + plan_out + ": already exists; give a new folder");
      }
      std::filesystem::create_directories(plan_out);
      const std::string text = RunPlan(file.study, file.planning, planner, plan_inputs, plan_out);
      WriteFileAtomically((std::filesystem::path(plan_out) / "summary.json").string(), text + "\n");
      const auto summary = nlohmann::json::parse(text);
      std::cout << plan_out << "/summary.json: " << summary["status"].get<std::string>()
                << ", S_eps(target, initial state) " << summary["sinkhorn_initial_state"]
                << ", initial trajectory " << summary["sinkhorn_initial_trajectory"] << ", optimal "
                << summary["sinkhorn_optimal"] << ", " << summary["rollouts"] << " rollouts" << std::endl;
      return summary["status"] == "ok" ? 0 : 1;
    }
    if (compare->parsed()) try {
      const std::map<std::string, double> tolerances =
          compare_tolerance.empty() ? std::map<std::string, double>{} : ReadTolerances(compare_tolerance);
      const Comparison result = CompareStudies(compare_base, compare_new, tolerances, compare_out);
      int changed = 0;
      for (const MetricChange& m : result.metrics) changed += m.relative != 0 || m.missing;
      std::cout << result.metrics.size() << " metrics, " << changed << " changed, " << result.regressions.size()
                << " worse than their tolerance; " << (std::filesystem::path(compare_out) / "compare.html").string()
                << std::endl;
      for (const std::string& name : result.regressions) std::cout << "regression: " << name << std::endl;
      return result.regressions.empty() ? 0 : 1;
    } catch (const UserError&) {
      throw;  // exit 2 below
    } catch (const std::exception& e) {
      // Not 1: CI reads 1 as "a metric regressed".
      std::cerr << "grain: internal error: " << e.what() << std::endl;
      return 3;
    }
    if (report->parsed()) {
      WriteStudyReport(report_folder, DefaultWebAssets());
      std::cout << (std::filesystem::path(report_folder) / "report.html").string() << std::endl;
      return 0;
    }
    if (render->parsed()) {
      if (render_view != "front" && render_view != "top") {
        throw UserError("--view " + render_view + ": valid: front, top");
      }
      // A dataset folder means its test split.
      if (std::filesystem::is_directory(render_input)) render_input = (std::filesystem::path(render_input) / "test.h5").string();
      if (!std::filesystem::is_regular_file(render_input)) throw UserError(render_input + ": no such split or rollout file");
      const std::vector<Trajectory> split = ReadSplit(render_input);
      if (render_index < 0 || render_index >= static_cast<int>(split.size())) {
        throw UserError("--index " + std::to_string(render_index) + ": " + render_input + " has " +
                        std::to_string(split.size()) + " trajectories");
      }
      const Trajectory& t = split[render_index];
      const int frames = static_cast<int>(t.position.size());
      if (frames == 0) throw UserError(render_input + ": trajectory " + std::to_string(render_index) + " has no frames");
      const int frame = render_frame < 0 ? frames - 1 : render_frame;
      if (frame >= frames) {
        throw UserError("--frame " + std::to_string(frame) + ": the trajectory has " + std::to_string(frames) +
                        " frames (valid: 0.." + std::to_string(frames - 1) + ")");
      }
      RenderOptions options;
      options.width = render_width;
      options.height = render_height;
      const Image image = RenderFrame(t, frame, render_view == "front" ? View::kFront : View::kTop, options);
      WritePng(render_out, image);
      std::cout << render_out << ": frame " << frame << " of " << frames << ", " << t.particle_type.size()
                << " particles, " << render_view << " view" << std::endl;
      return 0;
    }
    if (train->parsed()) return RunTrainCommand(model_request);
    if (rollout->parsed()) return RunRolloutCommand(model_request);
    if (evaluate->parsed()) return RunEvaluateCommand(model_request);
    if (run->parsed()) {
      run_request.threads = ThreadCount();
      return RunStudy(run_request);
    }
    if (config->parsed()) {
      std::string text;
      if (schema == "metric") {
        text = ConfigToYaml(LoadConfig<MetricConfig>(config_flags.file, config_flags.sets));
      } else if (schema == "study") {
        text = StudyFileYaml(LoadStudy(config_flags.file, config_flags.sets));
      } else {
        throw UserError("unknown config schema '" + schema + "'; valid: metric, study");
      }
      if (output.empty()) {
        std::cout << text << std::flush;
        if (!std::cout) throw UserError("cannot write the config to standard output");
      } else {
        WriteFileAtomically(output, text);
      }
      return 0;
    }
  } catch (const UserError& e) {
    std::cerr << "grain: error: " << e.what() << std::endl;
    return kUserErrorExit;
  } catch (const std::exception& e) {
    // Not the user's input: a resource or library failure. Say so, without a stack trace.
    std::cerr << "grain: internal error: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace grain

int main(int argc, char** argv) {
  grain::RetainFreedMemory();
  return grain::Main(argc, argv);
}
