#include "runner/pipeline/model_stages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "common/error.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "models/gns/bf16.h"
#include "models/gns/checkpoint.h"
#include "models/gns/cup_frame.h"
#include "models/gns/train_state.h"
#include "models/gns/trainer.h"
#include "models/mpm/simulator.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/estimates.h"
#include "runner/pipeline/evaluation_records.h"
#include "runner/pipeline/provenance.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

const char* const kEvaluatedSplits[] = {"valid", "test"};

// Bumped when training or the network changes what a stored model would be.
constexpr int kTrainerVersion = 1;

std::string ProgressLine(const TrainProgress& p) {
  char line[200];
  std::snprintf(line, sizeof(line), "step %d/%d loss %.5g lr %.3g |grad| %.3g %.2f steps/s ETA %.0f s", p.step, p.steps,
                p.loss, p.learning_rate, p.grad_norm, p.steps_per_second, p.eta_seconds);
  return line;
}

}  // namespace

std::string TrainedConfigText(const ModelPoint& config) {
  // Which options enter a model's address, and when, is declared with each option (its Hash,
  // models/gns/model_config.h): the precision and the cup features only when on, how the model
  // is rolled out and how often its state is saved never.
  return HashedConfigText(config);
}

std::string Bf16KernelOf(const std::string& precision) {
  return precision == ToString(Precision::kBf16) ? bf16::KernelName(bf16::KernelInUse()) : "";
}

std::string RolloutPrecisionKey(RolloutPrecision precision) {
  // As configured, whatever this machine can run (the summary records that).
  return "rollouts " + ToString(precision == RolloutPrecision::kBf16 ? Precision::kBf16 : Precision::kFp32);
}

std::string TrainStateIdentity(const DatasetMetadata& metadata, const std::string& dataset, const SweepPoint& point) {
  // The weights depend on the thread count (one partial gradient sum per thread) and on
  // the build; the dataset by its statistics and sizes.
  std::string data;
  for (const Eigen::Vector3d* v : {&metadata.statistics.vel_mean, &metadata.statistics.vel_std,
                                   &metadata.statistics.acc_mean, &metadata.statistics.acc_std}) {
    for (int d = 0; d < 3; ++d) data += FormatNumber((*v)(d)) + " ";
  }
  for (const auto& [lower, upper] : metadata.bounds) data += FormatNumber(lower) + " " + FormatNumber(upper) + " ";
  for (const char* split : {"train", "valid"}) {
    std::error_code error;
    data += std::to_string(fs::file_size(fs::path(dataset) / (std::string(split) + ".h5"), error)) + " ";
  }
  // The precision the state was trained in on this host (bf16 without AMX-BF16 is fp32): a
  // state is resumed only in the arithmetic it was saved in, whoever asks for it.
  ModelPoint trained = point.config;
  trained.model.precision = UsablePrecision(point.config.model.precision);
  // In bf16, the kernel too: AMX and AVX512-BF16 may sum a pair's products in another order.
  std::vector<std::string> parts = {"train",
                                    TrainedConfigText(trained),
                                    data,
                                    std::to_string(kTrainerVersion),
                                    "threads " + std::to_string(ThreadCount()),
                                    BuildCommit()};
  if (trained.model.precision == Precision::kBf16) parts.push_back("kernel " + bf16::KernelName(bf16::KernelInUse()));
  return ContentHash(parts);
}

void AppendJobLog(const std::string& folder, const std::string& line) {
  std::ofstream log((fs::path(folder) / "job.log").string(), std::ios::app);
  log << line << "\n";
}

