#pragma once
// The learned simulator's step and rollout (paper Eq. 4, dt = 1 frame): the network predicts
// normalised sand accelerations; v = v_last + a, p = p_last + v. The rigid (cup) particles
// are never predicted: their positions come from the known trajectory.
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "formats/dataset.h"
#include "models/gns/features.h"
#include "models/gns/graph.h"
#include "models/gns/model_config.h"
#include "models/gns/network.h"

namespace grain {

struct LearnedSimulator {
  NetworkParameters<float> network;
  FeatureSpec features;  // C, control inputs, R, bounds, velocity statistics
  GraphOptions graph;
  Eigen::Vector3d acc_mean = Eigen::Vector3d::Zero(), acc_std = Eigen::Vector3d::Ones();  // per frame^2
  // model.rest_statistics (features.rest_flag): those of the sand at rest, which its outputs
  // are decoded with instead.
  Eigen::Vector3d rest_acc_mean = Eigen::Vector3d::Zero(), rest_acc_std = Eigen::Vector3d::Ones();
  bool clamp_to_bounds = false;                // predicted sand held within features.lower .. upper
  Precision precision = Precision::kFp32;      // of the network's products in training and rollouts
                                               // (bf16 only where bf16::Available())
  CupContact cup_contact = CupContact::kNone;  // rollouts: sand that crossed the cup's wall put back
  double frame_seconds = 0.01;                 // s per frame (the dataset's dt), for gravity per frame^2
  // The model's frame (model.frame: cup sets features.cup_frame): the C poses before t it reads.
  int PastPoses() const { return features.cup_frame ? features.C : 0; }
};

// The cup contact constraint (model.cup_contact: project) for one sand particle over one
// step: `from` (world, m) at the cup pose `before`, `*to` the learned step's position at the
// pose `after`. A particle that crossed the cup's solid is put back on the surface of the
// side it came from, 1e-6 m off it: from the cavity (below the rim) back into the cavity; from
// outside, onto the outer wall, the bottom's underside or the rim's top (by where it came
// from; from above through the open top, onto the cavity's floor); one already inside the solid onto the nearest
// surface (as the simulator's projection does). Positions define velocities (Eq. 4), so the next velocity, p[t+1] -
// p[t], then has no component into the wall beyond the cup's own motion. Returns whether it moved the particle; a
// particle that did not cross is never moved.
bool ProjectCupContact(const Cup& cup, const PosedCup& before, const PosedCup& after, const Eigen::Vector3d& from,
                       Eigen::Vector3d* to);

// `requested`, or fp32 with a one-line notice on stderr (once per process) where this CPU
// cannot run bf16 products (bf16::Available()).
Precision UsablePrecision(Precision requested);
// The precision a model of `config` is rolled out in when `rollout` is asked for (usable here).
Precision RolloutPrecisionFor(const ModelConfig& config, RolloutPrecision rollout);

// The network's accelerations for these features, in model.precision (`pack`: the network's
// bf16 packing, made here when null and needed).
MatrixRows<float> PredictAccelerations(const LearnedSimulator& model, const Graph& graph,
                                       const MatrixRows<float>& nodes, const MatrixRows<float>& edges,
                                       const NetworkPack* pack = nullptr);

// Eq. (4) for the sand, given the network's normalised accelerations at t: a = out std + mean
// (the resting sand's with model.rest_statistics, AccelerationScale) (+ the features'
// `carried`, model.frame: cup, when not empty), v = p[t] - p[t-1] + a, p[t+1] = p[t] + v,
// held within the bounds with clamp_to_bounds; the rigid rows are `next_rigid`'s. With
// `clamped` ([N x 3], row-major), marks the components the bounds held (their gradient is 0).
template <class T>
Positions<T> IntegrateStep(const LearnedSimulator& model, const std::vector<Positions<T>>& history,
                           const Positions<T>& next_rigid, const std::vector<int>& particle_type,
                           const MatrixRows<T>& normalized, const FeaturesOf<T>& features,
                           std::vector<char>* clamped = nullptr);

// The mean and std particle i's normalised acceleration is decoded with: the resting sand's
// where the features flag it at rest (model.rest_statistics), all particles' otherwise.
template <class T>
std::pair<const Eigen::Vector3d*, const Eigen::Vector3d*> AccelerationScale(const LearnedSimulator& model,
                                                                            const FeaturesOf<T>& features,
                                                                            Eigen::Index i) {
  if (!features.resting.empty() && features.resting[static_cast<size_t>(i)]) {
    return {&model.rest_acc_mean, &model.rest_acc_std};
  }
  return {&model.acc_mean, &model.acc_std};
}

// Positions at t + 1 from the C + 1 frames ending at t; rigid rows are taken from
// `next_rigid` (the trajectory's positions at t + 1), sand rows predicted and, with
// clamp_to_bounds, held within the scene bounds (the next velocity, p[t+1] - p[t], then
// has no component through the wall).
// `cup`: the cup's pose at t and t + 1 (null when the trajectory has no cup), which the cup
// features and the contact constraint read.
Positionsf PredictNext(const LearnedSimulator& model, const std::vector<Positionsf>& history,
                       const Positionsf& next_rigid, const std::vector<int>& particle_type,
                       const NetworkPack* pack = nullptr, const CupMotion* cup = nullptr);

// Whether a trajectory has cup (rigid) particles.
bool HasCupParticles(const Trajectory& trajectory);
// The cup's pose per frame of a trajectory, or none when it has no cup particles (or no
// recorded poses): what Rollout's `poses` takes.
std::vector<CupPose> CupPosesOf(const Trajectory& trajectory);
// The cup's poses at frames t and t + 1 of a trajectory, and the `past` ones before t (at
// most t: model.frame: cup reads C); false when it has no cup.
bool CupMotionAt(const Trajectory& trajectory, int t, CupMotion* motion, int past = 0);
// The same from a rollout's poses of every frame.
CupMotion CupMotionOf(const std::vector<CupPose>& poses, int t, int past);

// Whether a predicted frame ends a rollout: non-finite, or sand farther than 1 m outside the
// scene bounds.
bool Diverged(const LearnedSimulator& model, const Positionsf& frame);

// Starts from frames[0..C] and predicts the sand of every later frame, the rigid particles
// following `frames` exactly. Returns all frames (the first C + 1 as given), or, when a
// predicted frame is non-finite or has sand farther than 1 m outside the scene bounds (a
// diverged rollout), the frames before it: fewer frames than given means it diverged.
// `poses`: the cup's pose of every frame (empty: no cup), read by the cup features and the
// contact constraint.
std::vector<Positionsf> Rollout(const LearnedSimulator& model, const std::vector<Positionsf>& frames,
                                const std::vector<int>& particle_type, const std::vector<CupPose>& poses = {});

}  // namespace grain
