#include "models/gns/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <sstream>

#include "common/error.h"
#include "common/fields.h"
#include "models/gns/checkpoint.h"
#include "models/gns/cup_frame.h"
#include "models/gns/optimizer.h"
#include "models/gns/sample.h"
#include "models/gns/unroll.h"

namespace grain {
namespace {

// Pushes a sample forward (the pushforward trick, Brandstetter et al. 2022): the inputs of
// the sample at t become the model's own prediction over `steps` steps from the (noisy) true
// frames ending at t - steps, the cup following its trajectory; no gradient flows through
// them. The target keeps the true next velocity, as the noise correction does: the sand's
// next velocity p[t+1] - p[t] from its predicted position. A prediction that is not finite
// (an untrained or diverging model) gives the sample at t from the truth instead.
TrainingSample PushedForwardSample(const LearnedSimulator& model, const Trajectory& trajectory, int t, int steps,
                                   double noise_std, std::mt19937_64* generator, const NetworkPack* pack) {
  const int C = model.features.C;
  TrainingSample sample =
      MakeTrainingSample(trajectory.position, trajectory.particle_type, t - steps, C, noise_std, generator);
  LearnedSimulator step_model = model;
  step_model.cup_contact = CupContact::kNone;
  for (int j = 0; j < steps; ++j) {
    const int now = t - steps + j;
    CupMotion motion;
    const bool has_cup = CupMotionAt(trajectory, now, &motion, model.PastPoses());
    Positionsf next = PredictNext(step_model, sample.history, trajectory.position[now + 1], trajectory.particle_type,
                                  pack, has_cup ? &motion : nullptr);
    if (!next.allFinite() || next.cwiseAbs().maxCoeff() > 1e3f) {
      return MakeTrainingSample(trajectory.position, trajectory.particle_type, t, C, noise_std, generator);
    }
    sample.history.erase(sample.history.begin());
    sample.history.push_back(std::move(next));
  }
  sample.next = trajectory.position[t + 1];
  const Positionsf& current = sample.history[C];
  const Positionsf& previous = sample.history[C - 1];
  sample.acceleration = (trajectory.position[t + 1] - trajectory.position[t]) - (current - previous);
  return sample;
}

// The loss weight of each particle of the sample at t (empty: all 1): train.cup_weight for
// sand within R of the cup's solid at `current` (the input's last frame), times
// train.rest_weight for sand at rest in the model's frame (SandAtRest, from the truth), times
// train.onset_weight for sand starting to move (SandStartingToMove).
std::vector<float> LossWeights(const LearnedSimulator& model, const Trajectory& trajectory, int t,
                               const TrainConfig& config, const Positionsf& current) {
  std::vector<float> weight;
  const size_t n = trajectory.particle_type.size();
  CupMotion motion;
  const bool has_cup = CupMotionAt(trajectory, t, &motion, 1);
  const Cup cup(model.features.cup);
  if (config.cup_weight != 1 && has_cup) {
    const PosedCup posed = cup.At(motion.now);
    weight.assign(n, 1.0f);
    for (size_t i = 0; i < n; ++i) {
      if (trajectory.particle_type[i] != 0) continue;
      const Eigen::Vector3d p = current.row(static_cast<Eigen::Index>(i)).cast<double>().transpose();
      if (cup.SignedDistanceLocal(posed.ToLocal(p)) < model.graph.radius)
        weight[i] = static_cast<float>(config.cup_weight);
    }
  }
  const bool in_cup_frame = model.features.cup_frame && has_cup;
  if (config.onset_weight != 1) {
    const std::vector<char> onset =
        SandStartingToMove(trajectory, t, config.rest_speed, in_cup_frame ? &cup : nullptr, model.features.CupRange());
    if (weight.empty()) weight.assign(n, 1.0f);
    for (size_t i = 0; i < n; ++i) {
      if (onset[i]) weight[i] *= static_cast<float>(config.onset_weight);
    }
  }
  if (config.rest_weight != 1) {
    const double gravity = 9.81 * model.frame_seconds * model.frame_seconds;  // m per frame^2
    const std::vector<char> rest = SandAtRest(trajectory, t, config.rest_speed, in_cup_frame ? &cup : nullptr,
                                              model.features.CupRange(), config.rest_tilt * M_PI / 180, gravity);
    if (weight.empty()) weight.assign(n, 1.0f);
    for (size_t i = 0; i < n; ++i) {
      if (rest[i]) weight[i] *= static_cast<float>(config.rest_weight);
    }
  }
  return weight;
}

// Loss and, when `grad` is given, its gradient (added) for one sample, pushed forward by
// `pushforward` steps; in bf16 with `pack` (the network's packing, for backward when `grad`
// is given). `targets` gives the training's restoring targets, offsets and near-cup weights
// (noise_target, restore_fraction, offset_*, cup_weight); nullptr: none, as validation scores.
double SampleLoss(const LearnedSimulator& model, const Trajectory& trajectory, int t, double noise_std, bool rigid_loss,
                  bool squared_loss, std::mt19937_64* generator, NetworkParameters<float>* grad,
                  const NetworkPack* pack, int pushforward = 0, const TrainConfig* targets = nullptr) {
  static const TrainConfig kPlain;
  const TrainConfig& config = targets ? *targets : kPlain;
  const int C = model.features.C;
  TrainingSample sample =
      pushforward > 0 ? PushedForwardSample(model, trajectory, t, pushforward, noise_std, generator, pack)
                      : MakeTrainingSample(trajectory.position, trajectory.particle_type, t, C, noise_std, generator);
  // train.noise_target: position: the acceleration that puts every particle at its true next
  // position from its perturbed current one (undoing the displacement, not only the velocity),
  // or a share train.restore_fraction of it.
  if (config.noise_target == NoiseTarget::kPosition) {
    sample.acceleration = PositionRestoringTarget(sample, trajectory.position[t + 1], config.restore_fraction);
  }
  const Eigen::Vector3d axis_scale = config.offset_axes == OffsetAxes::kAcceleration
                                         ? Eigen::Vector3d(model.acc_std / model.acc_std.maxCoeff())
                                         : Eigen::Vector3d::Ones();
  OffsetSample(&sample, trajectory.particle_type, config.offset_std, config.offset_restore, generator, axis_scale);
  // train.target_average: the acceleration of the window around t instead of frame t's.
  if (config.target_average > 0) sample.acceleration += AveragedAccelerationShift(trajectory, t, config.target_average);
  const Graph graph = BuildRadiusGraph(sample.history.back(), model.graph, &trajectory.particle_type);
  CupMotion motion;
  const bool has_cup = CupMotionAt(trajectory, t, &motion, model.PastPoses());
  const Features features = BuildFeatures(sample.history, sample.next, trajectory.particle_type, graph, model.features,
                                          has_cup ? &motion : nullptr);
  // model.frame: cup: the target relative to the glued grain's acceleration (the rollout adds it back).
  if (features.carried.rows() > 0) sample.acceleration -= features.carried;
  NetworkTape<float> tape;
  const MatrixRows<float> prediction = NetworkForward(model.network, graph, features.node, features.edge, &tape, pack);
  MatrixRows<float> target(sample.acceleration.rows(), 3);
  for (Eigen::Index i = 0; i < target.rows(); ++i) {
    // model.rest_statistics: resting sand by its own statistics, as the rollout decodes it.
    const auto [mean, std] = AccelerationScale(model, features, i);
    for (int d = 0; d < 3; ++d) {
      target(i, d) = static_cast<float>((sample.acceleration(i, d) - (*mean)(d)) / (*std)(d));
    }
  }
  std::vector<char> mask(trajectory.particle_type.size());
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = rigid_loss || trajectory.particle_type[i] == 0;
  const std::vector<float> weight = LossWeights(model, trajectory, t, config, sample.history.back());
  const std::vector<float>* weights = weight.empty() ? nullptr : &weight;
  MatrixRows<float> d_prediction;
  const float loss = squared_loss ? L2Loss(prediction, target, mask, &d_prediction, weights)
                                  : L1Loss(prediction, target, mask, &d_prediction, weights);
  if (grad) NetworkBackward(model.network, graph, tape, d_prediction, grad, pack);
  return loss;
}

// train.unroll: the loss of a k-step unroll from the sample at t with its random-walk noise
// (models/gns/unroll.h), its gradient added to *grad; the target keeps the last input frame's
// displacement, as the one-step velocity target does.
double UnrolledSampleLoss(const LearnedSimulator& model, const Trajectory& trajectory, int t, int k,
                          const TrainConfig& config, std::mt19937_64* generator, NetworkParameters<float>* grad,
                          const NetworkPack* pack) {
  const TrainingSample sample = MakeTrainingSample(trajectory.position, trajectory.particle_type, t, model.features.C,
                                                   config.noise_std, generator);
  const Positionsf offset = sample.history.back() - trajectory.position[t];
  // The weights of the first step, and with unroll_weights: each_step those of every later
  // step from the truth at its start.
  std::vector<std::vector<float>> weights = {LossWeights(model, trajectory, t, config, sample.history.back())};
  if (config.unroll_weights == UnrollWeights::kEachStep) {
    for (int j = 1; j < k; ++j)
      weights.push_back(LossWeights(model, trajectory, t + j, config, trajectory.position[t + j]));
  }
  return UnrolledLoss(model, model.network, trajectory, t, sample.history, k, offset, weights, grad, nullptr, pack,
                      config.unroll_target == UnrollTarget::kBounded);
}

std::pair<size_t, int> RandomFrame(const std::vector<Trajectory>& trajectories, int C, std::mt19937_64* generator) {
  const size_t k = std::uniform_int_distribution<size_t>(0, trajectories.size() - 1)(*generator);
  const int frames = static_cast<int>(trajectories[k].position.size());
  GRAIN_CHECK(frames > C + 1);
  return {k, std::uniform_int_distribution<int>(C, frames - 2)(*generator)};
}

}  // namespace

namespace {

int StepsPerEpoch(const TrainConfig& config, int C, const std::vector<int>& trajectory_frames) {
  if (config.steps_per_epoch > 0) return config.steps_per_epoch;
  long long samples = 0;
  for (int frames : trajectory_frames) samples += std::max(0, frames - C - 1);
  return static_cast<int>(std::max<long long>(1, samples / std::max(1, config.batch)));
}

}  // namespace

TrainConfig ResolvedSchedule(const TrainConfig& config, int C, const std::vector<int>& trajectory_frames) {
  TrainConfig resolved = config;
  resolved.steps_per_epoch = StepsPerEpoch(config, C, trajectory_frames);
  if (config.epochs > 0) {
    resolved.steps = static_cast<int>(std::min<long long>(
        std::numeric_limits<int>::max(), static_cast<long long>(config.epochs) * resolved.steps_per_epoch));
  }
  return resolved;
}

double OneStepLoss(const LearnedSimulator& model, const std::vector<Trajectory>& trajectories, int samples,
                   bool rigid_loss, bool squared_loss, uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::optional<NetworkPack> pack;
  if (model.precision == Precision::kBf16) pack.emplace(PackNetwork(model.network, false));
  double total = 0;
  for (int s = 0; s < samples; ++s) {
    const auto [k, t] = RandomFrame(trajectories, model.features.C, &generator);
    total += SampleLoss(model, trajectories[k], t, 0.0, rigid_loss, squared_loss, &generator, nullptr,
                        pack ? &*pack : nullptr);
  }
  return total / samples;
}

namespace {

ValidationRecord Validate(const LearnedSimulator& model, const std::vector<Trajectory>& valid,
                          const TrainConfig& config, int epoch) {
  ValidationRecord record;
  record.epoch = epoch;
  record.one_step_loss =
      OneStepLoss(model, valid, config.validation_samples, config.RigidLoss(), config.SquaredLoss(), config.seed + 1);
  const int rollouts = std::min<int>(config.validation_rollouts, static_cast<int>(valid.size()));
  EvaluationOptions options;
  options.per_frame_sinkhorn = config.keep == KeepWeights::kBestValidation;  // the test stage's measure
  options.exact_w2 = false;
  for (int k = 0; k < rollouts; ++k) {
    const RolloutEvaluation evaluation = EvaluateRollout(model, valid[k], options, nullptr);
    if (evaluation.status != JobStatus::kOk) {
      record.rollout_sinkhorn = record.rollout_mse = record.rollout_mean_sinkhorn =
          std::numeric_limits<double>::quiet_NaN();
      break;
    }
    double mse = 0;
    for (double m : evaluation.mse) mse += m;
    record.rollout_sinkhorn += evaluation.final_sinkhorn / rollouts;
    record.rollout_mean_sinkhorn += evaluation.mean_sinkhorn / rollouts;
    record.rollout_mse += mse / evaluation.mse.size() / rollouts;
  }
  return record;
}

}  // namespace

namespace {

// The normalisation a model of `config` is trained with: the dataset's statistics, in the
// cup frame with model.frame: cup, widened by the noise with normalize_with_noise.
DatasetMetadata TrainingStatistics(const DatasetMetadata& metadata, const std::vector<Trajectory>& train,
                                   const ModelConfig& model_config, const TrainConfig& train_config,
                                   const CupConfig& cup) {
  DatasetMetadata statistics = metadata;
  if (model_config.frame == Frame::kCup) {
    // model.frame: cup: the inputs and targets are relative to the cup's carry, and so are
    // their statistics (of the training split, as the dataset's are).
    const double range = model_config.cup_range > 0 ? model_config.cup_range : model_config.graph.radius;
    statistics.statistics = CupFrameStatistics(train, Cup(cup), range);
  }
  if (train_config.normalize_with_noise) {
    // The inputs and targets the network sees carry the training noise: their spread is
    // the data's and the noise's together (DeepMind's GNS, learning_to_simulate/train.py).
    const double noise = train_config.noise_std;
    for (Eigen::Vector3d* std : {&statistics.statistics.vel_std, &statistics.statistics.acc_std}) {
      *std = (std->array().square() + noise * noise).sqrt().matrix();
    }
  }
  return statistics;
}

// model.rest_statistics: the resting sand's acceleration statistics of the training split,
// in the model's frame (floored like the others: a component that never moves at rest would
// divide by zero), widened by the noise with normalize_with_noise.
void SetRestStatistics(const std::vector<Trajectory>& train, const ModelConfig& model_config,
                       const TrainConfig& train_config, const CupConfig& cup, LearnedSimulator* model) {
  const Cup posed(cup);
  const MotionStatistics rest = RestAccelerationStatistics(train, model_config.frame == Frame::kCup ? &posed : nullptr,
                                                           model->features.CupRange(), model_config.rest_speed);
  model->rest_acc_mean = rest.acc_mean;
  model->rest_acc_std = rest.acc_std.cwiseMax(1e-12);
  if (train_config.normalize_with_noise) {
    const double noise = train_config.noise_std;
    model->rest_acc_std = (model->rest_acc_std.array().square() + noise * noise).sqrt().matrix();
  }
}

}  // namespace

LearnedSimulator InitialModel(const ModelConfig& model_config, const TrainConfig& train_config,
                              const DatasetMetadata& metadata, const std::vector<Trajectory>& train,
                              const CupConfig& cup) {
  LearnedSimulator model = MakeLearnedSimulator(
      model_config, TrainingStatistics(metadata, train, model_config, train_config, cup), train_config.seed, cup);
  if (model_config.rest_statistics) SetRestStatistics(train, model_config, train_config, cup, &model);
  return model;
}

// A minibatch loss above this has diverged. The loss is in units of the normalised targets
// (about 1 at the start): 1e10 is a target 1e5 standard deviations off in every component,
// beyond what the largest loss weights (cup_weight, rest_weight < 1e6) give a sane model.
// Fixed, not relative to a first step, so that a resumed run fails where the uninterrupted
// one does.
constexpr double kDivergedLoss = 1e10;

void RequireResumable(const TrainState& state, const TrainConfig& config, const std::string& path) {
  const auto refuse = [&path](const std::string& field, const std::string& value, const std::string& valid) {
    throw UserError(path + ": the training state's " + field + " is " + value + "; valid: " + valid);
  };
  const auto count = [](long long n) { return std::to_string(n); };
  const int step = state.step;
  if (step < 0 || step > config.steps) refuse("step", count(step), "0 to train.steps = " + count(config.steps));
  // One Adam step and one weight-average update per optimiser step.
  if (state.adam_steps != step) refuse("adam_steps", count(state.adam_steps), "the step, " + count(step));
  if (state.average_sum.has_value() != (config.weight_average > 0)) {
    refuse("average", state.average_sum ? "present" : "absent",
           config.weight_average > 0 ? "present (train.weight_average > 0)" : "absent (train.weight_average = 0)");
  }
  if (state.average_sum && state.average_updates != step) {
    refuse("average_updates", count(state.average_updates), "the step, " + count(step));
  }
  if (state.observed_steps < 0 || state.observed_steps > step) {
    refuse("observed_steps", count(state.observed_steps), "0 to the step, " + count(step));
  }
  for (const auto& [name, value] : {std::pair<const char*, double>{"epoch_total", state.epoch_total},
                                    {"observed_total", state.observed_total},
                                    {"seconds", state.result.seconds}}) {
    if (!std::isfinite(value) || value < 0) refuse(name, FormatNumber(value), "a finite number >= 0");
  }
  if (state.best.has_value() != std::isfinite(state.best_score) ||
      (state.best && config.keep != KeepWeights::kBestValidation)) {
    refuse("best", state.best ? "present" : "absent",
           "present with a finite best_score, and only with train.keep = best_validation");
  }
  std::istringstream text(state.generator);
  std::mt19937_64 generator;
  text >> generator;
  if (text.fail()) refuse("generator", "not a std::mt19937_64 state", "the 313 numbers of one");
  const TrainResult& r = state.result;
  if (r.status != JobStatus::kOk || !r.reason.empty()) refuse("status", ToString(r.status), "ok (a run going on)");
  if (r.steps != step) refuse("result's steps", count(r.steps), "the step, " + count(step));
  if (r.steps_per_epoch != config.steps_per_epoch) {
    refuse("steps_per_epoch", count(r.steps_per_epoch), "the run's, " + count(config.steps_per_epoch));
  }
  const long long epochs_done = step / config.steps_per_epoch + (step == config.steps && step % config.steps_per_epoch);
  if (static_cast<long long>(r.epoch_loss.size()) != epochs_done) {
    refuse("epoch_loss", count(static_cast<long long>(r.epoch_loss.size())) + " epochs",
           count(epochs_done) + " (the epochs in " + count(step) + " steps)");
  }
  int last_epoch = 0;
  for (const ValidationRecord& v : r.validation) {
    if (v.epoch <= last_epoch || v.epoch > epochs_done) {
      refuse("validation epoch", count(v.epoch), "increasing, 1 to " + count(epochs_done));
    }
    last_epoch = v.epoch;
    // A state is saved only while training goes on: its losses are finite (a NaN here would
    // surface epochs later as "loss became nan", far from this file).
    if (!std::isfinite(v.one_step_loss) || v.one_step_loss < 0) {
      refuse("validation one-step loss of epoch " + count(v.epoch), FormatNumber(v.one_step_loss),
             "a finite number >= 0");
    }
  }
  for (size_t e = 0; e < r.epoch_loss.size(); ++e) {
    if (!std::isfinite(r.epoch_loss[e]) || r.epoch_loss[e] < 0) {
      refuse("epoch_loss[" + count(static_cast<long long>(e)) + "]", FormatNumber(r.epoch_loss[e]),
             "a finite number >= 0");
    }
  }
}

TrainResult Train(LearnedSimulator* model, const std::vector<Trajectory>& train, const std::vector<Trajectory>& valid,
                  const TrainConfig& requested, const TrainObserver& observer, int observe_every,
                  const TrainCheckpointing& checkpointing) {
  GRAIN_CHECK(!train.empty());
  std::vector<int> frames;
  for (const Trajectory& t : train) frames.push_back(static_cast<int>(t.position.size()));
  const TrainConfig config = ResolvedSchedule(requested, model->features.C, frames);
  const auto start = std::chrono::steady_clock::now();
  std::mt19937_64 generator(config.seed);
  Adam adam(model->network);
  TrainResult result;
  result.steps_per_epoch = config.steps_per_epoch;
  double epoch_total = 0, observed_total = 0;
  double best_score = std::numeric_limits<double>::infinity();
  std::optional<NetworkParameters<float>> best;  // keep: best_validation
  std::optional<WeightAverage> average;
  if (config.weight_average > 0) average.emplace(model->network, config.weight_average);
  int observed_steps = 0;
  // The gradients' norms since the last report (for the log only: not in the saved state, so
  // a resumed run's first report averages the steps since it resumed).
  double observed_grad_norm = 0;
  int grad_norm_steps = 0;
  int first_step = 0;
  double seconds_before = 0;
  if (const TrainState* state = checkpointing.resume) {
    GRAIN_CHECK(state->step >= 0 && state->step <= config.steps);
    GRAIN_CHECK(state->average_sum.has_value() == average.has_value());
    first_step = state->step;
    model->network = state->network;
    adam.Restore(state->adam_first, state->adam_second, state->adam_steps);
    std::istringstream(state->generator) >> generator;
    epoch_total = state->epoch_total;
    observed_total = state->observed_total;
    observed_steps = state->observed_steps;
    best_score = state->best_score;
    best = state->best;
    if (average) average->Restore(*state->average_sum, state->average_updates);
    result = state->result;
    seconds_before = state->result.seconds;
  }
  const auto save = [&](int steps_done) {
    TrainState state;
    state.step = steps_done;
    state.network = model->network;
    state.adam_first = adam.first();
    state.adam_second = adam.second();
    state.adam_steps = adam.steps();
    std::ostringstream text;
    text << generator;
    state.generator = text.str();
    state.epoch_total = epoch_total;
    state.observed_total = observed_total;
    state.observed_steps = observed_steps;
    state.best_score = best_score;
    state.best = best;
    if (average) {
      state.average_sum = average->sum();
      state.average_updates = average->updates();
    }
    state.result = result;
    state.result.seconds =
        seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    checkpointing.save(state);
  };
  const int epochs = (config.steps + config.steps_per_epoch - 1) / config.steps_per_epoch;
  for (int step = first_step; step < config.steps; ++step) {
    NetworkParameters<float> grad = model->network.ZerosLike();
    // bf16: this step's weights packed once for the minibatch's products (the master
    // weights, Adam and the gradients stay float32).
    std::optional<NetworkPack> pack;
    if (model->precision == Precision::kBf16) pack.emplace(PackNetwork(model->network, true));
    double loss = 0;
    for (int b = 0; b < config.batch; ++b) {
      const auto [k, t] = RandomFrame(train, model->features.C, &generator);
      // Pushed forward by 0..pushforward steps (no further back than the first C frames); the
      // generator draws nothing more without it, so such runs are as before.
      int pushed = 0;
      if (config.pushforward > 0 && step >= config.pushforward_from) {
        pushed = std::min(std::uniform_int_distribution<int>(0, config.pushforward)(generator), t - model->features.C);
      }
      if (config.unroll > 0 && step >= config.unroll_from) {
        // As many steps as the trajectory has after t, at most train.unroll.
        const int steps = std::min(config.unroll, static_cast<int>(train[k].position.size()) - 1 - t);
        loss += UnrolledSampleLoss(*model, train[k], t, steps, config, &generator, &grad, pack ? &*pack : nullptr);
        continue;
      }
      loss += SampleLoss(*model, train[k], t, config.noise_std, config.RigidLoss(), config.SquaredLoss(), &generator,
                         &grad, pack ? &*pack : nullptr, pushed, &config);
    }
    loss /= config.batch;
    if (!std::isfinite(loss)) {
      result.status = JobStatus::kFailed;
      result.reason = "the training loss became " + std::to_string(loss) + " at step " + std::to_string(step);
      break;
    }
    // Finite but past any sane range (docs/reference.md, "Training"): diverged, recorded as
    // a numerical failure rather than stored as a model.
    if (loss > kDivergedLoss) {
      result.status = JobStatus::kFailed;
      result.reason = "the training loss left the sane range: " + FormatNumber(loss) + " at step " +
                      std::to_string(step) + ", above " + FormatNumber(kDivergedLoss) + " (diverged)";
      break;
    }
    grad.Scale(1.0f / static_cast<float>(config.batch));  // the mean over the minibatch
    const double grad_norm = ClipGradientNorm(&grad, config.max_grad_norm);
    observed_grad_norm += grad_norm;
    ++grad_norm_steps;
    const int epoch = step / config.steps_per_epoch;
    const double rate = LearningRate(config.learning_rate, config.constant_epochs, config.decay, epoch);
    adam.Step(grad, rate, &model->network);
    if (average) average->Update(model->network);
    epoch_total += loss;
    result.steps = step + 1;
    observed_total += loss;
    ++observed_steps;
    if (observer && observe_every > 0 && (result.steps % observe_every == 0 || result.steps == config.steps)) {
      TrainProgress progress;
      progress.step = result.steps;
      progress.steps = config.steps;
      progress.loss = observed_total / observed_steps;
      progress.learning_rate = rate;
      progress.grad_norm = observed_grad_norm / grad_norm_steps;
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      progress.steps_per_second = (result.steps - first_step) / std::max(elapsed, 1e-9);
      progress.eta_seconds = (config.steps - result.steps) / std::max(progress.steps_per_second, 1e-9);
      observer(progress);
      observed_total = 0;
      observed_grad_norm = 0;
      grad_norm_steps = 0;
      observed_steps = 0;
    }
    // The state is saved after the step's epoch bookkeeping (below), so that a resumed run
    // takes up at the next step.
    const bool checkpoint = checkpointing.save && checkpointing.every > 0 && result.steps % checkpointing.every == 0 &&
                            result.steps < config.steps;
    const bool epoch_end = (step + 1) % config.steps_per_epoch == 0 || step + 1 == config.steps;
    if (!epoch_end) {
      if (checkpoint) save(result.steps);
      continue;
    }
    const int steps_in_epoch = step + 1 - epoch * config.steps_per_epoch;
    result.epoch_loss.push_back(epoch_total / steps_in_epoch);
    epoch_total = 0;
    const int done = epoch + 1;
    if (!valid.empty() && (done % config.validate_every == 0 || done == epochs)) {
      // With weight averaging, validation scores the averaged weights (the ones kept).
      std::optional<LearnedSimulator> averaged;
      if (average) {
        averaged = *model;
        averaged->network = average->Averaged();
      }
      const LearnedSimulator& scored = averaged ? *averaged : *model;
      result.validation.push_back(Validate(scored, valid, config, done));
      const double score = result.validation.back().rollout_mean_sinkhorn;
      if (config.keep == KeepWeights::kBestValidation && std::isfinite(score) && score < best_score) {
        best_score = score;
        best = scored.network;
        result.kept_epoch = done;
      }
    }
    if (checkpoint) save(result.steps);
  }
  if (average && average->updates() > 0 && !best) model->network = average->Averaged();
  if (best && result.status == JobStatus::kOk) {
    model->network = *best;
  } else {
    result.kept_epoch = (result.steps + config.steps_per_epoch - 1) / config.steps_per_epoch;
  }
  result.seconds = seconds_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace grain
