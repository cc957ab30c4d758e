#pragma once
// The learned simulator's step and rollout (paper Eq. 4, dt = 1 frame): the network predicts
// normalised sand accelerations; v = v_last + a, p = p_last + v. The rigid (cup) particles
// are never predicted: their positions come from the known trajectory.
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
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
  bool clamp_to_bounds = false;            // predicted sand held within features.lower .. upper
  Precision precision = Precision::kFp32;  // of the network's products in training and rollouts
                                           // (bf16 only where bf16::Available())
};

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

// Positions at t + 1 from the C + 1 frames ending at t; rigid rows are taken from
// `next_rigid` (the trajectory's positions at t + 1), sand rows predicted and, with
// clamp_to_bounds, held within the scene bounds (the next velocity, p[t+1] - p[t], then
// has no component through the wall).
Positionsf PredictNext(const LearnedSimulator& model, const std::vector<Positionsf>& history,
                       const Positionsf& next_rigid, const std::vector<int>& particle_type,
                       const NetworkPack* pack = nullptr);

// Starts from frames[0..C] and predicts the sand of every later frame, the rigid particles
// following `frames` exactly. Returns all frames (the first C + 1 as given), or, when a
// predicted frame is non-finite or has sand farther than 1 m outside the scene bounds (a
// diverged rollout), the frames before it: fewer frames than given means it diverged.
std::vector<Positionsf> Rollout(const LearnedSimulator& model, const std::vector<Positionsf>& frames,
                                const std::vector<int>& particle_type);

}  // namespace grain
