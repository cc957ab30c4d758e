#include "runner/pipeline/baseline_stage.h"

#include <cmath>
#include <filesystem>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "models/gns/baselines.h"
#include "models/mpm/simulator.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/evaluation_records.h"
#include "runner/pipeline/provenance.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

// Bumped when a baseline's definition or scoring changes.
constexpr int kBaselineVersion = 1;

const char* const kScoredSplits[] = {"valid", "test"};

// The coarse simulator: the study's at twice the grid spacing, the rest unchanged (so
// about an eighth of the sand particles and half the substeps per frame).
MpmConfig CoarseSimulator(const MpmConfig& fine) {
  MpmConfig coarse = fine;
  coarse.dx = 2 * fine.dx;
  return coarse;
}

// The MPM's prediction of `spec`'s trajectory at the coarse grid: its sand over frames
// start + 1 .. frames - 1, or a failed evaluation.
RolloutEvaluation ScoreCoarse(const StudyConfig& study, const TrajectorySpec& spec, const Trajectory& truth, int start,
                              const EvaluationOptions& options, double* seconds_per_frame, int* particles) {
  const MpmConfig coarse = CoarseSimulator(study.simulator);
  const MpmSimulator simulator(coarse, StudyScene(study, spec.family != TrajectoryFamily::kNoCup));
  const CupTrajectory trajectory = MakeTrajectory(spec.family, study.simulator.frames, spec.seed, study.scene.limits);
  const MpmRun run = simulator.Run(trajectory);
  *seconds_per_frame = run.seconds / std::max(1, coarse.settle_frames + coarse.frames);
  *particles = run.particles;
  RolloutEvaluation failed;
  failed.status = JobStatus::kFailed;
  if (run.status != JobStatus::kOk) {
    failed.reason = "the coarse simulation failed: " + run.reason;
    return failed;
  }
  const int frames = static_cast<int>(truth.position.size());
  if (static_cast<int>(run.sand.size()) != frames || run.particles == 0) {
    failed.reason = "the coarse simulation recorded " + std::to_string(run.sand.size()) + " frames of " +
                    std::to_string(run.particles) + " particles; the trajectory has " + std::to_string(frames);
    return failed;
  }
  std::vector<Positionsd> predicted, actual;
  for (int t = start + 1; t < frames; ++t) {
    predicted.push_back(run.sand[t]);
    actual.push_back(SandOf(truth.position[t], truth.particle_type));
  }
  RolloutEvaluation e = ScoreSandFrames(predicted, actual, options, false);
  e.leaked = run.leaked;
  return e;
}

}  // namespace

const std::vector<std::string>& BaselineNames() {
  static const std::vector<std::string> names = {"at_rest", "rigid", "mpm_coarse"};
  return names;
}

StageJob BaselineJob(const StudyConfig& study, int C, const StageJob& dataset, const std::vector<StageJob>& simulate,
                     const Store& store) {
  const std::vector<TrajectorySpec> specs = AssignTrajectories(study.dataset);
  GRAIN_CHECK(specs.size() == simulate.size());
  StageJob job;
  job.stage = Stage::kBaseline;
  job.hash =
      ContentHash({"baseline", dataset.hash, std::to_string(C), HashedConfigText(study.scene),
                   HashedConfigText(study.simulator), std::to_string(kStoreSchemaVersion),
                   "baseline " + std::to_string(kBaselineVersion), "simulator " + std::to_string(kSimulatorVersion)});
  job.label = "at_rest, rigid, mpm_coarse";
  // Sinkhorn per frame for each of the three baselines and one coarse simulation per scored
  // trajectory (an eighth of the particles, half the substeps).
  const StudySize size = SizeOf(study);
  const double scored = study.dataset.valid + study.dataset.test;
  const double frames = static_cast<double>(study.simulator.settle_frames) + study.simulator.frames;
  job.estimate_seconds = scored * (3 * study.simulator.frames * SinkhornSeconds(size.sand) +
                                   MpmSeconds(size.sand / 8, size.substeps_per_frame / 2, frames));
  // The dataset's valid and test trajectories are the simulate jobs of those splits that
  // completed, in order.
  std::vector<std::pair<TrajectorySpec, std::string>> inputs;
  for (size_t k = 0; k < specs.size(); ++k) {
    inputs.emplace_back(specs[k], JobFolder(store, simulate[k]));
    job.inputs.push_back(InputOf(simulate[k], /*outputs=*/false));
  }
  const std::string dataset_folder = JobFolder(store, dataset);
  job.inputs.push_back(InputOf(dataset));
  job.run = [study, C, inputs, dataset_folder](const std::string& /*folder: the baselines write only their summary*/) {
    const Cup cup(study.scene.cup);
    const EvaluationOptions options;
    BaselineSummary summary;
    summary.start_frame = C;
    summary.coarse_dx = CoarseSimulator(study.simulator).dx;
    for (const std::string& name : BaselineNames()) summary.baselines.emplace_back(name, BaselineSummary::Baseline{});
    std::vector<double> coarse_seconds;
    int coarse_particles = 0;
    for (const char* split : kScoredSplits) {
      const std::vector<Trajectory> truths = ReadDatasetSplit(dataset_folder, split);
      std::vector<TrajectorySpec> kept;
      for (const auto& [spec, simulated] : inputs) {
        if (spec.split != split) continue;
        const std::optional<SimulateSummary> sim = ReadSimulateSummary(simulated);
        if (sim && sim->header.ok()) kept.push_back(spec);
      }
      GRAIN_CHECK(kept.size() == truths.size());
      std::map<std::string, std::vector<TrajectoryRecord>> records;
      for (size_t k = 0; k < truths.size(); ++k) {
        const Trajectory& truth = truths[k];
        const int start = std::min<int>(C, static_cast<int>(truth.position.size()) - 2);
        if (start < 0)
          throw UserError(dataset_folder + ": a " + std::string(split) + " trajectory has fewer than 2 frames");
        std::vector<Positionsd> actual;
        for (size_t t = start + 1; t < truth.position.size(); ++t)
          actual.push_back(SandOf(truth.position[t], truth.particle_type));
        records["at_rest"].push_back(TrajectoryOf(k, ScoreSandFrames(AtRestSand(truth, start), actual, options, true)));
        records["rigid"].push_back(
            TrajectoryOf(k, ScoreSandFrames(RigidSand(truth, start, cup), actual, options, true)));
        double seconds = 0;
        RolloutEvaluation coarse = ScoreCoarse(study, kept[k], truth, start, options, &seconds, &coarse_particles);
        coarse_seconds.push_back(seconds);
        TrajectoryRecord record = TrajectoryOf(k, coarse);
        record.mpm_seconds_per_frame = seconds;
        records["mpm_coarse"].push_back(std::move(record));
      }
      for (auto& [name, baseline] : summary.baselines) baseline.splits.emplace_back(split, ScoreSplit(records[name]));
    }
    BaselineSummary::Baseline& coarse = summary.baselines.back().second;
    GRAIN_CHECK(summary.baselines.back().first == "mpm_coarse");
    coarse.sand_particles = coarse_particles;
    if (!coarse_seconds.empty()) {
      double total = 0;
      for (double v : coarse_seconds) total += v;
      coarse.seconds_per_frame = total / static_cast<double>(coarse_seconds.size());
    }
    summary.provenance = CurrentProvenance(ThreadCount(), study.dataset.seed);
    return StageSummary(summary);
  };
  return job;
}

}  // namespace grain
