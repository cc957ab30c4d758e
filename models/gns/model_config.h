#pragma once
// What a study says about a GNS (paper Sec. III-B, IV-B, IV-D): the model's shape and
// inputs, and how it is trained. Bound from YAML by the runner (common/fields.h).
#include <cstdint>
#include <string>

#include "common/fields.h"
#include "models/gns/graph.h"

namespace grain {

// The arithmetic of the network's Linear products (issue 14): fp32, or bf16 operands with
// float32 accumulation on AMX tiles (models/gns/bf16.h); everything else is float32 either way.
enum class Precision { kFp32, kBf16 };
template <>
struct EnumNames<Precision> {
  static constexpr std::pair<Precision, const char*> kNames[] = {{Precision::kFp32, "fp32"},
                                                                 {Precision::kBf16, "bf16"}};
};
// The precision of a model's rollouts (evaluation, planning): the model's own, or another.
enum class RolloutPrecision { kModel, kFp32, kBf16 };
template <>
struct EnumNames<RolloutPrecision> {
  static constexpr std::pair<RolloutPrecision, const char*> kNames[] = {
      {RolloutPrecision::kModel, "model"}, {RolloutPrecision::kFp32, "fp32"}, {RolloutPrecision::kBf16, "bf16"}};
};

// What the network is told about the cup's shape (issue 22; docs/reference.md, "Cup features"):
// nothing but its particles (none, the paper), or per sand particle the signed distance to
// the cup's solid from its analytic shape and the frame's pose, that surface's outward
// normal and the cup's displacement there over the step (distance).
enum class CupFeatures { kNone, kDistance };
template <>
struct EnumNames<CupFeatures> {
  static constexpr std::pair<CupFeatures, const char*> kNames[] = {{CupFeatures::kNone, "none"},
                                                                   {CupFeatures::kDistance, "distance"}};
};
// A contact constraint applied after each learned step of a rollout (issue 22): none (the
// learned dynamics alone), or project: sand that crossed the cup's wall is put back on the
// side it came from, as the simulator's boundary does.
enum class CupContact { kNone, kProject };
template <>
struct EnumNames<CupContact> {
  static constexpr std::pair<CupContact, const char*> kNames[] = {{CupContact::kNone, "none"},
                                                                  {CupContact::kProject, "project"}};
};

// The frame the sand's motion is predicted in (issue 35; docs/reference.md, "The cup frame"):
// world (the paper), or cup: sand within the cup's envelope (fading to 0 over cup_range
// outside it) is predicted relative to the cup's rigid motion: its velocity features less
// the velocities of a grain glued to the cup where it is, its target less that grain's
// acceleration, which a rollout adds back.
enum class Frame { kWorld, kCup };
template <>
struct EnumNames<Frame> {
  static constexpr std::pair<Frame, const char*> kNames[] = {{Frame::kWorld, "world"}, {Frame::kCup, "cup"}};
};

struct ModelConfig {
  int K = 10;                              // message-passing steps (paper ablation: 1..10)
  int C = 5;                               // velocities in the history (paper ablation: 1..5)
  bool control_inputs = true;              // the rigid particles' next displacement as a node input
  int latent = 128;                        // latent size of nodes and edges
  int hidden = 128;                        // MLP hidden width
  int hidden_layers = 2;                   // hidden layers per MLP
  GraphOptions graph;                      // connectivity radius, self edges, neighbour cap
  double boundary_range = 0;               // m: the boundary features see the scene's walls and floor
                                           // this far, [p - lower, upper - p] / range clipped to
                                           // [-1, 1]; 0: R (paper). Sand falls about 0.02 m a frame
                                           // when it reaches the floor, more than R = 0.015 m.
  bool clamp_to_bounds = false;            // rollout: hold predicted sand within the scene bounds
                                           // (the container's walls and floor), as the simulator's
                                           // boundaries hold it; false: the paper's Eq. (4) alone
  Precision precision = Precision::kFp32;  // training's and, by default, rollouts' products;
                                           // part of the train job's hash only when bf16
  RolloutPrecision rollout_precision = RolloutPrecision::kModel;  // evaluation's and planning's
                                                                  // rollouts; not part of the
                                                                  // train job's hash
  CupFeatures cup_features = CupFeatures::kNone;                  // the cup's shape as node input; part of the
                                                                  // train job's hash only when not none
  double cup_range = 0;                                           // m over which the cup features see the cup's
                                                                  // surface; 0: the connectivity radius R
  CupContact cup_contact = CupContact::kNone;                     // rollouts only: not part of the train job's
                                                                  // hash; of the evaluate and plan ones when on
  Frame frame = Frame::kWorld;                                    // world (paper) or cup; part of the train
                                                                  // job's hash only when cup
  bool rest_statistics = false;  // sand at rest in the model's frame (last input velocity shorter than
                                 // rest_speed) normalised by its own acceleration statistics (issue 35)
  double rest_speed = 1e-4;      // m/frame, for rest_statistics

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    // A new option leaves the models from before it at their addresses (Hash, common/fields.h).
    const ModelConfig defaults;
    const bool reads_cup_range = self.cup_features != CupFeatures::kNone || self.frame == Frame::kCup;
    v.Field("K", self.K, "message-passing steps", Bounds::Closed(1, 64));
    v.Field("C", self.C, "previous velocities in the node input", Bounds::Closed(1, 16));
    v.Field("control_inputs", self.control_inputs, "the cup particles' next displacement as a node input");
    v.Field("latent", self.latent, "latent size of nodes and edges", Bounds::Closed(1, 4096));
    v.Field("hidden", self.hidden, "hidden width of every MLP", Bounds::Closed(1, 4096));
    v.Field("hidden_layers", self.hidden_layers, "hidden layers of every MLP", Bounds::Closed(1, 8));
    v.Section("graph", self.graph, "the radius graph");
    v.Field("boundary_range", self.boundary_range,
            "m over which the boundary features see the scene bounds (0: the connectivity radius, paper)",
            Bounds::AtLeast(0));
    v.Field("clamp_to_bounds", self.clamp_to_bounds,
            "rollout: hold predicted sand within the scene bounds (false: Eq. 4 alone, paper)");
    v.Field("precision", self.precision,
            "fp32, or bf16: every Linear's products in bfloat16 with float32 accumulation (AMX; fp32 with a notice "
            "where the CPU has none), in training and rollouts",
            Hash::OmitWhen(self.precision == defaults.precision));
    v.Field("rollout_precision", self.rollout_precision,
            "model (as model.precision), fp32 or bf16: the products of the evaluation's and planning's rollouts, "
            "e.g. an fp32 model rolled out in bf16; the model is trained the same",
            Hash::Never());
    v.Field("cup_features", self.cup_features,
            "none (the cup as particles only, paper) or distance: per sand particle the signed distance to the cup's "
            "solid (analytic shape at the frame's pose) in units of cup_range clipped to [-1, 1], the surface's "
            "outward normal and the cup's displacement there over the step, both faded to 0 at cup_range",
            Hash::OmitWhen(self.cup_features == defaults.cup_features));
    v.Field("cup_range", self.cup_range,
            "m over which the cup features see the cup's surface (0: the connectivity radius)",
            Bounds::AtLeast(0) | Hash::OmitWhen(!reads_cup_range || self.cup_range == 0));
    v.Field("cup_contact", self.cup_contact,
            "rollouts: none (the learned dynamics alone) or project (after each step, sand that crossed the cup's "
            "wall is put back on the side it came from); the model is trained the same",
            Hash::Never());
    v.Field("frame", self.frame,
            "world (the paper) or cup: sand within the cup's envelope, fading to 0 over cup_range outside it, is "
            "predicted relative to the cup's rigid motion (velocity features less a grain glued to the cup's, target "
            "less that grain's acceleration, added back in rollouts; normalised by the training split's statistics "
            "in that frame)",
            Hash::OmitWhen(self.frame == defaults.frame));
    v.Field("rest_statistics", self.rest_statistics,
            "false (the paper) or true: sand whose last input velocity in the model's frame is shorter than "
            "rest_speed (at rest: a node feature says so) has its acceleration normalised by the training split's "
            "statistics of such sand instead of all particles': the decoder's output is scaled by their std and "
            "shifted by their mean, and the one-step target normalised alike",
            Hash::OmitWhen(!self.rest_statistics));
    v.Field("rest_speed", self.rest_speed, "m per frame below which sand is at rest for rest_statistics",
            Bounds::Positive() | Hash::OmitWhen(!self.rest_statistics || self.rest_speed == defaults.rest_speed));
  }
  // The precision rollouts use.
  Precision RolloutArithmetic() const {
    if (rollout_precision == RolloutPrecision::kModel) return precision;
    return rollout_precision == RolloutPrecision::kBf16 ? Precision::kBf16 : Precision::kFp32;
  }
};

