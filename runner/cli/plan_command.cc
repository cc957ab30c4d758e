// `grain plan`: one plan by hand, outside the store (the plan stage's RunPlan).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <memory>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/fields.h"
#include "formats/atomic_file.h"
#include "runner/cli/commands.h"
#include "runner/pipeline/plan_stages.h"
#include "runner/pipeline/study_file.h"

namespace grain {
namespace {

struct PlanFlags {
  PlanInputs inputs;
  std::string study, out, method = "cmaes", dynamics;
  std::vector<std::string> sets;
  long long seed = 1;  // read signed, so that -1 is refused rather than wrapped to 2^64 - 1
};

int RunPlanCommand(PlanFlags& f) {
  if (f.dynamics.empty() == f.inputs.checkpoint.empty()) {
    throw UserError("give the dynamics: --checkpoint MODEL.safetensors or --dynamics mpm");
  }
  if (!f.dynamics.empty() && f.dynamics != "mpm") {
    throw UserError("--dynamics " + f.dynamics + ": valid: mpm (or give --checkpoint for a GNS)");
  }
  f.inputs.mpm = f.dynamics == "mpm";
  for (double value : f.inputs.start) {
    if (!std::isfinite(value))
      throw UserError("--start: every via-point must be a finite number (got " + FormatNumber(value) + ")");
  }
  const StudyFile file = LoadStudy(f.study, f.sets);
  // The GNS rolled out as the study's plan stage does: the base model's rollout precision.
  if (file.has_sweep) {
    f.inputs.precision = file.sweep.points.front().config.model.rollout_precision;
    f.inputs.cup_contact = file.sweep.points.front().config.model.cup_contact;
  }
  PlannerConfig planner = file.planning.planner;
  planner.method = f.method;
  if (f.seed < 0) throw UserError("--seed " + std::to_string(f.seed) + ": give a seed >= 0");
  planner.seed = static_cast<uint64_t>(f.seed);
  std::string why;
  if (!planner.IsValid(&why)) throw UserError("--planner: " + why);
  std::error_code error;
  if (std::filesystem::exists(f.out, error) && !std::filesystem::is_empty(f.out, error)) {
    throw UserError("--out " + f.out + ": already exists; give a new folder");
  }
  PlanSummary summary;
  WriteFolderAtomically(f.out, [&](const std::string& folder) {
    summary = RunPlan(file.study, file.planning, planner, f.inputs, folder);
    WriteFileAtomically((std::filesystem::path(folder) / "summary.json").string(), SummaryJson(summary) + "\n");
  });
  // The numbers as the summary holds them (null where a rollout failed).
  const auto number = [](const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); };
  std::cout << f.out << "/summary.json: " << ToString(summary.header.status) << ", S_eps(target, initial state) "
            << nlohmann::json(summary.sinkhorn_initial_state) << ", initial trajectory "
            << number(summary.sinkhorn_initial_trajectory) << ", optimal " << number(summary.sinkhorn_optimal) << ", "
            << summary.rollouts << " rollouts" << std::endl;
  return summary.header.ok() ? 0 : 1;
}

}  // namespace

Command AddPlanCommand(CLI::App* app) {
  auto f = std::make_shared<PlanFlags>();
  CLI::App* plan = app->add_subcommand("plan", "plan one cup trajectory toward a target (CMA-ES, Ceres, NLopt)");
  plan->add_option("dataset", f->inputs.dataset, "dataset folder (its targets split and start state)")->required();
  plan->add_option("--study", f->study, "the study: scene, simulator and its planning section")->required();
  plan->add_option("--case", f->inputs.target_case, "the targets split's trajectory whose final sand is the target");
  plan->add_option("--target", f->inputs.target_file, "a target sand distribution instead, .npy [N, 3]");
  plan->add_option("--checkpoint", f->inputs.checkpoint, "plan through this GNS checkpoint");
  plan->add_option("--dynamics", f->dynamics, "mpm: plan through the simulator itself");
  plan->add_option("--planner", f->method,
                   "cmaes, ceres, nlopt:<ALGORITHM>, or by gradients through the GNS: lbfgs, adam, cmaes+lbfgs "
                   "(default cmaes)");
  plan->add_option("--seed", f->seed, "planner seed (default 1)");
  plan->add_option("--start", f->inputs.start,
                   "start from these scaled via-points (2 Q values: rotations / pi, then translations / 0.11) "
                   "instead of the fitted sinusoidal training trajectory")
      ->delimiter(',');
  plan->add_option("--set", f->sets, "override a study key: --set planning.planner.budget=100")
      ->type_name("KEY=VALUE")
      ->take_all();
  plan->add_option("--out", f->out, "a new folder for summary.json and the final sand")->required();
  return {plan, [f] { return RunPlanCommand(*f); }};
}

}  // namespace grain
