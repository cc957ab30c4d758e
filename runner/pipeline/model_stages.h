#pragma once
// The learned-model stages of a study (issue 4): `train`, one job per sweep point, and
// `evaluate`, one job per trained model. The same functions run one stage by hand
// (`grain train`, `grain evaluate`).
#include <functional>
#include <string>
#include <vector>

#include "formats/dataset.h"
#include "formats/store.h"
#include "models/gns/evaluate.h"
#include "runner/pipeline/stages.h"
#include "runner/pipeline/sweep.h"

namespace grain {

// A line of a job's progress, e.g. appended to its job.log.
using LogLine = std::function<void(const std::string& line)>;

// Trains `point` on the dataset folder (train.h5, valid.h5, metadata.json) and writes
// `folder`/model.safetensors. Returns the summary: status, loss and validation curves,
// timings, provenance. Every `log_every` steps it passes `log` a line with the
// step, loss, learning rate, steps/s and ETA. Every train.checkpoint_every steps it saves
// the training state to `folder`/resume/state.safetensors, and when `folder` holds one at
// the start (a killed run's, carried over) it goes on from it, ending as the uninterrupted
// run would. A state that cannot be resumed (TrainStateIdentity does not match, a damaged
// file, fields RequireResumable refuses) is, by `on_bad_state`, logged and training starts
// over, or thrown (UserError naming the file and the fault); resume/ is removed at the end.
// Throws UserError for a missing or malformed dataset.
// `cup` is the scene's cup, whose shape model.cup_features reads (the checkpoint keeps it).
enum class BadTrainState { kStartOver, kRefuse };
TrainSummary TrainModel(const std::string& dataset, const SweepPoint& point, const std::string& folder,
                        const CupConfig& cup, const LogLine& log = {}, int log_every = 100,
                        BadTrainState on_bad_state = BadTrainState::kStartOver);

// The bf16 kernel a job of `precision` ("bf16", "fp32") multiplied with, for its summary
// ("amx", "avx512_bf16"; "" in fp32): recorded, never part of a hash.
std::string Bf16KernelOf(const std::string& precision);

// The config text a train job's hash covers: HashedConfigText of the model and training, each
// option in or out as its declaration's Hash says (models/gns/model_config.h).
std::string TrainedConfigText(const ModelPoint& config);
// What an evaluate or plan hash adds for rollouts in `precision` (not kModel): the precision
// as configured, whatever this machine can run (a job's address follows from its config
// alone; the summary records the precision the rollouts ran in).
std::string RolloutPrecisionKey(RolloutPrecision precision);

// What a saved training state of `point` on `dataset` must have been made by to be resumed
// bit-identically: the config (checkpoint_every aside), the dataset's statistics and sizes,
// the trainer's version, this process's thread count and build.
// `metadata` is the dataset folder's metadata.json.
std::string TrainStateIdentity(const DatasetMetadata& metadata, const std::string& dataset, const SweepPoint& point);

// Appends `line` and a newline to `folder`/job.log (the file the executor shows).
void AppendJobLog(const std::string& folder, const std::string& line);

// Rolls the checkpoint out (its products in `precision`; model: the checkpoint's
// model.precision; with the contact constraint `contact`) over the dataset's valid and test splits and writes the
// summary's metrics per trajectory and per split, and `folder`/rollouts_<split>.h5.
// `simulator_seconds_per_frame` (may be empty) holds the MPM's time per frame for each
// valid then test trajectory, for the speed-up. Throws UserError for bad inputs.
EvaluateSummary EvaluateModel(const std::string& checkpoint, const std::string& dataset, const CupConfig& cup,
                              const std::vector<double>& simulator_seconds_per_frame, const EvaluationOptions& options,
                              const std::string& folder, RolloutPrecision precision = RolloutPrecision::kModel,
                              CupContact contact = CupContact::kNone);

// Each job logs its progress to its job.log every `log_every` steps.
std::vector<StageJob> TrainJobs(const StudyConfig& study, const Sweep& sweep, const StageJob& dataset,
                                const Store& store, int log_every = 100);
// Requires: `train` from TrainJobs on the same sweep, `simulate` the study's simulate jobs.
std::vector<StageJob> EvaluateJobs(const StudyConfig& study, const Sweep& sweep, const std::vector<StageJob>& train,
                                   const StageJob& dataset, const std::vector<StageJob>& simulate, const Store& store);

}  // namespace grain