// The training loss (paper Sec. IV-B): L_g over the sand, L_g+r over sand and cup.
enum class Loss { kGranular, kGranularRigid };
template <>
struct EnumNames<Loss> {
  static constexpr std::pair<Loss, const char*> kNames[] = {{Loss::kGranular, "granular"},
                                                            {Loss::kGranularRigid, "granular_rigid"}};
};
// The norm of the loss: l1 (the paper's), l2 (the mean squared error of DeepMind's GNS).
enum class LossNorm { kL1, kL2 };
template <>
struct EnumNames<LossNorm> {
  static constexpr std::pair<LossNorm, const char*> kNames[] = {{LossNorm::kL1, "l1"}, {LossNorm::kL2, "l2"}};
};
// Which weights a training keeps.
enum class KeepWeights { kLast, kBestValidation };
template <>
struct EnumNames<KeepWeights> {
  static constexpr std::pair<KeepWeights, const char*> kNames[] = {{KeepWeights::kLast, "last"},
                                                                   {KeepWeights::kBestValidation, "best_validation"}};
};

// What the target of a perturbed sample (noise, pushforward) restores: the true next
// velocity (DeepMind's GNS: a displaced particle stays displaced) or the true next position
// (the displacement undone in one step; issue 22).
enum class NoiseTarget { kVelocity, kPosition };
template <>
struct EnumNames<NoiseTarget> {
  static constexpr std::pair<NoiseTarget, const char*> kNames[] = {{NoiseTarget::kVelocity, "velocity"},
                                                                   {NoiseTarget::kPosition, "position"}};
};