namespace {

// The splits a model of history C can be trained on: a training trajectory at least, and
// every trajectory long enough for C velocities and a target.
void RequireTrainable(const std::string& dataset, const std::vector<Trajectory>& train,
                      const std::vector<Trajectory>& valid, int C) {
  const int needed = C + 3;
  for (const std::vector<Trajectory>* split : {&train, &valid}) {
    for (const Trajectory& t : *split) {
      if (static_cast<int>(t.position.size()) < needed) {
        throw UserError(dataset + ": a trajectory has " + std::to_string(t.position.size()) +
                        " frames; model.C = " + std::to_string(C) + " needs at least " + std::to_string(needed));
      }
    }
  }
  if (train.empty()) throw UserError(dataset + ": the training split is empty");
}

// The memory a job holds of the splits it reads (the model of DatasetReaderMemoryBytes,
// runner/pipeline/estimates.h: each split as stored, held once more while converted),
// checked against the machine's memory or GRAIN_MEMORY_LIMIT_MB before any is read.
void CheckSplitsFit(const std::string& dataset, const std::vector<std::string>& splits, const std::string& job) {
  double bytes = 0;
  std::string names;
  for (const std::string& split : splits) {
    std::error_code error;
    const uintmax_t size = fs::file_size(fs::path(dataset) / (split + ".h5"), error);
    if (!error) bytes += 2.0 * static_cast<double>(size);
    names += (names.empty() ? "" : " and ") + split;
  }
  CheckFitsInMemory(bytes, job + " of " + dataset + ": its " + names + " splits (" + FormatNumber(bytes / 2e6) +
                               " MB as stored, held twice while read)");
}

}  // namespace

TrainSummary TrainModel(const std::string& dataset, const SweepPoint& asked, const std::string& folder,
                        const CupConfig& cup, const LogLine& log, int log_every, BadTrainState on_bad_state) {
  // The precision this machine can train in (bf16 without AMX-BF16 is the fp32 job, after a
  // notice): the summary and the checkpoint say what was done.
  SweepPoint point = asked;
  point.config.model.precision = UsablePrecision(asked.config.model.precision);
  const DatasetMetadata metadata = ReadDatasetMetadata(dataset);
  CheckSplitsFit(dataset, {"train", "valid"}, "training");
  const std::vector<Trajectory> train = ReadDatasetSplit(dataset, "train");
  const std::vector<Trajectory> valid = ReadDatasetSplit(dataset, "valid");
  RequireTrainable(dataset, train, valid, point.config.model.C);
  LearnedSimulator model = InitialModel(point.config.model, point.config.train, metadata, train, cup);
  TrainObserver observer;
  if (log) observer = [&log](const TrainProgress& progress) { log(ProgressLine(progress)); };
  // The training state of a killed run of this job, if its folder kept one (Store::BeginStage
  // carries resume/ over; `grain train --resume` copies it in): taken up where it stopped.
  // One of another run (another thread count or build, changed data) or a damaged file is
  // set aside and training starts over: the result is the same, only the time differs.
  const fs::path state_path = fs::path(folder) / "resume" / "state.safetensors";
  const std::string identity = TrainStateIdentity(metadata, dataset, point);
  std::optional<TrainState> resumed;
  if (fs::is_regular_file(state_path)) {
    try {
      resumed = LoadTrainState(state_path.string(), model.network, identity);
      std::vector<int> frames;
      for (const Trajectory& t : train) frames.push_back(static_cast<int>(t.position.size()));
      RequireResumable(*resumed, ResolvedSchedule(point.config.train, point.config.model.C, frames),
                       state_path.string());
      if (log) log("resumed from the training state at step " + std::to_string(resumed->step));
    } catch (const UserError& e) {
      if (on_bad_state == BadTrainState::kRefuse) throw;
      resumed.reset();
      if (log) log(std::string("not resumed, training from step 0: ") + e.what());
    }
  }
  TrainCheckpointing checkpointing;
  checkpointing.every = point.config.train.checkpoint_every;
  checkpointing.resume = resumed ? &*resumed : nullptr;
  checkpointing.save = [&](const TrainState& state) {
    fs::create_directories(state_path.parent_path());
    SaveTrainState(state_path.string(), state, identity);
    if (log) log("saved the training state at step " + std::to_string(state.step));
  };
  const TrainResult result = Train(&model, train, valid, point.config.train, observer, log_every, checkpointing);
  std::error_code removed;
  fs::remove_all(state_path.parent_path(), removed);  // the model is the result now
  TrainSummary summary;
  summary.header = {"train", result.status, result.reason};
  summary.name = point.name;
  summary.axes = point.axes;
  summary.config = ConfigToYaml(point.config);
  summary.precision = ToString(point.config.model.precision);  // of the products it trained with
  summary.bf16_kernel = Bf16KernelOf(summary.precision);
  summary.steps = result.steps;
  summary.steps_per_epoch = result.steps_per_epoch;
  summary.kept_epoch = result.kept_epoch;
  summary.seconds = result.seconds;
  summary.epoch_loss = result.epoch_loss;
  for (const ValidationRecord& r : result.validation) {
    summary.validation.push_back(
        {r.epoch, r.one_step_loss, r.rollout_sinkhorn, r.rollout_mean_sinkhorn, r.rollout_mse});
  }
  summary.provenance = CurrentProvenance(ThreadCount(), point.config.train.seed);
  if (result.status == JobStatus::kOk) {
    SaveCheckpoint((fs::path(folder) / "model.safetensors").string(), model, point.config.model,
                   {{"grain.train", ConfigToYaml(point.config.train)},
                    {"grain.name", point.name},
                    {"grain.provenance", nlohmann::json::parse(ProvenanceToJson(summary.provenance)).dump()}});
  }
  return summary;
}

