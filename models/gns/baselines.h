#pragma once
// The cheap predictions a learned simulator must beat (issue 10): from frame `start` of a
// recorded trajectory on, the sand as it would be if nothing moved it, or if it moved
// with the cup as one rigid body. Scored like a rollout (evaluate.h, ScoreSandFrames).
#include <vector>

#include "common/positions.h"
#include "formats/dataset.h"
#include "scene/cup.h"

namespace grain {

// The sand (type 0) of frames start + 1, ..., T - 1, left where it is at `start`.
// Requires: 0 <= start < T - 1.
std::vector<Positionsd> AtRestSand(const Trajectory& truth, int start);

// The sand of frames start + 1, ..., T - 1 carried rigidly with the cup from `start`: each
// grain keeps its cup-frame coordinates at frame `start` and follows the recorded pose.
// A trajectory with no cup (or no poses) gives the at-rest prediction.
// Requires: 0 <= start < T - 1.
std::vector<Positionsd> RigidSand(const Trajectory& truth, int start, const Cup& cup);

}  // namespace grain