// How train.offset_std spreads over the axes: the same in each (isotropic) or in proportion
// to each axis's acceleration std over the largest (acceleration), so that the restoring
// target weighs alike in every normalised axis (issue 22).
enum class OffsetAxes { kIsotropic, kAcceleration };
template <>
struct EnumNames<OffsetAxes> {
  static constexpr std::pair<OffsetAxes, const char*> kNames[] = {{OffsetAxes::kIsotropic, "isotropic"},
                                                                  {OffsetAxes::kAcceleration, "acceleration"}};
};

// Which frame's loss weights (rest_weight, cup_weight) an unrolled sample's steps take
// (issue 35): those of its first frame for every step (start), or each step its own from the
// truth (each_step: a grain weighs as at rest only over the steps it is at rest).
enum class UnrollWeights { kStart, kEachStep };
template <>
struct EnumNames<UnrollWeights> {
  static constexpr std::pair<UnrollWeights, const char*> kNames[] = {{UnrollWeights::kStart, "start"},
                                                                     {UnrollWeights::kEachStep, "each_step"}};
};

// What an unrolled step is scored against (issue 35): the simulator's frames as they are
// (truth), or clamped to the scene bounds a model with clamp_to_bounds is held to (bounded:
// sand the simulator spilled past them scores only what a clamped rollout can follow).
enum class UnrollTarget { kTruth, kBounded };
template <>
struct EnumNames<UnrollTarget> {
  static constexpr std::pair<UnrollTarget, const char*> kNames[] = {{UnrollTarget::kTruth, "truth"},
                                                                    {UnrollTarget::kBounded, "bounded"}};
};

