#pragma once
// What a planner rolls a cup trajectory through (issue 5; paper Sec. III-C): a trained GNS
// (the paper's planner) or the MPM simulator itself (an oracle that needs no learning, and
// the "real" system a plan is executed in).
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
};

// The GNS from `start`, one frame of sand at rest in the cup at its rest pose (sand rows,
// type 0, first; the cup's particles after, as in the dataset). The first C + 1 frames are
// that frame (the sand at rest); the cup's particles follow the poses (Cup::At of its
// surface particles, the dataset's spacing).
std::unique_ptr<Dynamics> MakeGnsDynamics(const LearnedSimulator& model, const Positionsf& start,
                                          const std::vector<int>& particle_type, const CupConfig& cup);

// The MPM simulator: settles the sand in the cup at rest, then follows the poses.
std::unique_ptr<Dynamics> MakeMpmDynamics(const MpmConfig& config, const MpmScene& scene);

}  // namespace grain
