#pragma once
// The cup frame (model.frame: cup; issue 35; docs/reference.md, "The cup frame"): the sand
// near the cup is predicted relative to the cup's rigid motion. For a sand particle at p
// (frame t) the grain glued to the cup there moves along g_j = X_j(X_t^-1(p)) over the
// history's frames j = t - C .. t + 1 (X_j: the cup frame at pose j). Its velocities
// g_j - g_(j-1) are subtracted from the particle's velocity features and its acceleration
// g_(t+1) - 2 g_t + g_(t-1) from the target, both weighted by w: 1 within the cup's envelope
// (the solid cylinder of its outer radius and height), falling linearly to 0 at cup_range
// outside it. A network that predicts a relative acceleration of 0 thus carries sand inside
// the cup rigidly with it.
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "formats/dataset.h"
#include "models/gns/features.h"
#include "scene/cup.h"

namespace grain {

struct CupCarry {
  // Per particle: w (rigid particles 0) and its gradient with respect to the particle's
  // current position (world, per m; 0 inside the envelope and beyond the range).
  std::vector<double> weight;
  std::vector<Eigen::Vector3d> weight_gradient;
  // The glued grain's velocities g_j - g_(j-1) for the history's C velocities (oldest
  // first), and its acceleration over the step being predicted; not weighted.
  std::vector<Positionsd> velocity;  // [C] of [N, 3]
  Positionsd acceleration;           // [N, 3]
  // dg_j/dp for j = t - C .. t + 1: the rotation R_j R_t^T, the same for every particle.
  std::vector<Eigen::Matrix3d> jacobian;  // [C + 2]
};

// The weight w of a cup-frame point (and, when `gradient` is given, its gradient in the cup
// frame): 1 within the envelope, 1 - distance / range outside it, at least 0.
double EnvelopeWeight(const Cup& cup, const Eigen::Vector3d& local, double range, Eigen::Vector3d* gradient = nullptr);

// The carry of every particle of `current` (the positions at t) when the cup moves as
// `motion` (past: the C poses before now). Requires: motion.past.size() >= C.
template <class T>
CupCarry CupCarryAt(const Cup& cup, const CupMotion& motion, const Positions<T>& current,
                    const std::vector<int>& particle_type, int C, double range);

// The velocity and acceleration statistics of the training split in the cup frame, as
// ComputeMotionStatistics gives them in the world: every particle and frame, the sand's
// motion less w times the carry of the grain glued to the cup where it is at t (the rigid
// particles' and, without a cup, everything as in the world).
MotionStatistics CupFrameStatistics(const std::vector<Trajectory>& trajectories, const Cup& cup, double range);

// model.rest_statistics: the acceleration mean and std (acc_mean, acc_std; the velocity
// fields unset) of the training split's sand samples at rest, those whose velocity at t is
// shorter than `rest_speed`, in the cup frame as CupFrameStatistics takes them when `cup`
// is given, in the world otherwise; as a rollout's features flag them (features.h).
MotionStatistics RestAccelerationStatistics(const std::vector<Trajectory>& trajectories, const Cup* cup, double range,
                                            double rest_speed);

}  // namespace grain