struct TrainConfig {
  Loss loss = Loss::kGranular;         // granular: L_g (sand only); granular_rigid: L_g+r
  LossNorm loss_norm = LossNorm::kL1;  // l1: mean absolute error (paper); l2: mean squared
                                       // error (DeepMind's GNS)
  int steps = 2000;                    // optimiser steps in all (unless epochs > 0)
  int epochs = 0;                      // > 0: train this many epochs instead (steps = epochs x
                                       // steps per epoch), the paper's measure
  int steps_per_epoch = 100;           // steps between learning-rate updates and records; 0: one
                                       // pass over the training samples (frames / batch), the
                                       // paper's epoch
  int batch = 2;                       // graphs per minibatch
  double learning_rate = 1e-4;
  int constant_epochs = 500;  // epochs at the initial rate, then x decay per epoch
  double decay = 0.997;
  double noise_std = 3e-4;                // random-walk noise: std of the last input velocity (m/frame)
  bool normalize_with_noise = false;      // velocity and acceleration statistics widened by the
                                          // noise, sqrt(std^2 + noise_std^2) per axis, as
                                          // DeepMind's GNS does; false: the dataset's (paper)
  int validate_every = 5;                 // epochs between validation records
  int validation_samples = 16;            // one-step samples of the validation loss
  int validation_rollouts = 1;            // validation trajectories rolled out for the rollout metric
  double weight_average = 0;              // > 0: validate and keep an exponential moving average of
                                          // the weights with this decay per step (e.g. 0.999); 0: off
  KeepWeights keep = KeepWeights::kLast;  // last: the weights after the last step; best_validation:
                                          // those of the validation record with the lowest mean
                                          // per-frame rollout S_eps (model selection)
  uint64_t seed = 1;                      // initial weights, samples and noise
  int checkpoint_every = 500;             // steps between saved training states, from which a killed
                                          // job resumes (0: none); not part of the model, nor of its hash
  int pushforward = 0;                    // > 0: a sample's input frames are the model's own prediction over k
                                          // steps from the truth, k uniform in 0..pushforward (Brandstetter et
                                          // al. 2022), no gradient through them; 0: the true frames (paper)
  int pushforward_from = 0;               // the optimiser step from which samples are pushed forward
  NoiseTarget noise_target = NoiseTarget::kVelocity;  // what a perturbed sample's target restores
  double restore_fraction = 1;                        // with noise_target: position, the share of the displacement
                                                      // undone in one step (1: all of it; 0: the velocity target)
  double offset_std = 0;                              // m: each sand particle's whole input history displaced by one
                                                      // draw per axis (velocities unchanged); 0: none (paper)
  double offset_restore = 1;                          // the share of that offset the target undoes in one step
  OffsetAxes offset_axes = OffsetAxes::kIsotropic;    // the offset's spread per axis
  double cup_weight = 1;                              // the loss weight of sand within R of the cup's solid (1: as
                                                      // the rest, paper)
  double rest_weight = 1;    // the loss weight of sand at rest (in the model's frame; issue 35); 1: as the rest
  double rest_speed = 1e-4;  // m/frame: sand at rest has true speeds at t and t + 1 below this
  double onset_weight = 1;   // the loss weight of sand starting to move (below rest_speed at t, not at
                             // t + 1; issue 35); 1: as the rest
  double rest_tilt = 0;      // degrees > 0 (model.frame: cup): and the effective gravity in the cup
                             // frame within this of the cup's axis; 0: the speeds alone
  int target_average = 0;    // > 0: one-step targets are the sand's acceleration averaged over frames
                             // t - m .. t + m (the data's jitter taken out); 0: frame t's (paper)
  int unroll = 0;            // > 0: samples are k-step unrolls of the model scored in position and
                             // velocity at each step, the gradient through its own predictions
                             // (models/gns/unroll.h); 0: one-step samples (paper)
  int unroll_from = 0;       // the optimiser step from which samples are unrolled
  UnrollWeights unroll_weights = UnrollWeights::kStart;  // the loss weights of each unrolled step
  UnrollTarget unroll_target = UnrollTarget::kTruth;     // what an unrolled step is scored against
  double max_grad_norm = 0;  // > 0: a minibatch gradient longer than this (L2 over every parameter)
                             // is scaled to it; 0: never (paper)