EvaluateSummary EvaluateModel(const std::string& checkpoint, const std::string& dataset, const CupConfig& cup_config,
                              const std::vector<double>& simulator_seconds_per_frame,
                              const EvaluationOptions& asked_options, const std::string& folder,
                              RolloutPrecision precision, CupContact contact) {
  RequireReadableFile(checkpoint, "a GNS checkpoint");
  LoadedCheckpoint loaded = LoadCheckpoint(checkpoint);
  RequireSameCup(loaded, cup_config, checkpoint, "the scene evaluated");
  loaded.model.precision = RolloutPrecisionFor(loaded.config, precision);
  loaded.model.cup_contact = contact;
  EvaluationOptions options = asked_options;
  options.frame_seconds = ReadDatasetMetadata(dataset).dt;  // a dataset folder, or a clear error
  CheckSplitsFit(dataset, {std::begin(kEvaluatedSplits), std::end(kEvaluatedSplits)}, "evaluating");
  const Cup cup(cup_config);
  EvaluateSummary summary;
  summary.checkpoint = fs::absolute(checkpoint).string();
  summary.name = loaded.metadata.count("grain.name") ? loaded.metadata.at("grain.name") : "";
  summary.precision = ToString(loaded.model.precision);  // of the rollouts' products
  summary.bf16_kernel = Bf16KernelOf(summary.precision);
  summary.cup_contact = ToString(contact);  // the rollouts' contact constraint
  size_t simulated = 0;
  int failed = 0;
  for (const char* split : kEvaluatedSplits) {
    const std::vector<Trajectory> truths = ReadDatasetSplit(dataset, split);
    for (const Trajectory& t : truths) {
      if (static_cast<int>(t.position.size()) < loaded.config.C + 2) {
        throw UserError(dataset + ": a " + std::string(split) + " trajectory has " + std::to_string(t.position.size()) +
                        " frames; the checkpoint's C = " + std::to_string(loaded.config.C) + " needs at least " +
                        std::to_string(loaded.config.C + 2));
      }
    }
    std::vector<TrajectoryRecord> trajectories;
    std::vector<Trajectory> rollouts;
    for (size_t k = 0; k < truths.size(); ++k) {
      const Trajectory& truth = truths[k];
      std::vector<Positionsf> frames;
      const RolloutEvaluation e = EvaluateRollout(loaded.model, truth, options, &cup, &frames);
      Trajectory rollout = truth;
      rollout.position = frames;  // shorter than the truth when the rollout diverged
      rollout.cup_pose.resize(std::min(rollout.cup_pose.size(), frames.size()));
      rollouts.push_back(std::move(rollout));
      TrajectoryRecord t = TrajectoryOf(k, e);
      t.sand = std::count(truth.particle_type.begin(), truth.particle_type.end(), 0);
      if (e.status != JobStatus::kOk) ++failed;
      t.gns_seconds_per_step = e.seconds_per_step;
      if (simulated < simulator_seconds_per_frame.size()) {
        const double mpm = simulator_seconds_per_frame[simulated];
        t.mpm_seconds_per_frame = mpm;
        t.speedup = e.seconds_per_step > 0 ? mpm / e.seconds_per_step : 0.0;
      }
      ++simulated;
      trajectories.push_back(t);
    }
    WriteSplit((fs::path(folder) / ("rollouts_" + std::string(split) + ".h5")).string(), rollouts);
    SplitScores scores = ScoreSplit(std::move(trajectories));
    scores.has_speedup = true;  // the MPM's time per frame over the GNS's per step
    summary.splits.emplace_back(split, std::move(scores));
  }
  if (simulated == 0) {
    throw UserError(dataset +
                    ": its valid and test splits hold no trajectories: nothing to evaluate (a study needs "
                    "dataset.valid or dataset.test of at least 1)");
  }
  if (failed > 0) {
    summary.header = {"evaluate", JobStatus::kFailed, std::to_string(failed) + " rollout(s) became non-finite"};
  }
  summary.provenance = CurrentProvenance(ThreadCount(), 0);
  return summary;
}

