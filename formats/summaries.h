#pragma once
// The summary.json of every stage (docs/architecture.md, "Records"): one type per stage,
// its writer beside its reader. A stage fills its type and returns it (StageSummary); the
// executor writes it with SummaryJson; the report, `grain compare`, the commands and the
// later stages read it back with Read...Summary. The keys are named in summaries.cc only.
//
// Numbers JSON may hold as null are doubles that are NaN here (nlohmann writes NaN as null
// and the readers read null as NaN), or std::optional where the readers' callers ask
// "present?". Readers take the summaries of older grains: a key they lack gets the
// default below (so an older summary written again gains those keys). A summary this grain
// wrote, read and written again, is the same bytes: tests/formats/summaries_test.cc checks
// every stage's variants, tests/runner/cli/run_test.cc every summary of a study run.
#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "formats/records.h"

namespace grain {

inline constexpr double kNull = std::numeric_limits<double>::quiet_NaN();

// One scored rollout: the evaluate stage (a learned model) and the baselines.
struct TrajectoryRecord {
  int index = 0;
  JobStatus status = JobStatus::kOk;
  std::string reason;
  int steps = 0;  // predicted frames
  // Written when ok:
  double mean_sinkhorn = kNull, final_sinkhorn = kNull, final_w2 = kNull;
  std::optional<std::vector<std::pair<int, double>>> mse_at;  // (horizon, MSE); absent when not paired
  int leaked = 0, truth_leaked = 0;
  // Containment (issue 22): where the rollout had a cup.
  struct Containment {
    double mean_cavity_outside = kNull;
    int resting_samples = 0;
    double resting_bias_z_g = 0, resting_bias_norm_g = 0, resting_drift = 0;
    int contact_samples = 0;
    double resting_stiffness = 0, resting_balance = kNull;  // written when contact_samples > 0
    std::vector<double> cavity_outside;                     // per predicted frame
  };
  std::optional<Containment> containment;
  // Always written:
  std::vector<double> sinkhorn, mse;  // per predicted frame
  // The stage's own: the evaluate stage's sand count and timings, the coarse MPM's frame.
  std::optional<long long> sand;
  std::optional<double> gns_seconds_per_step, mpm_seconds_per_frame, speedup;
  bool ok() const { return status == JobStatus::kOk; }
};

// The scores of one split (valid, test) of an evaluate or a baseline summary: how many
// rollouts, how many finished, the means over those of their mean per-frame S_eps, final
// S_eps and final W2 (absent when none finished), and the records themselves.
struct SplitScores {
  int trajectories = 0, ok = 0;
  std::optional<double> mean_sinkhorn, final_sinkhorn, final_w2;
  // Containment (issue 22; evaluations with a cup only): the most sand a rollout leaked
  // through the cup's wall, and the split's means of the cavity share outside it and of
  // the resting sand's bias, drift and stiffness.
  bool has_containment = false;
  std::optional<int> most_leaked;
  std::optional<double> mean_cavity_outside, resting_bias_z_g, resting_drift, resting_stiffness;
  bool has_speedup = false;       // the evaluate stage's: the mean MPM / GNS time ratio
  std::optional<double> speedup;  // null when no rollout was timed against the MPM
  std::vector<TrajectoryRecord> per_trajectory;
};
// The split of records: the counts and means above over its finished rollouts.
SplitScores ScoreSplit(std::vector<TrajectoryRecord> per_trajectory);

using NamedSplits = std::vector<std::pair<std::string, SplitScores>>;  // in the order written
const SplitScores* FindSplit(const NamedSplits& splits, const std::string& name);

struct SimulateSummary {
  SummaryHeader header{"simulate", JobStatus::kOk, ""};
  std::string split;
  int index = 0;
  std::string family;
  uint64_t seed = 0;
  long long frames_recorded = 0;
  int sand = 0, cup = 0;  // particles
  int leaked = 0, held_at_domain_edge = 0;
  double dt = 0;
  int substeps_per_frame = 0;
  double seconds = 0;                               // the simulation's wall time
  double p2g = 0, grid = 0, g2p = 0, collider = 0;  // seconds per phase
  double particle_substeps_per_second = 0;
  Provenance provenance;
};

struct DatasetSummary {
  SummaryHeader header{"dataset", JobStatus::kOk, ""};
  std::vector<std::pair<std::string, long long>> trajectories;  // split -> how many
  struct Dropped {
    std::string trajectory, reason;
  };
  std::vector<Dropped> dropped;  // simulations that failed
  Provenance provenance;
};

struct TrainSummary {
  SummaryHeader header{"train", JobStatus::kOk, ""};
  std::string name;               // the sweep point
  std::vector<std::string> axes;  // the axes it moves off the base
  std::string config;             // its resolved config (YAML)
  std::string precision;          // of the products it trained with
  std::string bf16_kernel;        // of those products in bf16 ("amx", "avx512_bf16"; absent in fp32)
  int steps = 0, steps_per_epoch = 0, kept_epoch = 0;
  double seconds = 0;
  std::vector<double> epoch_loss;  // per epoch; null where non-finite
  struct Validation {
    int epoch = 0;
    double one_step_loss = kNull, rollout_final_sinkhorn = kNull, rollout_mean_sinkhorn = kNull, rollout_mse = kNull;
  };
  std::vector<Validation> validation;
  Provenance provenance;
};

struct EvaluateSummary {
  SummaryHeader header{"evaluate", JobStatus::kOk, ""};
  // False when the training it reads failed: then only the header and the name.
  bool evaluated = true;
  std::string checkpoint;
  std::string name;                    // the sweep point
  std::string precision, cup_contact;  // of the rollouts
  std::string bf16_kernel;             // of their products in bf16 (absent in fp32)
  NamedSplits splits;                  // valid, test
  Provenance provenance;
  // Written by the study's evaluate stage (not by `grain evaluate`):
  bool in_study = false;
  std::vector<std::string> axes;
  std::string train;    // the training's folder
  int mpm_threads = 0;  // the MPM timings' threads (the GNS's: provenance.threads)
  const SplitScores* Split(const std::string& split) const { return FindSplit(splits, split); }
};

struct BaselineSummary {
  SummaryHeader header{"baseline", JobStatus::kOk, ""};
  int start_frame = 0;
  double coarse_dx = 0;
  struct Baseline {
    NamedSplits splits;
    std::optional<int> sand_particles;  // the coarse MPM's, with its mean time per frame
    double seconds_per_frame = kNull;
  };
  std::vector<std::pair<std::string, Baseline>> baselines;  // at_rest, rigid, mpm_coarse
  Provenance provenance;
  const Baseline* Find(const std::string& name) const;
};

// A cup pose of a planned trajectory: rotation (rad), translation (m).
using PoseRecord = std::array<double, 2>;

struct PlanSummary {
  SummaryHeader header{"plan", JobStatus::kOk, ""};
  // False when the dynamics' training failed: then only the header.
  bool planned = true;
  std::string target_case;  // the targets split's index, or the target file, as JSON text
  uint64_t seed = 0;
  std::string planner, dynamics, checkpoint;
  std::optional<std::string> precision, cup_contact;  // a GNS's (absent for the MPM)
  std::string bf16_kernel;                            // of the GNS's products in bf16 (absent otherwise)
  double sinkhorn_initial_state = kNull;
  std::optional<double> sinkhorn_initial_trajectory, sinkhorn_optimal, J_initial, J_optimal;
  long long rollouts = 0;
  // The gradient planners' count (issue 36) and what the budget counted (rollouts +
  // gradients x gradient_cost); absent in plans from before them.
  std::optional<long long> gradients;
  std::optional<double> rollout_equivalents;
  double seconds = 0;
  std::string stop;
  std::vector<double> z, z_initial;
  std::vector<PoseRecord> via_points, dense, dense_initial;
  struct Step {  // one record of the planner's history
    int iteration = 0;
    double best = kNull, median = kNull;
    std::optional<double> best_so_far;  // best J so far; absent while none is feasible
    double sigma = 0, condition = 0;
    long long rollouts = 0;  // rollouts so far
    double seconds = 0;
    std::optional<long long> gradients;  // gradients so far (absent before issue 36)
    std::optional<double> equivalents;   // rollout-equivalents so far (absent before issue 36)
  };
  std::vector<Step> history;
  std::string problem, planner_config;  // YAML
  Provenance provenance;
};

struct ExecuteSummary {
  SummaryHeader header{"execute", JobStatus::kOk, ""};
  std::string plan;  // the plan's folder
  // False when the plan failed: then only the header and the plan.
  bool executed = true;
  std::optional<double> sinkhorn_executed_optimal, sinkhorn_executed_initial, sinkhorn_predicted_optimal;
  double seconds = 0;
  Provenance provenance;
};

struct RenderSummary {
  SummaryHeader header{"render", JobStatus::kOk, ""};
  std::optional<std::vector<std::pair<std::string, std::string>>> images;  // key -> file, in order
  std::optional<std::string> video, video_error;                           // the video's file, or why there is none
  std::optional<int> frame;                                                // the frame drawn
  std::optional<double> seconds;
  std::optional<Provenance> provenance;
  std::string subject;                                                       // "for": what was drawn
  std::optional<std::vector<std::pair<std::string, std::string>>> captions;  // key -> sentence
  // The caption of `key` (an image's, or "video"), or `otherwise`.
  std::string Caption(const std::string& key, const std::string& otherwise) const;
};

// What a stage's job returns and the executor stores.
using StageSummary = std::variant<SimulateSummary, DatasetSummary, TrainSummary, EvaluateSummary, BaselineSummary,
                                  PlanSummary, ExecuteSummary, RenderSummary>;
const SummaryHeader& HeaderOf(const StageSummary& summary);
SummaryHeader& HeaderOf(StageSummary& summary);
// The text of summary.json (an object, indented by one space, no final newline).
std::string SummaryJson(const StageSummary& summary);

// Each reads `folder`/summary.json: nothing when the job is not stored; a UserError naming
// the file and the key when it is malformed or of another stage.
std::optional<SimulateSummary> ReadSimulateSummary(const std::string& folder);
std::optional<DatasetSummary> ReadDatasetSummary(const std::string& folder);
std::optional<TrainSummary> ReadTrainSummary(const std::string& folder);
std::optional<EvaluateSummary> ReadEvaluateSummary(const std::string& folder);
std::optional<BaselineSummary> ReadBaselineSummary(const std::string& folder);
std::optional<PlanSummary> ReadPlanSummary(const std::string& folder);
std::optional<ExecuteSummary> ReadExecuteSummary(const std::string& folder);
std::optional<RenderSummary> ReadRenderSummary(const std::string& folder);
// Any stage's, by its "stage" key.
std::optional<StageSummary> ReadStageSummary(const std::string& folder);

}  // namespace grain