  bool RigidLoss() const { return loss == Loss::kGranularRigid; }
  bool SquaredLoss() const { return loss_norm == LossNorm::kL2; }
  bool IsValid(std::string* why) const {
    if (!FieldsValid(*this, why)) return false;
    if (restore_fraction != 1 && noise_target != NoiseTarget::kPosition) {
      if (why) *why = "restore_fraction applies with noise_target: position (noise_target is velocity)";
      return false;
    }
    if (unroll == 0 && unroll_target != UnrollTarget::kTruth) {
      if (why) *why = "unroll_target: bounded applies with unroll > 0 (unroll is 0)";
      return false;
    }
    if (unroll > 0 &&
        (loss_norm != LossNorm::kL2 || noise_target != NoiseTarget::kVelocity || offset_std != 0 || pushforward != 0)) {
      if (why) {
        *why =
            "unroll > 0 scores squared errors of the unrolled frames from the noisy truth: it needs loss_norm: l2, "
            "noise_target: velocity, offset_std: 0 and pushforward: 0";
      }
      return false;
    }
    return true;
  }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    // A new option leaves the models from before it at their addresses (Hash, common/fields.h).
    const TrainConfig defaults;
    const bool rest_weighted = self.rest_weight != 1 || self.onset_weight != 1;
    v.Field("loss", self.loss, "granular (L_g, sand only) or granular_rigid (L_g+r, sand and cup)");
    v.Field("loss_norm", self.loss_norm,
            "l1 (mean absolute error of the normalised accelerations, paper) or l2 (mean squared error, DeepMind's "
            "GNS)");
    v.Field("steps", self.steps, "optimiser steps (unless epochs > 0)", Bounds::AtLeast(1));
    v.Field("epochs", self.epochs, "> 0: train this many epochs (steps = epochs x steps_per_epoch)",
            Bounds::AtLeast(0));
    v.Field("steps_per_epoch", self.steps_per_epoch,
            "steps per epoch (0: one pass over the training samples, frames / batch)", Bounds::AtLeast(0));
    v.Field("batch", self.batch, "graphs per minibatch", Bounds::AtLeast(1));
    v.Field("learning_rate", self.learning_rate, "Adam's initial learning rate", Bounds::Positive());
    v.Field("constant_epochs", self.constant_epochs, "epochs before the rate decays", Bounds::AtLeast(0));
    v.Field("decay", self.decay, "learning-rate factor per epoch after that", Bounds::Closed(0, 1));
    // Upper bounds (issue 37): the sand moves about 1e-3 m a frame; past these a training
    // only learns its own noise (a loss of 4e12 at noise_std 1e9).
    v.Field("noise_std", self.noise_std, "random-walk noise std of the last velocity, m per frame",
            Bounds::Closed(0, 0.1));
    v.Field("normalize_with_noise", self.normalize_with_noise,
            "normalise velocities and accelerations by sqrt(std^2 + noise_std^2) (DeepMind's GNS) rather than the "
            "dataset's std (paper)");
    v.Field("validate_every", self.validate_every, "epochs between validation records", Bounds::AtLeast(1));
    v.Field("validation_samples", self.validation_samples, "samples of the validation one-step loss",
            Bounds::AtLeast(1));
    v.Field("validation_rollouts", self.validation_rollouts, "validation trajectories rolled out (0: none)",
            Bounds::AtLeast(0));
    v.Field("weight_average", self.weight_average,
            "decay per step of an exponential moving average of the weights, which validation scores and training "
            "keeps (0: off, the paper; e.g. 0.999)",
            Bounds::Closed(0, 0.999999));
    v.Field("keep", self.keep,
            "last (the final weights) or best_validation (the weights of the validation record with the lowest mean "
            "per-frame rollout S_eps)");
    v.Field("seed", self.seed, "seed of the weights, samples and noise", Bounds::AtLeast(0));
    v.Field("pushforward", self.pushforward,
            "> 0: each sample's inputs are the model's own prediction over k steps from the true frames, k uniform in "
            "0..pushforward, without gradient through them (the pushforward trick); 0: the true frames (paper)",
            Bounds::Closed(0, 64) | Hash::OmitWhen(self.pushforward == 0));
    v.Field("pushforward_from", self.pushforward_from, "the optimiser step from which samples are pushed forward",
            Bounds::AtLeast(0) | Hash::OmitWhen(self.pushforward == 0 || self.pushforward_from == 0));
    v.Field("noise_target", self.noise_target,
            "what the target of a perturbed sample (noise, pushforward) restores: velocity (the true next velocity, "
            "DeepMind's GNS) or position (the true next position: the displacement undone in one step)",
            Hash::OmitWhen(self.noise_target == defaults.noise_target));
    v.Field("restore_fraction", self.restore_fraction,
            "with noise_target: position, the share of a perturbed particle's displacement its target undoes in one "
            "step (1: all, the true next position; 0.1: a tenth per step, a spring of 0.1 per frame^2)",
            Bounds::Closed(0, 1) | Hash::OmitWhen(self.restore_fraction == 1));
    v.Field("offset_std", self.offset_std,
            "m: each sand particle's whole input history displaced by one N(0, offset_std^2) draw per axis, its "
            "velocities unchanged, so that only the geometry shows it (0: none, the paper)",
            Bounds::Closed(0, 1) | Hash::OmitWhen(self.offset_std == 0));
    v.Field("offset_restore", self.offset_restore,
            "the share of that displacement the target undoes in one step (a spring of offset_restore per frame^2)",
            Bounds::Closed(0, 1) | Hash::OmitWhen(self.offset_std == 0 || self.offset_restore == 1));
    v.Field("offset_axes", self.offset_axes,
            "isotropic (offset_std on every axis) or acceleration (offset_std times each axis's acceleration std over "
            "the largest, so the target's share is alike in every normalised axis)",
            Hash::OmitWhen(self.offset_std == 0 || self.offset_axes == defaults.offset_axes));
    v.Field("cup_weight", self.cup_weight,
            "the loss weight of each sand particle within the connectivity radius R of the cup's solid at its "
            "sample's frame, the others 1 (1: all alike, the paper)",
            Bounds::Open(0, 1e6) | Hash::OmitWhen(self.cup_weight == 1));
    v.Field("rest_weight", self.rest_weight,
            "the loss weight of each sand particle at rest, whose true speed at t and at t + 1 (relative to the cup's "
            "carry with model.frame: cup) is below rest_speed, the others 1 (1: all alike, the paper)",
            Bounds::Open(0, 1e6) | Hash::OmitWhen(self.rest_weight == 1));
    v.Field("rest_speed", self.rest_speed, "m per frame below which a sand particle is at rest, for rest_weight",
            Bounds::Positive() | Hash::OmitWhen(!rest_weighted || self.rest_speed == defaults.rest_speed));
    v.Field("onset_weight", self.onset_weight,
            "the loss weight of sand starting to move: its true speed (relative to the cup with model.frame: cup) "
            "below rest_speed into t and not out of it, the onset of a slide (1: as the rest)",
            Bounds::Closed(0, 1e6) | Hash::OmitWhen(self.onset_weight == 1));
    v.Field("rest_tilt", self.rest_tilt,
            "degrees > 0 (with model.frame: cup): sand counts at rest for rest_weight only where the effective "
            "gravity in the cup frame (gravity less the cup's acceleration there) is within this angle of the cup's "
            "axis, so that sand in a cup tilted past it, about to slide, is not (0: the speeds alone)",
            Bounds::Closed(0, 180) | Hash::OmitWhen(self.rest_weight == 1 || self.rest_tilt == 0));
    v.Field("target_average", self.target_average,
            "m > 0: each one-step target is the sand's true acceleration averaged over frames t - m .. t + m instead "
            "of frame t's (the simulator's frame-to-frame jitter taken out); 0: frame t's (the paper)",
            Bounds::Closed(0, 32) | Hash::OmitWhen(self.target_average == 0));
    v.Field("unroll", self.unroll,
            "> 0: each sample is a k-step unroll of the model from the noisy true frames, its squared position and "
            "velocity errors at every step scored (normalised so that a constant acceleration error weighs as in the "
            "one-step loss) with the gradient through its own predictions; 0: one-step samples (the paper)",
            Bounds::Closed(0, 64) | Hash::OmitWhen(self.unroll == 0));
    v.Field("unroll_from", self.unroll_from, "the optimiser step from which samples are unrolled",
            Bounds::AtLeast(0) | Hash::OmitWhen(self.unroll == 0 || self.unroll_from == 0));
    v.Field("unroll_weights", self.unroll_weights,
            "the loss weights (rest_weight, cup_weight) of an unrolled sample's steps: start (its first frame's for "
            "every step) or each_step (each step's own, from the truth at the step's start)",
            Hash::OmitWhen(self.unroll == 0 || self.unroll_weights == defaults.unroll_weights));
    v.Field("unroll_target", self.unroll_target,
            "what an unrolled step is scored against: truth (the simulator's frames) or bounded (those frames "
            "clamped to the scene bounds, as a model with clamp_to_bounds is: sand the simulator spilled past them "
            "scores only what a clamped rollout can follow)",
            Hash::OmitWhen(self.unroll_target == defaults.unroll_target));
    v.Field("max_grad_norm", self.max_grad_norm,
            "> 0: a minibatch gradient whose L2 norm over every parameter exceeds this is scaled to it before Adam's "
            "step; 0: never (the paper)",
            Bounds::AtLeast(0) | Hash::OmitWhen(self.max_grad_norm == 0));
    v.Field("checkpoint_every", self.checkpoint_every,
            "steps between saved training states a killed job resumes from (0: none); the model is the same either "
            "way",
            Bounds::AtLeast(0) | Hash::Never());
  }
};

}  // namespace grain