std::vector<StageJob> TrainJobs(const StudyConfig& study, const Sweep& sweep, const StageJob& dataset,
                                const Store& store, int log_every) {
  const double particles = SizeOf(study).particles();
  size_t training_trajectories = 0;
  for (const TrajectorySpec& spec : AssignTrajectories(study.dataset)) training_trajectories += spec.split == "train";
  std::vector<StageJob> jobs;
  const std::string dataset_folder = JobFolder(store, dataset);
  for (const SweepPoint& point : sweep.points) {
    StageJob job;
    job.stage = Stage::kTrain;
    // The point's resolved config and the dataset: the name is a label, not an input; how
    // often the training state is saved changes nothing of the model.
    job.hash = ContentHash({"train", TrainedConfigText(point.config), dataset.hash, std::to_string(kStoreSchemaVersion),
                            "trainer " + std::to_string(kTrainerVersion)});
    job.label = point.name;
    // Forward and backward (3 forward passes) per graph, plus the validation rollouts.
    const std::vector<int> frames(training_trajectories, study.simulator.frames);
    const TrainConfig train = ResolvedSchedule(point.config.train, point.config.model.C, frames);
    const double forward = ForwardSeconds(point.config.model, particles);
    const double validations =
        std::ceil(static_cast<double>(train.steps) / train.steps_per_epoch / train.validate_every);
    // An unrolled sample is k forward and backward steps.
    const double unrolled = train.unroll > 0 ? std::max(0, train.steps - train.unroll_from) : 0;
    const double graphs = train.batch * (train.steps - unrolled + unrolled * std::max(1, train.unroll));
    job.estimate_seconds =
        forward *
        (3.0 * graphs + validations * (train.validation_samples + train.validation_rollouts * study.simulator.frames));
    job.resumable = point.config.train.checkpoint_every > 0;
    job.inputs = {InputOf(dataset)};
    const CupConfig cup = study.scene.cup;
    job.run = [point, dataset_folder, log_every, cup](const std::string& folder) {
      return StageSummary(TrainModel(
          dataset_folder, point, folder, cup, [&folder](const std::string& line) { AppendJobLog(folder, line); },
          log_every));
    };
    jobs.push_back(std::move(job));
  }
  return jobs;
}

