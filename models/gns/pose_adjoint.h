#pragma once
// The learned simulator rolled out along the cup's poses, as a planner drives it, and the
// adjoint of that rollout (issue 36; docs/reference.md, "Planning by gradients"): dL/d(the
// cup's pose at every frame) for a loss L of the last frame, by reverse mode over time.
//
// Each step's share is unroll.h's StepBackward (the radius graph held fixed within a step:
// it is piecewise constant in the positions); the poses enter through the cup's particles
// (their positions, velocities, control inputs and edges, CupPlacement::Backward), the cup
// features, the cup frame's carry and the contact constraint (StepBackward's d_motion).
// Memory: the backward sweep recomputes each step's forward, with its tape, from stored
// positions, so it holds positions (frames x particles), never every step's activations.
#include <functional>
#include <vector>

#include "common/positions.h"
#include "models/gns/network.h"
#include "models/gns/rollout.h"
#include "scene/cup.h"

namespace grain {

// The cup's particles carried to a pose from where they are in a start frame at the rest
// pose (the planner's frames: the sand at rest, the cup following the plan).
class CupPlacement {
 public:
  // Requires: particle_type of start.rows(); cup rows (type != 0) anywhere.
  CupPlacement(const Positionsf& start, const std::vector<int>& particle_type, const CupConfig& cup);
  // The start frame with its cup rows at `pose` (placed in double, then rounded to T).
  template <class T = float>
  Positions<T> Frame(const CupPose& pose) const;
  // dL/d(pose) given dL/d(the frame's positions) (its cup rows; the sand rows are not read):
  // d x / d translation = e_y, d x / d rotation = e_x x (x - pivot).
  template <class T>
  CupPose Backward(const CupPose& pose, const Positions<T>& d_frame) const;
  const Positionsf& start() const { return start_; }
  const std::vector<int>& particle_type() const { return type_; }

 private:
  Positionsf start_;
  std::vector<int> type_;
  Cup cup_;
  std::vector<int> rigid_;              // the cup rows
  std::vector<Eigen::Vector3d> local_;  // their cup-frame positions
};

struct PoseRolloutOptions {
  // Steps between stored windows of C + 1 frames. 1: every frame is stored and each step is
  // recomputed once, with its tape, in the backward sweep. k > 1: a window every k steps, and
  // each segment's frames recomputed once more (without tapes) before its steps run backward:
  // about (H / k) (C + 1) + k frames held instead of H, for H more steps.
  int checkpoint_every = 1;
  // The gradient checks' fixed graphs: when empty, the forward sweep records each step's
  // radius graph here; when it holds one per step, the steps use them instead of building
  // their own, so that central differences of the rollout hold the graph as the adjoint does.
  // Not for concurrent calls (one vector, written when recording); a rollout that diverges
  // while recording leaves it empty.
  std::vector<Graph>* graphs = nullptr;
};

// What one rollout and its adjoint did.
struct PoseRolloutCost {
  long long forward_steps = 0;  // model steps without a tape (the rollout, segments recomputed)
  long long taped_steps = 0;    // steps recomputed with a tape and run backward
  long long peak_frames = 0;    // [N, 3] arrays of positions and their gradients held at once, at most
};

// Rolls `model` (its weights as `network`: model.network, or a double copy for the gradient
// checks) out along `poses` (one per frame): the first C + 1 frames are the placement's start
// with its cup at poses[0..C], each later frame predicted (StepForward with the contact
// constraint, as PredictNext) with the cup at its pose; Rollout(model, frames, type, poses)
// over those frames gives the same positions bit for bit in float. Returns the last frame, or
// 0 rows when a frame diverged (Diverged). With `d_last` and `d_poses`: d_last is called once
// with the last frame and returns dL/d(it) ([N, 3]), and *d_poses gets dL/d(poses[t]) for every
// t (0 where nothing read the pose). `pack`: the bf16 packing with its backward products
// (PackNetwork(network, true)), needed when model.precision is bf16 and T float.
template <class T>
Positions<T> RolloutAlongPoses(const LearnedSimulator& model, const NetworkParameters<T>& network,
                               const CupPlacement& placement, const std::vector<CupPose>& poses,
                               const std::function<Positions<T>(const Positions<T>&)>& d_last = {},
                               std::vector<CupPose>* d_poses = nullptr, const PoseRolloutOptions& options = {},
                               const NetworkPack* pack = nullptr, PoseRolloutCost* cost = nullptr);

}  // namespace grain
