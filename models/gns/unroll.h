#pragma once
// The adjoint of the learned simulator's rollout (issue 35; docs/reference.md, "The unrolled
// loss"): one step forward with what its backward pass needs, the step's backward pass to its
// input frames, the network's parameters and the cup's poses, and the loss of a k-step
// unroll against the simulator's frames with its gradient through the model's own
// predictions. Templated on the scalar: float for training, double for the gradient checks.
//
// What is differentiated: the network, Eq. (4), the node features (velocities, boundary
// distances, control inputs, the cup features, the cup frame's carry) and the edge features,
// in the particles' positions; with a CupMotionGradient (issue 36), the cup features, the
// carry and the contact constraint in the cup's poses too. What is held fixed: the radius
// graph within a step (piecewise constant in the positions). clamp_to_bounds has gradient 0
// where it held a component; cup_contact, when the step applies it (StepForward's
// `contact`), is differentiated by central differences where it moved a grain (elsewhere it
// is the identity). The unrolled loss never applies it (training uses the learned dynamics
// alone).
#include <type_traits>
#include <vector>

#include "common/positions.h"
#include "formats/dataset.h"
#include "models/gns/features.h"
#include "models/gns/network.h"
#include "models/gns/rollout.h"

namespace grain {

// What one step's backward pass needs.
template <class T>
struct StepTape {
  Graph graph;
  FeaturesOf<T> features;
  NetworkTape<T> network;
  std::vector<char> clamped;  // [N x 3]: 1 where clamp_to_bounds held the component
  // The contact constraint (StepForward's `contact`): the grains it moved and where the
  // learned step had put them.
  std::vector<Eigen::Index> projected;
  std::vector<Eigen::Vector3d> unprojected;
};

// PredictNext with `network` (the model's weights, or a double copy of them) and a tape;
// the contact constraint only with `contact` (and model.cup_contact: project, and a cup).
// In float it gives PredictNext's positions bit for bit. `graph`: this radius graph instead
// of the one of history.back() (the gradient checks hold it fixed, as the adjoint does).
template <class T>
Positions<T> StepForward(const LearnedSimulator& model, const NetworkParameters<T>& network,
                         const std::vector<Positions<T>>& history, const Positions<T>& next_rigid,
                         const std::vector<int>& particle_type, const CupMotion* cup, StepTape<T>* tape,
                         const NetworkPack* pack = nullptr, bool contact = false, const Graph* graph = nullptr);

// Given dL/d(the step's output positions) (`d_next`; its rigid rows are not read: they are
// the trajectory's), adds dL/d(history[k]) to (*d_history)[k] and dL/dparameters to *grad
// (null: not wanted). With `d_next_rigid` ([N, 3]), adds dL/d(next_rigid)'s rigid rows (the
// control inputs'); with `d_motion` (sized as *cup), dL/d(the cup's poses) of the cup
// features, the carry and the contact constraint (the poses' share through the cup's
// particles is the caller's: they are positions).
template <class T>
void StepBackward(const LearnedSimulator& model, const NetworkParameters<T>& network,
                  const std::vector<Positions<T>>& history, const std::vector<int>& particle_type, const CupMotion* cup,
                  const StepTape<T>& tape, const Positions<T>& d_next, std::vector<Positions<T>>* d_history,
                  NetworkParameters<T>* grad, const NetworkPack* pack = nullptr, Positions<T>* d_next_rigid = nullptr,
                  CupMotionGradient* d_motion = nullptr);

// The unrolled loss (train.unroll): from `history` (C + 1 frames ending at t, e.g. the
// truth with its training noise) the model predicts frames t + 1 .. t + k itself, the cup
// following `trajectory`, and each step j is scored against the truth shifted by `offset`
// (the last input frame's displacement, which the velocity target keeps: zero for the true
// frames) in position and velocity:
//   L = 1/k sum_j 1/(3 M) sum_(sand i, d) w_i/2 [((p^_j - p_j - o)_id / (c_j s_d))^2
//                                                + ((v^_j - v_j)_id / (j s_d))^2],
// c_j = j (j + 1) / 2, s = the model's acceleration std, M the sand's count, w_i step j's
// weights: `weights[j - 1]`, or `weights[0]` for every step when it holds one (none, or an
// empty one: 1). A constant acceleration error b gives position error b c_j and velocity
// error b j, so every term of it is (b / s)^2, the one-step L2 loss's; errors that do not
// persist (the data's jitter) shrink with j: the loss weighs persistent errors above them.
// At k = 1 it is the one-step L2 loss of the normalised acceleration. With `bounded_truth`
// (train.unroll_target: bounded) and a model with clamp_to_bounds, the sand of the input
// frames and of the targets (truth + offset) is first clamped to the scene bounds, as a
// clamped rollout's always is: a grain the simulator spilled past them starts and is scored
// where a rollout can have it (in the raw truth it enters far outside, the first step's
// clamp moves it centimetres, and the next steps score that jump). Returns L; with
// `grad`, adds dL/dparameters; with `d_history` (C + 1 of [N, 3]), sets dL/d(history) (0
// for a component the bounded mode clamped).
// Requires: t + k < the trajectory's frames, k >= 1.
template <class T>
T UnrolledLoss(const LearnedSimulator& model, const NetworkParameters<T>& network, const Trajectory& trajectory, int t,
               const std::vector<Positions<T>>& history, int k, const Positions<T>& offset,
               const std::vector<std::vector<float>>& weights, std::type_identity_t<NetworkParameters<T>>* grad,
               std::type_identity_t<std::vector<Positions<T>>>* d_history = nullptr, const NetworkPack* pack = nullptr,
               bool bounded_truth = false);

}  // namespace grain
