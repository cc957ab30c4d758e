#pragma once
// The planning stages of a study (issue 5; paper Sec. IV-C, IV-E, Table I): `plan`, one job
// per test case x seed x planner on the chosen dynamics, and `execute`, the MPM running
// each plan's optimal trajectory (the sim-to-"real" check). `grain plan` runs one by hand.
#include <string>
#include <vector>

#include "common/fields.h"
#include "formats/store.h"
#include "planning/planner.h"
#include "runner/pipeline/stages.h"
#include "runner/pipeline/sweep.h"

namespace grain {

// What the plan stage plans through: the sweep's base GNS, or the simulator itself.
enum class PlanningDynamics { kGns, kMpm };
template <>
struct EnumNames<PlanningDynamics> {
  static constexpr std::pair<PlanningDynamics, const char*> kNames[] = {{PlanningDynamics::kGns, "gns"},
                                                                        {PlanningDynamics::kMpm, "mpm"}};
};

struct PlanningSection {
  int cases = 0;                                       // the first N trajectories of the targets split (0: all)
  int seeds = 5;                                       // planner seeds 1..seeds
  std::string planners = "cmaes";                      // comma-separated methods (cmaes, ceres, nlopt:LN_BOBYQA)
  PlanningDynamics dynamics = PlanningDynamics::kGns;  // gns: the sweep's base model; mpm: the simulator
  PlanningConfig problem;                              // via-points, bounds, rate limits, alpha, beta, S_eps
  PlannerConfig planner;                               // population, sigma0, iterations, budget (method and seed
                                                       // come from planners and seeds)

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("cases", self.cases, "planning test cases: the first N targets (0: all)", Bounds::AtLeast(0));
    v.Field("seeds", self.seeds, "planner seeds per case", Bounds::AtLeast(1));
    v.Field("planners", self.planners, "comma-separated planners: cmaes, ceres, nlopt:<ALGORITHM>");
    v.Field("dynamics", self.dynamics, "gns (the sweep's base model) or mpm (the simulator itself)");
    v.Section("problem", self.problem, "the planning problem");
    v.Section("planner", self.planner, "planner settings");
  }
  std::vector<std::string> Planners() const;
};

// What a plan needs besides the problem and planner settings.
struct PlanInputs {
  std::string dataset;                                    // dataset folder
  int target_case = 0;                                    // index in targets.h5 (ignored when target_file is given)
  std::string target_file;                                // .npy [N, 3] sand, instead of a targets case
  std::string checkpoint;                                 // GNS checkpoint (dynamics gns)
  bool mpm = false;                                       // dynamics: the MPM simulator of `study`
  std::vector<double> start;                              // a given start (2 Q scaled via-point values), instead of the
                                                          // fitted sinusoidal training trajectory
  RolloutPrecision precision = RolloutPrecision::kModel;  // the GNS rollouts' products
  CupContact cup_contact = CupContact::kNone;             // the GNS rollouts' contact constraint
};

// Plans one case; returns its summary and writes the target's and the final sand's .npy
// files into `folder`. Throws UserError for bad inputs (a target with another particle count, ...).
PlanSummary RunPlan(const StudyConfig& study, const PlanningSection& planning, const PlannerConfig& planner,
                    const PlanInputs& inputs, const std::string& folder);

// Runs the plan of `plan_folder` in the MPM and scores its final sand against the target.
ExecuteSummary ExecutePlan(const StudyConfig& study, const PlanningSection& planning, const std::string& plan_folder,
                           const std::string& folder);

std::vector<StageJob> PlanJobs(const StudyConfig& study, const PlanningSection& planning, const Sweep& sweep,
                               const std::vector<StageJob>& train, const StageJob& dataset, const Store& store);
std::vector<StageJob> ExecuteJobs(const StudyConfig& study, const PlanningSection& planning,
                                  const std::vector<StageJob>& plan, const Store& store);

}  // namespace grain
