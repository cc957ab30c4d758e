#include "runner/pipeline/plan_stages.h"

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "formats/npy.h"
#include "models/gns/checkpoint.h"
#include "models/gns/evaluate.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/model_stages.h"
#include "runner/pipeline/provenance.h"
#include "scene/trajectory.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

std::vector<PoseRecord> PoseRecords(const std::vector<CupPose>& poses) {
  std::vector<PoseRecord> out;
  for (const CupPose& p : poses) out.push_back({p.rotation, p.translation});
  return out;
}

std::vector<CupPose> CupPoses(const std::vector<PoseRecord>& records) {
  std::vector<CupPose> poses;
  for (const PoseRecord& p : records) poses.push_back({p[0], p[1]});
  return poses;
}

// The paper's start (Sec. IV-C): one of the sinusoidal training trajectories, here the
// first of the study's, regenerated from its seed over the planning horizon.
std::vector<CupPose> InitialTrajectory(const StudyConfig& study, int horizon) {
  for (const TrajectorySpec& spec : AssignTrajectories(study.dataset)) {
    if (spec.split == "train" && spec.family == TrajectoryFamily::kSinusoidal) {
      return MakeTrajectory(spec.family, horizon + 1, spec.seed, study.scene.limits).poses;
    }
  }
  return MakeTrajectory(TrajectoryFamily::kSinusoidal, horizon + 1, study.dataset.seed, study.scene.limits).poses;
}

}  // namespace

bool PlanningSection::IsValid(std::string* why) const {
  if (!FieldsValid(*this, why)) return false;
  for (const std::string& method : Planners()) {
    PlannerConfig p = planner;
    p.method = method;
    std::string inner;
    if (!p.IsValid(&inner)) {
      if (why) *why = "planners: " + inner;
      return false;
    }
  }
  if (Planners().empty()) {
    if (why) *why = "planners is empty; e.g. cmaes or cmaes,nlopt:LN_BOBYQA";
    return false;
  }
  for (const std::string& method : Planners()) {
    if (dynamics == PlanningDynamics::kMpm && UsesGradients(PlannerMethodFromString(method))) {
      if (why)
        *why = "planners: " + method + " plans by gradients and the MPM dynamics has none (dynamics: gns, or " +
               "cmaes, ceres, nlopt:<ALGORITHM>)";
      return false;
    }
  }
  return true;
}