std::vector<StageJob> EvaluateJobs(const StudyConfig& study, const Sweep& sweep, const std::vector<StageJob>& train,
                                   const StageJob& dataset, const std::vector<StageJob>& simulate, const Store& store) {
  GRAIN_CHECK(train.size() == sweep.points.size());
  const std::vector<TrajectorySpec> specs = AssignTrajectories(study.dataset);
  GRAIN_CHECK(specs.size() == simulate.size());
  // The simulate folders of the evaluated splits, valid then test, in dataset order.
  std::vector<std::string> simulated;
  for (const char* split : kEvaluatedSplits) {
    for (size_t k = 0; k < specs.size(); ++k) {
      if (specs[k].split == split) simulated.push_back(JobFolder(store, simulate[k]));
    }
  }
  const std::string dataset_folder = JobFolder(store, dataset);
  const int frames = study.simulator.settle_frames + study.simulator.frames;
  const StudySize size = SizeOf(study);
  std::vector<StageJob> jobs;
  for (size_t p = 0; p < train.size(); ++p) {
    StageJob job;
    job.stage = Stage::kEvaluate;
    const RolloutPrecision rollout_precision = sweep.points[p].config.model.rollout_precision;
    std::vector<std::string> parts = {"evaluate",
                                      train[p].hash,
                                      dataset.hash,
                                      HashedConfigText(study.scene.cup),
                                      std::to_string(kStoreSchemaVersion),
                                      "trainer " + std::to_string(kTrainerVersion)};
    if (rollout_precision != RolloutPrecision::kModel) parts.push_back(RolloutPrecisionKey(rollout_precision));
    const CupContact contact = sweep.points[p].config.model.cup_contact;
    if (contact != CupContact::kNone) parts.push_back("cup_contact " + ToString(contact));
    job.hash = ContentHash(parts);
    job.label = sweep.points[p].name;
    // A rollout over every frame of each valid and test trajectory, and a Sinkhorn
    // divergence per frame.
    const double rollouts = study.dataset.valid + study.dataset.test;
    job.estimate_seconds =
        rollouts * study.simulator.frames *
        (ForwardSeconds(sweep.points[p].config.model, size.particles()) + SinkhornSeconds(size.sand));
    const std::string train_folder = JobFolder(store, train[p]);
    job.inputs = {InputOf(train[p]), InputOf(dataset)};
    for (const StageJob& s : simulate) {  // their summaries: the MPM's time per frame
      if (std::find(simulated.begin(), simulated.end(), JobFolder(store, s)) != simulated.end()) {
        job.inputs.push_back(InputOf(s, /*outputs=*/false));
      }
    }
    const CupConfig cup = study.scene.cup;
    job.run = [=](const std::string& folder) {
      const std::optional<TrainSummary> trained = ReadTrainSummary(train_folder);
      if (!trained) throw UserError(train_folder + ": the training this job reads is not stored");
      if (!trained->header.ok()) {
        EvaluateSummary summary;
        summary.header = {"evaluate", JobStatus::kFailed, "training failed: " + trained->header.reason};
        summary.evaluated = false;
        summary.name = trained->name;
        return StageSummary(summary);
      }
      // MPM time per frame of the same trajectories (settling included), from the
      // trajectories that made it into the dataset.
      std::vector<double> mpm;
      int mpm_threads = 0;
      for (const std::string& s : simulated) {
        const std::optional<SimulateSummary> sim = ReadSimulateSummary(s);
        if (sim && sim->header.ok()) {
          mpm.push_back(sim->seconds / frames);
          mpm_threads = sim->provenance.threads;
        }
      }
      EvaluateSummary summary = EvaluateModel((fs::path(train_folder) / "model.safetensors").string(), dataset_folder,
                                              cup, mpm, EvaluationOptions{}, folder, rollout_precision, contact);
      summary.name = trained->name;
      summary.in_study = true;
      summary.axes = trained->axes;
      summary.train = train_folder;
      // The speed-up compares times on these thread counts (the GNS's: provenance.threads).
      summary.mpm_threads = mpm_threads;
      return StageSummary(summary);
    };
    jobs.push_back(std::move(job));
  }
  return jobs;
}

}  // namespace grain
