#include "runner/pipeline/stages.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "models/mpm/simulator.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/provenance.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

const TrajectoryFamily kPouringFamilies[] = {TrajectoryFamily::kCosineHold, TrajectoryFamily::kSinusoidal,
                                             TrajectoryFamily::kLinearTilt, TrajectoryFamily::kLinearNoiseThirds};

uint64_t DeriveSeed(uint64_t base, const std::string& split, int index) {
  const std::string hash = ContentHash({std::to_string(base), split, std::to_string(index)});
  return std::stoull(hash.substr(0, 15), nullptr, 16);
}

// All particles of one run, sand first, then the cup's surface particles.
Trajectory ToTrajectory(const MpmRun& run, const MpmSimulator& simulator, bool cup_present, double spacing) {
  Trajectory trajectory;
  const Positionsd cup_local = cup_present ? simulator.cup().SurfaceParticles(spacing) : Positionsd(0, 3);
  const Eigen::Index sand = run.particles, cup = cup_local.rows();
  trajectory.particle_type.assign(sand, 0);
  trajectory.particle_type.resize(sand + cup, 1);
  for (size_t t = 0; t < run.sand.size(); ++t) {
    Positionsf frame(sand + cup, 3);
    frame.topRows(sand) = run.sand[t].cast<float>();
    const PosedCup posed = simulator.cup().At(run.poses[t]);
    for (Eigen::Index i = 0; i < cup; ++i) {
      frame.row(sand + i) = posed.ToWorld(cup_local.row(i).transpose()).transpose().cast<float>();
    }
    trajectory.position.push_back(std::move(frame));
    trajectory.cup_pose.push_back(
        {static_cast<float>(run.poses[t].rotation), static_cast<float>(run.poses[t].translation)});
  }
  return trajectory;
}

}  // namespace

std::vector<TrajectorySpec> AssignTrajectories(const DatasetConfig& dataset) {
  std::vector<TrajectorySpec> specs;
  std::map<std::string, int> counts;  // per split, the trajectories so far
  const auto add = [&](const std::string& split, TrajectoryFamily family) {
    const int index = counts[split]++;
    specs.push_back({split, index, family, DeriveSeed(dataset.seed, split, index)});
  };
  for (TrajectoryFamily family : kPouringFamilies) {
    for (int k = 0; k < dataset.per_family; ++k) add("train", family);
  }
  for (int k = 0; k < dataset.noise_only; ++k) add("train", TrajectoryFamily::kNoiseOnly);
  for (int k = 0; k < dataset.no_cup; ++k) add("train", TrajectoryFamily::kNoCup);
  for (const auto& [split, count] :
       {std::pair<std::string, int>{"valid", dataset.valid}, {"test", dataset.test}, {"targets", dataset.targets}}) {
    for (int k = 0; k < count; ++k) add(split, kPouringFamilies[k % 4]);
  }
  return specs;
}

std::string StageConfigText(const StudyConfig& study, const std::string& stage) {
  if (stage == "simulate") return HashedConfigText(study.scene) + HashedConfigText(study.simulator);
  return HashedConfigText(study.dataset);
}

std::vector<StageJob> SimulateJobs(const StudyConfig& study) {
  std::vector<StageJob> jobs;
  const std::string config_text = StageConfigText(study, "simulate");
  const StudySize size = SizeOf(study);
  const double estimate = MpmSeconds(size.sand, size.substeps_per_frame,
                                     static_cast<double>(study.simulator.settle_frames) + study.simulator.frames);
  for (const TrajectorySpec& spec : AssignTrajectories(study.dataset)) {
    StageJob job;
    job.stage = Stage::kSimulate;
    job.hash = ContentHash({"simulate", config_text, ToString(spec.family), std::to_string(spec.seed),
                            std::to_string(kStoreSchemaVersion), "simulator " + std::to_string(kSimulatorVersion)});
    char index[16];
    std::snprintf(index, sizeof(index), "%05d", spec.index);
    job.label = spec.split + "/" + index + " " + ToString(spec.family);
    job.estimate_seconds = estimate;
    job.run = [study, spec](const std::string& folder) {
      const bool cup_present = spec.family != TrajectoryFamily::kNoCup;
      const MpmSimulator simulator(study.simulator, StudyScene(study, cup_present));
      const CupTrajectory trajectory =
          MakeTrajectory(spec.family, study.simulator.frames, spec.seed, study.scene.limits);
      const MpmRun run = simulator.Run(trajectory);
      const Trajectory data = ToTrajectory(run, simulator, cup_present, study.scene.cup.particle_spacing);
      WriteSplit((fs::path(folder) / "trajectory.h5").string(), {data});
      SimulateSummary summary;
      summary.header = {"simulate", run.status, run.reason};
      summary.split = spec.split;
      summary.index = spec.index;
      summary.family = ToString(spec.family);
      summary.seed = spec.seed;
      summary.frames_recorded = static_cast<long long>(run.sand.size());
      summary.sand = run.particles;
      summary.cup = static_cast<int>(data.particle_type.size()) - run.particles;
      summary.leaked = run.leaked;
      summary.held_at_domain_edge = run.held_at_domain_edge;
      summary.dt = run.dt;
      summary.substeps_per_frame = run.substeps_per_frame;
      summary.seconds = run.seconds;
      summary.p2g = run.timings.p2g;
      summary.grid = run.timings.grid;
      summary.g2p = run.timings.g2p;
      summary.collider = run.timings.collider;
      summary.particle_substeps_per_second = run.seconds > 0 ? run.particle_substeps / run.seconds : 0.0;
      summary.provenance = CurrentProvenance(ThreadCount(), spec.seed);
      return summary;
    };
    jobs.push_back(std::move(job));
  }
  return jobs;
}

