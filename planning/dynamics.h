#pragma once
// What a planner rolls a cup trajectory through (issue 5; paper Sec. III-C): a trained GNS
// (the paper's planner) or the MPM simulator itself (an oracle that needs no learning, and
// the "real" system a plan is executed in).
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/positions.h"
#include "models/gns/rollout.h"
#include "models/mpm/simulator.h"
#include "scene/cup.h"

namespace grain {

class Dynamics {
 public:
  virtual ~Dynamics() = default;
  // The sand when the cup has followed `poses` (one per frame, the first the start pose).
  // Empty (0 rows) when the rollout failed numerically. Safe to call from several threads.
  virtual Positionsd FinalSand(const std::vector<CupPose>& poses) const = 0;
  // The sand at the start, in the cup.
  virtual Positionsd InitialSand() const = 0;
  virtual std::string Name() const = 0;
  // Whether FinalSandAndGradient is available (the GNS: the adjoint of its rollout; the MPM
  // has none).
  virtual bool HasGradient() const { return false; }
  // FinalSand, and dL/d(poses[t]) for every frame of a loss L of the final sand whose gradient
  // `d_loss` gives ([M, 3]; called once, with the final sand). Empty (0 rows) and *d_poses
  // untouched when the rollout failed. Throws std::logic_error without HasGradient.
  virtual Positionsd FinalSandAndGradient(const std::vector<CupPose>& poses,
                                          const std::function<Positionsd(const Positionsd&)>& d_loss,
                                          std::vector<CupPose>* d_poses) const;
};

// How a GNS dynamics computes (issue 36): its rollouts in float (the planner's), or in double
// (the gradient checks' exact arithmetic); the adjoint's checkpoints (pose_adjoint.h).
struct GnsArithmetic {
  bool in_double = false;
  int checkpoint_every = 1;
  // The gradient checks: every step's radius graph given (PoseRolloutOptions::graphs, one per
  // step of the horizon), so that central differences of J hold it as the adjoint does.
  // Such a dynamics is not safe to call from several threads.
  std::vector<Graph>* graphs = nullptr;
};

// The GNS from `start`, one frame of sand at rest in the cup at its rest pose (sand rows,
// type 0, first; the cup's particles after, as in the dataset). The first C + 1 frames are
// that frame (the sand at rest); the cup's particles follow the poses (Cup::At of its
// surface particles, the dataset's spacing).
// FinalSandAndGradient is the adjoint of that rollout (models/gns/pose_adjoint.h).
std::unique_ptr<Dynamics> MakeGnsDynamics(const LearnedSimulator& model, const Positionsf& start,
                                          const std::vector<int>& particle_type, const CupConfig& cup,
                                          const GnsArithmetic& arithmetic = {});

// The MPM simulator: settles the sand in the cup at rest, then follows the poses.
std::unique_ptr<Dynamics> MakeMpmDynamics(const MpmConfig& config, const MpmScene& scene);

}  // namespace grain