std::vector<std::string> PlanningSection::Planners() const {
  std::vector<std::string> out;
  std::stringstream in(planners);
  for (std::string item; std::getline(in, item, ',');) {
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

namespace {

// The recorded trajectory a plan starts from: the targets split's case (whose last frame is
// the target), or with a target file the first target or training trajectory.
Trajectory ReferenceTrajectory(const PlanInputs& inputs) {
  const std::vector<Trajectory> targets = ReadDatasetSplit(inputs.dataset, "targets");
  if (targets.empty() && inputs.target_file.empty()) throw UserError(inputs.dataset + ": the targets split is empty");
  if (inputs.target_file.empty() &&
      (inputs.target_case < 0 || inputs.target_case >= static_cast<int>(targets.size()))) {
    throw UserError("case " + std::to_string(inputs.target_case) + ": the targets split has " +
                    std::to_string(targets.size()) + " trajectories");
  }
  if (!targets.empty()) return targets[inputs.target_file.empty() ? inputs.target_case : 0];
  const std::vector<Trajectory> train = ReadDatasetSplit(inputs.dataset, "train");
  if (train.empty()) throw UserError(inputs.dataset + ": the dataset has no trajectory to start from");
  return train.front();
}

// The dynamics a plan rolls out: the MPM, or the checkpoint's GNS from `reference`'s first
// frame (*precision: its rollouts' products).
std::unique_ptr<Dynamics> PlanDynamics(const StudyConfig& study, const PlanningSection& planning,
                                       const PlannerConfig& planner, const PlanInputs& inputs,
                                       const Trajectory& reference, std::string* precision) {
  if (inputs.mpm) return MakeMpmDynamics(study.simulator, StudyScene(study));
  RequireReadableFile(inputs.checkpoint, "a GNS checkpoint");
  LoadedCheckpoint loaded = LoadCheckpoint(inputs.checkpoint);
  RequireSameCup(loaded, study.scene.cup, inputs.checkpoint, "the study's scene");
  loaded.model.precision = RolloutPrecisionFor(loaded.config, inputs.precision);
  loaded.model.cup_contact = inputs.cup_contact;
  *precision = ToString(loaded.model.precision);
  if (planning.problem.horizon <= loaded.config.C) {
    throw UserError("planning.problem.horizon " + std::to_string(planning.problem.horizon) +
                    " is not longer than the model's history C = " + std::to_string(loaded.config.C));
  }
  // The start: the sand at rest in the cup, the first frame of a recorded trajectory.
  GnsArithmetic arithmetic;
  arithmetic.checkpoint_every = planner.checkpoint_every;
  return MakeGnsDynamics(loaded.model, reference.position.front(), reference.particle_type, study.scene.cup,
                         arithmetic);
}

// The decision vector a plan starts from: --start as given, or the study's initial
// trajectory fitted by via-points.
Eigen::VectorXd StartingPoint(const StudyConfig& study, const PlanningSection& planning, const PlanInputs& inputs,
                              const PlanningProblem& problem) {
  if (inputs.start.empty()) return FitViaPoints(problem, InitialTrajectory(study, planning.problem.horizon));
  if (static_cast<int>(inputs.start.size()) != problem.dimension()) {
    throw UserError("--start has " + std::to_string(inputs.start.size()) + " values; the problem has " +
                    std::to_string(problem.dimension()) +
                    " (via_points rotations / rotation_scale, then translations"
                    " / translation_scale)");
  }
  // Within the box of the decision vector (issue 37: --start 1e300 was clamped into it
  // without a word).
  const Eigen::VectorXd lower = problem.Lower(), upper = problem.Upper();
  for (int i = 0; i < problem.dimension(); ++i) {
    const double v = inputs.start[static_cast<size_t>(i)];
    if (!(v >= lower(i) && v <= upper(i))) {
      throw UserError("--start value " + std::to_string(i + 1) + " is " + FormatNumber(v) +
                      "; valid: " + FormatNumber(lower(i)) + " to " + FormatNumber(upper(i)) +
                      " (max_rotation / rotation_scale, " + "then max_translation / translation_scale)");
    }
  }
  return Eigen::Map<const Eigen::VectorXd>(inputs.start.data(), problem.dimension());
}

// `gradients`: the planner's records carry its gradients and rollout-equivalents (issue 36).
std::vector<PlanSummary::Step> History(const std::vector<SearchRecord>& records, bool gradients) {
  std::vector<PlanSummary::Step> history;
  for (const SearchRecord& r : records) {
    // best_so_far is infinite while no rollout is feasible: null in the summary.
    history.push_back({r.iteration, r.best, r.median,
                       std::isfinite(r.best_so_far) ? std::optional<double>(r.best_so_far) : std::nullopt, r.sigma,
                       r.condition, r.evaluations, r.seconds});
    if (gradients) {
      history.back().gradients = r.gradients;
      history.back().equivalents = r.equivalents > 0 ? r.equivalents : static_cast<double>(r.evaluations);
    }
  }
  return history;
}

}  // namespace

PlanSummary RunPlan(const StudyConfig& study, const PlanningSection& planning, const PlannerConfig& planner,
                    const PlanInputs& inputs, const std::string& folder) {
  const Trajectory reference = ReferenceTrajectory(inputs);
  std::string precision;  // of the GNS rollouts' products
  const std::unique_ptr<Dynamics> dynamics = PlanDynamics(study, planning, planner, inputs, reference, &precision);
  const Positionsd initial_sand = dynamics->InitialSand();
  const Positionsd target = inputs.target_file.empty() ? SandOf(reference.position.back(), reference.particle_type)
                                                       : ReadPositions(inputs.target_file);
  if (target.rows() != initial_sand.rows()) {
    throw UserError((inputs.target_file.empty() ? std::string("the target") : inputs.target_file) + " has " +
                    std::to_string(target.rows()) + " sand particles; the scene has " +
                    std::to_string(initial_sand.rows()) + " (a target must be a distribution of the same sand)");
  }
  const PlanningProblem problem(planning.problem, target, dynamics.get());
  RequireDynamicsFor(planner, problem);  // before the start's rollout
  const Eigen::VectorXd z0 = problem.RepairRateLimits(StartingPoint(study, planning, inputs, problem));
  Positionsd initial_final, optimal_final;
  const PlanCost initial_cost = problem.Evaluate(z0, &initial_final);
  const PlanResult result = Plan(problem, z0, planner, &initial_cost);
  PlanCost optimal_cost = PlanCost::Failed();
  if (result.feasible) {
    optimal_cost = result.z == z0 ? initial_cost : problem.Evaluate(result.z, &optimal_final);
    if (result.z == z0) optimal_final = initial_final;
  }

  WritePositions((fs::path(folder) / "target.npy").string(), target);
  if (initial_final.rows() > 0) WritePositions((fs::path(folder) / "final_initial.npy").string(), initial_final);
  if (optimal_final.rows() > 0) WritePositions((fs::path(folder) / "final_optimal.npy").string(), optimal_final);
  PlanSummary summary;
  summary.header = {"plan",
                    result.feasible && optimal_cost.ok && result.error.empty() ? JobStatus::kOk : JobStatus::kFailed,
                    !result.error.empty() ? result.error
                    : result.feasible     ? (optimal_cost.ok ? "" : "the optimal trajectory's rollout failed")
                                          : "no rollout succeeded"};
  summary.target_case = inputs.target_file.empty() ? nlohmann::json(inputs.target_case).dump()
                                                   : nlohmann::json(inputs.target_file).dump();
  summary.seed = planner.seed;
  summary.planner = planner.method;
  summary.dynamics = dynamics->Name();
  summary.checkpoint = inputs.mpm ? "" : fs::absolute(inputs.checkpoint).string();
  if (!inputs.mpm) {
    summary.precision = precision;
    summary.bf16_kernel = Bf16KernelOf(precision);
    summary.cup_contact = ToString(inputs.cup_contact);
  }
  // Table I's columns (paper Sec. IV-E), S_eps with the problem's settings.
  const auto if_ok = [](bool ok, double v) { return ok ? std::optional<double>(v) : std::nullopt; };
  summary.sinkhorn_initial_state = problem.SinkhornTo(initial_sand);
  summary.sinkhorn_initial_trajectory = if_ok(initial_cost.ok, initial_cost.sinkhorn);
  summary.sinkhorn_optimal = if_ok(optimal_cost.ok, optimal_cost.sinkhorn);
  summary.J_initial = if_ok(initial_cost.ok, initial_cost.J);
  summary.J_optimal = if_ok(optimal_cost.ok, optimal_cost.J);
  // The planner's rollouts (the start's included) and the optimum's, rolled out again for
  // its final sand.
  summary.rollouts = result.rollouts + (result.feasible && !(result.z == z0) ? 1 : 0);
  const bool by_gradients = UsesGradients(PlannerMethodFromString(planner.method));
  if (by_gradients) {
    summary.gradients = result.gradients;
    summary.rollout_equivalents =
        result.rollout_equivalents + (summary.rollouts > result.rollouts ? 1.0 : 0.0);  // the optimum's final rollout
  }
  summary.seconds = result.seconds;
  summary.stop = result.stop;
  summary.z.assign(result.z.data(), result.z.data() + result.z.size());
  summary.z_initial.assign(z0.data(), z0.data() + z0.size());
  if (result.feasible) {
    summary.via_points = PoseRecords(problem.ViaPoints(result.z));
    summary.dense = PoseRecords(problem.Dense(result.z));
  }
  summary.dense_initial = PoseRecords(problem.Dense(z0));
  summary.history = History(result.history, by_gradients);
  summary.problem = ConfigToYaml(planning.problem);
  summary.planner_config = HashedConfigText(planner);  // the options its method reads
  summary.provenance = CurrentProvenance(ThreadCount(), planner.seed);
  return summary;
}

ExecuteSummary ExecutePlan(const StudyConfig& study, const PlanningSection& planning, const std::string& plan_folder,
                           const std::string& folder) {
  const std::optional<PlanSummary> plan = ReadPlanSummary(plan_folder);
  if (!plan) throw UserError(plan_folder + ": the plan this job executes is not stored");
  ExecuteSummary summary;
  summary.plan = plan_folder;
  if (!plan->header.ok()) {
    summary.header = {"execute", JobStatus::kFailed, "planning failed: " + plan->header.reason};
    summary.executed = false;
    return summary;
  }
  const Positionsd target = ReadPositions((fs::path(plan_folder) / "target.npy").string());
  const std::unique_ptr<Dynamics> mpm = MakeMpmDynamics(study.simulator, StudyScene(study));
  const auto start = std::chrono::steady_clock::now();
  const Positionsd optimal = mpm->FinalSand(CupPoses(plan->dense));
  const Positionsd initial = mpm->FinalSand(CupPoses(plan->dense_initial));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  summary.header = {"execute", optimal.rows() > 0 ? JobStatus::kOk : JobStatus::kFailed,
                    optimal.rows() > 0 ? "" : "the simulator failed on the optimal trajectory"};
  const SinkhornOptions& options = planning.problem.sinkhorn;
  if (optimal.rows() > 0) summary.sinkhorn_executed_optimal = SinkhornDivergence(target, optimal, options).value;
  if (initial.rows() > 0) summary.sinkhorn_executed_initial = SinkhornDivergence(target, initial, options).value;
  summary.sinkhorn_predicted_optimal = plan->sinkhorn_optimal;
  summary.seconds = seconds;
  if (optimal.rows() > 0) WritePositions((fs::path(folder) / "final_executed.npy").string(), optimal);
  summary.provenance = CurrentProvenance(ThreadCount(), 0);
  return summary;
}

std::vector<StageJob> PlanJobs(const StudyConfig& study, const PlanningSection& planning, const Sweep& sweep,
                               const std::vector<StageJob>& train, const StageJob& dataset, const Store& store) {
  std::vector<StageJob> jobs;
  const int cases = planning.cases > 0 ? std::min(planning.cases, study.dataset.targets) : study.dataset.targets;
  const bool mpm = planning.dynamics == PlanningDynamics::kMpm;
  GRAIN_CHECK(mpm || !train.empty());
  // The dynamics: the sweep's base model, or the simulator's config.
  const std::string dynamics_key =
      mpm ? "mpm " + HashedConfigText(study.scene) + HashedConfigText(study.simulator) : "gns " + train.front().hash;
  const RolloutPrecision rollout_precision =
      mpm ? RolloutPrecision::kModel : sweep.points.front().config.model.rollout_precision;
  const CupContact cup_contact = mpm ? CupContact::kNone : sweep.points.front().config.model.cup_contact;
  const std::string precision_key =
      (rollout_precision == RolloutPrecision::kModel ? "" : RolloutPrecisionKey(rollout_precision)) +
      (cup_contact == CupContact::kNone ? "" : " cup_contact " + ToString(cup_contact));
  const std::string train_folder = mpm ? "" : JobFolder(store, train.front());
  const std::string dataset_folder = JobFolder(store, dataset);
  // One rollout on one core: the base GNS per frame, or the MPM (settling included).
  const StudySize size = SizeOf(study);
  const double rollout_seconds =
      mpm ? MpmSeconds(size.sand, size.substeps_per_frame,
                       static_cast<double>(study.simulator.settle_frames) + planning.problem.horizon + 1)
          : (planning.problem.horizon + 1) * ForwardSeconds(sweep.points.front().config.model, size.particles());
  for (int c = 0; c < cases; ++c) {
    for (const std::string& method : planning.Planners()) {
      for (int seed = 1; seed <= planning.seeds; ++seed) {
        PlannerConfig planner = planning.planner;
        planner.method = method;
        planner.seed = static_cast<uint64_t>(seed);
        StageJob job;
        job.stage = Stage::kPlan;
        job.hash =
            ContentHash({"plan", HashedConfigText(planning.problem), HashedConfigText(planner), std::to_string(c),
                         dataset.hash, dynamics_key + precision_key, std::to_string(kStoreSchemaVersion)});
        job.label = "case " + std::to_string(c) + " " + method + " seed " + std::to_string(seed);
        job.estimate_seconds = rollout_seconds * planner.budget;
        job.inputs = {InputOf(dataset)};
        if (!mpm) job.inputs.push_back(InputOf(train.front()));
        job.run = [=](const std::string& folder) {
          PlanInputs inputs;
          inputs.dataset = dataset_folder;
          inputs.target_case = c;
          inputs.mpm = mpm;
          inputs.precision = rollout_precision;
          inputs.cup_contact = cup_contact;
          if (!mpm) {
            const std::optional<TrainSummary> trained = ReadTrainSummary(train_folder);
            if (!trained) throw UserError(train_folder + ": the training this job reads is not stored");
            if (!trained->header.ok()) {
              PlanSummary summary;
              summary.header = {"plan", JobStatus::kFailed, "the dynamics' training failed: " + trained->header.reason};
              summary.planned = false;
              return StageSummary(summary);
            }
            inputs.checkpoint = (fs::path(train_folder) / "model.safetensors").string();
          }
          return StageSummary(RunPlan(study, planning, planner, inputs, folder));
        };
        jobs.push_back(std::move(job));
      }
    }
  }
  return jobs;
}

std::vector<StageJob> ExecuteJobs(const StudyConfig& study, const PlanningSection& planning,
                                  const std::vector<StageJob>& plan, const Store& store) {
  std::vector<StageJob> jobs;
  // Two MPM runs (the optimal and the initial trajectory).
  const StudySize size = SizeOf(study);
  const double estimate =
      2.0 * MpmSeconds(size.sand, size.substeps_per_frame,
                       static_cast<double>(study.simulator.settle_frames) + planning.problem.horizon + 1);
  for (const StageJob& p : plan) {
    StageJob job;
    job.stage = Stage::kExecute;
    job.hash = ContentHash({"execute", p.hash, HashedConfigText(study.scene), HashedConfigText(study.simulator),
                            HashedConfigText(planning.problem.sinkhorn), std::to_string(kStoreSchemaVersion)});
    job.label = p.label;
    job.estimate_seconds = estimate;
    const std::string plan_folder = JobFolder(store, p);
    job.inputs = {InputOf(p)};
    job.run = [=](const std::string& folder) {
      return StageSummary(ExecutePlan(study, planning, plan_folder, folder));
    };
    jobs.push_back(std::move(job));
  }
  return jobs;
}

}  // namespace grain