StageJob DatasetJob(const StudyConfig& study, const std::vector<StageJob>& simulate, const Store& store) {
  const std::vector<TrajectorySpec> specs = AssignTrajectories(study.dataset);
  GRAIN_CHECK(specs.size() == simulate.size());
  std::vector<std::string> parts = {"dataset", StageConfigText(study, "dataset"), std::to_string(kStoreSchemaVersion)};
  for (const StageJob& job : simulate) parts.push_back(job.hash);
  StageJob job;
  job.stage = Stage::kDataset;
  job.hash = ContentHash(parts);
  job.label = "train, valid, test, targets";
  job.estimate_seconds = 1;
  std::vector<std::string> inputs;
  for (const StageJob& s : simulate) {
    inputs.push_back(JobFolder(store, s));
    job.inputs.push_back(InputOf(s));
  }
  job.run = [study, specs, inputs](const std::string& folder) {
    std::map<std::string, std::vector<Trajectory>> splits;
    DatasetSummary summary;
    for (size_t k = 0; k < specs.size(); ++k) {
      const std::optional<SimulateSummary> simulated = ReadSimulateSummary(inputs[k]);
      if (!simulated) throw UserError(inputs[k] + ": the simulation this dataset reads is not stored");
      if (!simulated->header.ok()) {
        summary.dropped.push_back({specs[k].split + "/" + std::to_string(specs[k].index), simulated->header.reason});
        continue;
      }
      std::vector<Trajectory> one = ReadSplit((fs::path(inputs[k]) / "trajectory.h5").string());
      splits[specs[k].split].push_back(std::move(one.front()));
    }
    nlohmann::ordered_json counts;
    for (const char* split : {"train", "valid", "test", "targets"}) {
      WriteSplit((fs::path(folder) / (std::string(split) + ".h5")).string(), splits[split]);
      counts[split] = splits[split].size();
      summary.trajectories.emplace_back(split, static_cast<long long>(splits[split].size()));
    }
    DatasetMetadata metadata;
    // Scene bounds for the boundary feature: the container's walls and floor, up to the
    // simulation domain's top.
    const MpmSimulator simulator(study.simulator, StudyScene(study));
    metadata.bounds = {
        {{0, study.scene.container.size_x}, {0, study.scene.container.size_y}, {0, simulator.domain_upper().z()}}};
    metadata.sequence_length = study.simulator.frames;
    metadata.dt = 1.0 / study.simulator.frame_rate;
    metadata.statistics = ComputeMotionStatistics(splits["train"]);
    summary.provenance = CurrentProvenance(ThreadCount(), study.dataset.seed);
    nlohmann::ordered_json extra;
    extra["trajectories"] = counts;
    extra["provenance"] = nlohmann::json::parse(ProvenanceToJson(summary.provenance));
    metadata.extra_json = extra.dump();
    WriteMetadata((fs::path(folder) / "metadata.json").string(), metadata);
    const bool trained = !splits["train"].empty();
    summary.header = {"dataset", trained ? JobStatus::kOk : JobStatus::kFailed,
                      trained ? "" : "every training trajectory failed"};
    return summary;
  };
  return job;
}

}  // namespace grain
