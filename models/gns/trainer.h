#pragma once
// One-step supervised training of the GNS (paper Sec. IV-B; docs/reference.md, "Training"): random
// (trajectory, frame) samples with random-walk noise, the L1 loss on normalised
// accelerations (sand only for L_g, all particles for L_g+r), Adam with a constant then
// exponentially decaying learning rate, minibatches of graphs, and validation records.
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "common/job_status.h"
#include "formats/dataset.h"
#include "models/gns/evaluate.h"
#include "models/gns/model_config.h"
#include "models/gns/rollout.h"

namespace grain {

struct ValidationRecord {
  int epoch = 0;                     // epochs done when recorded
  double one_step_loss = 0;          // on validation samples, no noise
  double rollout_sinkhorn = 0;       // mean final-frame S_eps of the validation rollouts (0: none)
  double rollout_mean_sinkhorn = 0;  // their mean per-frame S_eps (keep: best_validation only)
  double rollout_mse = 0;            // m^2, mean position MSE over those rollouts' frames
};

struct TrainResult {
  JobStatus status = JobStatus::kOk;  // failed when the loss became non-finite
  std::string reason;
  std::vector<double> epoch_loss;  // mean training loss of each epoch
  std::vector<ValidationRecord> validation;
  int steps = 0;            // optimiser steps taken
  int steps_per_epoch = 0;  // as used (config.steps_per_epoch resolved)
  int kept_epoch = 0;       // the epoch whose weights the model holds
  double seconds = 0;
};

// Where training stands, for a progress line (job.log, the executor's display).
struct TrainProgress {
  int step = 0;                 // optimiser steps done
  int steps = 0;                // of these in all
  double loss = 0;              // mean training loss over the steps since the last report
  double learning_rate = 0;     // of the last step
  double grad_norm = 0;         // mean L2 norm of the minibatch gradients since the last report,
                                // before train.max_grad_norm
  double steps_per_second = 0;  // since training started (validation included)
  double eta_seconds = 0;       // at that rate, for the steps left
};
using TrainObserver = std::function<void(const TrainProgress&)>;

// Everything a training run holds between two optimiser steps: a run resumed from it goes on
// exactly as the uninterrupted run would have (same seed, same thread count), so a model
// trained with a kill in between is bit-identical to one trained without.
struct TrainState {
  int step = 0;                                      // optimiser steps done
  NetworkParameters<float> network;                  // the weights after them
  NetworkParameters<float> adam_first, adam_second;  // Adam's moments
  long long adam_steps = 0;
  std::string generator;      // the sample and noise generator (std::mt19937_64's text form)
  double epoch_total = 0;     // training loss summed over the current epoch's steps so far
  double observed_total = 0;  // and over the steps since the last progress report
  int observed_steps = 0;
  double best_score = std::numeric_limits<double>::infinity();  // keep: best_validation
  std::optional<NetworkParameters<float>> best;
  std::optional<NetworkParameters<float>> average_sum;  // weight_average > 0
  long long average_updates = 0;
  TrainResult result;  // the curves and records so far; seconds: time trained before
};

// Saving and resuming a run: every `every` steps (0: never) Train hands `save` its state
// (not after the last step: the model itself is the result); with `resume`, Train goes on
// from that state instead of starting at step 0.
struct TrainCheckpointing {
  int every = 0;
  std::function<void(const TrainState&)> save;
  const TrainState* resume = nullptr;
};

// Throws UserError naming `path`, the field, its value and the valid range when `state`
// cannot be a state Train saved in a run of `resolved` (ResolvedSchedule's config): a step
// past the run's, counts that disagree with it, a generator that does not parse, records
// that a run of that many steps does not have.
void RequireResumable(const TrainState& state, const TrainConfig& resolved, const std::string& path);

// The schedule as trained: steps_per_epoch resolved (when 0, one pass over the training
// samples: every frame t in [C, T - 2] of every trajectory, `batch` at a time, at least 1),
// and steps = epochs x steps_per_epoch when epochs > 0.
TrainConfig ResolvedSchedule(const TrainConfig& config, int C, const std::vector<int>& trajectory_frames);

// The mean one-step loss over `samples` random samples (no noise), for validation.
double OneStepLoss(const LearnedSimulator& model, const std::vector<Trajectory>& trajectories, int samples,
                   bool rigid_loss, bool squared_loss, uint64_t seed);

// The model a training starts from, with every effect of the options on it taken here (issue
// 38: a caller of Train given this model trains what the train stage trains): weights from
// train.seed; normalised by the dataset's statistics, those of the training split in the
// cup frame with model.frame: cup, widened by train.noise_std with train.normalize_with_noise;
// with model.rest_statistics, the resting sand's acceleration statistics of the split.
// `cup` is the scene's, which the cup features and the cup frame read.
LearnedSimulator InitialModel(const ModelConfig& model, const TrainConfig& train, const DatasetMetadata& metadata,
                              const std::vector<Trajectory>& split, const CupConfig& cup);

// Trains `model` in place on `train`; every validate_every epochs (and at the end) records
// the one-step loss on `valid` and rolls out its first validation_rollouts trajectories.
// With keep = best_validation the model ends with the weights of the record whose mean
// per-frame rollout S_eps is lowest (the last weights when no rollout stayed finite).
// Every `observe_every` steps (and after the last) it calls `observer`, if given.
// Deterministic for a given seed and thread count; the observer and checkpointing change
// nothing, and a run resumed from a saved state ends as the uninterrupted one.
// Requires: trajectories longer than C + 2 frames; `valid` may be empty (no records); a
// resumed state of this model, data and config.
TrainResult Train(LearnedSimulator* model, const std::vector<Trajectory>& train, const std::vector<Trajectory>& valid,
                  const TrainConfig& config, const TrainObserver& observer = {}, int observe_every = 100,
                  const TrainCheckpointing& checkpointing = {});

}  // namespace grain
