#pragma once
// One training sample of the GNS (docs/reference.md, "Training"; Sanchez-Gonzalez et al. 2020): C + 1
// input frames with random-walk noise on the sand and the acceleration target corrected for
// the noise of the last input position.
#include <random>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "formats/dataset.h"
#include "scene/cup.h"

namespace grain {

struct TrainingSample {
  std::vector<Positionsf> history;  // [C + 1] noisy input positions, oldest first
  Positionsf next;                  // positions at t + 1 (the cup's give its control input)
  Positionsf acceleration;          // [N,3] target p[t+1] + n_t - 2 p~[t] + p~[t-1], per frame^2
};

// Frames t - C .. t of `frames` as input and t + 1 as target. The sand's velocities get a
// random walk: per-step noise N(0, noise_std / sqrt(C)) accumulated over the C velocities, so
// the last velocity's noise has standard deviation noise_std, and integrated to positions
// (the oldest frame unperturbed). The target's next velocity is the true p[t+1] - p[t].
// Rigid particles (type 1) are not perturbed.
// Requires: C <= t, t + 1 < frames.size().
TrainingSample MakeTrainingSample(const std::vector<Positionsf>& frames, const std::vector<int>& particle_type, int t,
                                  int C, double noise_std, std::mt19937_64* generator);

// The target that puts every particle of `sample` at `next_true` (its true positions at
// t + 1) from its perturbed current position (train.noise_target: position; issue 22):
// next_true - 2 p~[t] + p~[t-1], so that Eq. (4) from the perturbed history lands on the truth.
// With `fraction` below 1 (train.restore_fraction), the blend fraction x that + (1 - fraction)
// x sample.acceleration (the velocity target): a share `fraction` of the displacement is
// undone per step, the rest left in place, as a spring of stiffness `fraction` per frame^2.
Positionsf PositionRestoringTarget(const TrainingSample& sample, const Positionsf& next_true, double fraction = 1);

// train.offset_std (issue 22): displaces each sand particle's whole input history by one draw
// o ~ N(0, offset_std^2) per axis, so its velocities are those it had and only where it is
// has changed (relative to the cup and to its neighbours), and subtracts fraction x o from the
// target: Eq. (4) from the displaced history lands the particle on the target's position plus
// (1 - fraction) o, so the model is trained to undo `fraction` of a displacement it can see
// only in the geometry, a spring of `fraction` per frame^2. Rigid particles are not moved.
// With `axis_scale`, axis d's draws have std offset_std x axis_scale(d). Draws nothing when
// offset_std is 0.
void OffsetSample(TrainingSample* sample, const std::vector<int>& particle_type, double offset_std, double fraction,
                  std::mt19937_64* generator, const Eigen::Vector3d& axis_scale = Eigen::Vector3d::Ones());

// train.rest_weight (issue 35): per particle of `trajectory`, whether it is sand at rest at
// frame t: its true velocities p[t] - p[t-1] and p[t+1] - p[t] both shorter than `speed`
// (m/frame). With `cup` (model.frame: cup, a trajectory with a cup), relative to the cup:
// each velocity less w times that of the grain glued to the cup where the particle is at t
// (cup_frame.h, `range` its fade). With `cup` and max_tilt > 0 (rad; train.rest_tilt), only
// where the effective gravity in the cup frame, (0, 0, -gravity) less w times the glued
// grain's acceleration (m/frame^2), is within max_tilt of the cup's axis pointing down: sand
// in a cup tilted past it, about to slide, is not counted at rest.
// Requires: 1 <= t, t + 1 < frames.
std::vector<char> SandAtRest(const Trajectory& trajectory, int t, double speed, const Cup* cup, double range,
                             double max_tilt = 0, double gravity = 0);

// train.onset_weight (issue 35): per particle, whether it is sand starting to move at t: its
// true velocity p[t] - p[t-1] shorter than `speed` and p[t+1] - p[t] not (relative to the
// cup with `cup`, as SandAtRest takes them): the onset of a slide, which the rest criterion
// leaves out. Requires: 1 <= t, t + 1 < frames.
std::vector<char> SandStartingToMove(const Trajectory& trajectory, int t, double speed, const Cup* cup, double range);

// train.target_average (issue 35): how much the sand's acceleration at t differs from its
// mean over the frames t - m .. t + m (those the trajectory has: frames 1 .. T - 2), per
// particle (rigid rows 0): added to a target, it replaces the acceleration of one frame by
// the window's mean, without the simulator's frame-to-frame jitter. m = 0 gives zeros.
// Requires: 1 <= t, t + 1 < frames.
Positionsf AveragedAccelerationShift(const Trajectory& trajectory, int t, int m);

}  // namespace grain
