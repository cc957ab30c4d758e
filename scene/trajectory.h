#pragma once
// Cup trajectories: the training families of the paper's Appendix, and via-point
// trajectories interpolated by PCHIP for the planner (Sec. III-C, IV-C).
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/fields.h"
#include "scene/cup.h"
#include "scene/scene_config.h"

namespace grain {

enum class TrajectoryFamily {
  kCosineHold,         // cosine tilt to a random angle, hold, cosine back; noise on the
                       // rotation; random-walk translation (Appendix, 1)
  kSinusoidal,         // sinusoidal rotation and translation (Appendix, 2)
  kLinearTilt,         // tilt once each way at constant speed, translate likewise (3)
  kLinearNoiseThirds,  // thirds: translate, rotate (linear + Gaussian noise), return (4)
  kNoiseOnly,          // small Gaussian random walk in both (Sec. IV-B)
  kNoCup,              // no cup: the sand falls freely (Sec. IV-B)
};

// The names used in configs, records and job labels (ToString, EnumFromString, EnumChoices).
template <>
struct EnumNames<TrajectoryFamily> {
  static constexpr std::pair<TrajectoryFamily, const char*> kNames[] = {
      {TrajectoryFamily::kCosineHold, "cosine_hold"}, {TrajectoryFamily::kSinusoidal, "sinusoidal"},
      {TrajectoryFamily::kLinearTilt, "linear_tilt"}, {TrajectoryFamily::kLinearNoiseThirds, "linear_noise_thirds"},
      {TrajectoryFamily::kNoiseOnly, "noise_only"},   {TrajectoryFamily::kNoCup, "no_cup"}};
};

struct CupTrajectory {
  std::vector<CupPose> poses;  // [frames] pose of each frame, relative to rest
  bool cup_present = true;     // false for kNoCup
};

// A random member of `family`: `frames` poses from rest, random direction, amplitude,
// frequency and speed drawn from `seed`, then held within `limits` (ApplyLimits).
CupTrajectory MakeTrajectory(TrajectoryFamily family, int frames, uint64_t seed, const PoseLimits& limits);

// Holds a pose sequence within the bounds and rate limits: each step is clamped to the
// rate limits, each pose to the bounds, frame by frame from the first (taken as given).
void ApplyLimits(const PoseLimits& limits, std::vector<CupPose>* poses);

// The planner's trajectory: knots every frames / Q frames at 0, frames/Q, ..., frames; the
// first knot is the rest pose, the Q free via-points follow. PCHIP per channel gives the
// pose at every frame 0..frames (frames + 1 poses).
// Requires: via_points not empty, frames divisible by via_points.size().
std::vector<CupPose> ViaPointTrajectory(const std::vector<CupPose>& via_points, int frames);

}  // namespace grain
