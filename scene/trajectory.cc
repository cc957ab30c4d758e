#include "scene/trajectory.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "common/error.h"
#include "scene/pchip.h"

namespace grain {
namespace {

constexpr double kDegree = M_PI / 180;
constexpr double kPourAngle = 1.6;  // rad; a cup filled to 40 % pours past about 90 degrees

double Uniform(std::mt19937_64& generator, double low, double high) {
  return std::uniform_real_distribution<double>(low, high)(generator);
}
double Normal(std::mt19937_64& generator, double std) { return std::normal_distribution<double>(0.0, std)(generator); }
double RandomSign(std::mt19937_64& generator) { return std::bernoulli_distribution(0.5)(generator) ? 1.0 : -1.0; }

// 0 -> +a -> -a -> 0, piecewise linear over [0, 1].
double TiltOnceEachWay(double a, double s) {
  if (s < 0.25) return 4 * a * s;
  if (s < 0.75) return a * (1 - 4 * (s - 0.25));
  return -a * (1 - 4 * (s - 0.75));
}

std::vector<CupPose> Generate(TrajectoryFamily family, int frames, std::mt19937_64& generator,
                              const PoseLimits& limits) {
  std::vector<CupPose> poses(frames);
  const double last = std::max(frames - 1, 1);
  switch (family) {
    case TrajectoryFamily::kCosineHold: {
      // Past about 1.6 rad (90 degrees) the cup pours; amplitudes start there.
      const double angle = RandomSign(generator) * Uniform(generator, kPourAngle, 0.8 * limits.max_rotation);
      const double up = std::round(Uniform(generator, 0.2, 0.35) * frames);
      const double hold = std::round(Uniform(generator, 0.1, 0.2) * frames);
      const double down = std::round(Uniform(generator, 0.2, 0.35) * frames);
      double translation = 0;
      for (int t = 0; t < frames; ++t) {
        double rotation = 0;
        if (t < up) {
          rotation = angle * 0.5 * (1 - std::cos(M_PI * t / up));
        } else if (t < up + hold) {
          rotation = angle;
        } else if (t < up + hold + down) {
          rotation = angle * 0.5 * (1 + std::cos(M_PI * (t - up - hold) / down));
        }
        if (t > 0) {
          rotation += Normal(generator, 0.01);
          translation += Normal(generator, 5e-4);
        }
        poses[t] = {rotation, translation};
      }
      break;
    }
    case TrajectoryFamily::kSinusoidal: {
      const double angle = RandomSign(generator) * Uniform(generator, kPourAngle, 0.8 * limits.max_rotation);
      // At most as many cycles as the rotation rate limit allows at this amplitude.
      const double most_cycles = limits.max_rotation_rate * last / (2 * M_PI * std::abs(angle));
      const double rotation_cycles = Uniform(generator, 0.5, std::max(0.5, std::min(1.5, most_cycles)));
      const double shift = RandomSign(generator) * Uniform(generator, 0.2, 0.8) * limits.max_translation;
      const double translation_cycles = Uniform(generator, 0.5, 2.0);
      for (int t = 0; t < frames; ++t) {
        poses[t] = {angle * std::sin(2 * M_PI * rotation_cycles * t / last),
                    shift * std::sin(2 * M_PI * translation_cycles * t / last)};
      }
      break;
    }
    case TrajectoryFamily::kLinearTilt: {
      const double angle =
          RandomSign(generator) * std::min(Uniform(generator, 0.025, 0.04) * frames / 4, 0.8 * limits.max_rotation);
      const double shift =
          RandomSign(generator) * std::min(Uniform(generator, 1e-4, 5e-4) * frames / 4, 0.8 * limits.max_translation);
      for (int t = 0; t < frames; ++t) {
        const double s = t / last;
        poses[t] = {TiltOnceEachWay(angle, s), TiltOnceEachWay(shift, s)};
      }
      break;
    }
    case TrajectoryFamily::kLinearNoiseThirds: {
      const int third = frames / 3;
      const double velocity = RandomSign(generator) * Uniform(generator, 1e-4, 6e-4);  // m/frame
      const double rate = RandomSign(generator) * Uniform(generator, 0.018, 0.028);    // rad/frame
      CupPose pose;
      for (int t = 1; t < frames; ++t) {
        if (t <= third) {
          pose.translation += velocity + Normal(generator, 1e-3);
        } else if (t <= 2 * third) {
          pose.rotation += rate + Normal(generator, 1 * kDegree);
        } else {
          // Straight back to rest over the last third.
          const double remaining = frames - t;  // frames left including this one
          pose.translation -= pose.translation / remaining;
          pose.rotation -= pose.rotation / remaining;
        }
        poses[t] = pose;
      }
      break;
    }
    case TrajectoryFamily::kNoiseOnly: {
      CupPose pose;
      for (int t = 1; t < frames; ++t) {
        pose.rotation += Normal(generator, 0.005);
        pose.translation += Normal(generator, 2e-4);
        poses[t] = pose;
      }
      break;
    }
    case TrajectoryFamily::kNoCup:
      break;
  }
  return poses;
}

}  // namespace

void ApplyLimits(const PoseLimits& limits, std::vector<CupPose>* poses) {
  for (size_t t = 1; t < poses->size(); ++t) {
    const CupPose& previous = (*poses)[t - 1];
    CupPose& pose = (*poses)[t];
    pose.rotation = previous.rotation +
                    std::clamp(pose.rotation - previous.rotation, -limits.max_rotation_rate, limits.max_rotation_rate);
    pose.translation = previous.translation + std::clamp(pose.translation - previous.translation,
                                                         -limits.max_translation_rate, limits.max_translation_rate);
    pose.rotation = std::clamp(pose.rotation, -limits.max_rotation, limits.max_rotation);
    pose.translation = std::clamp(pose.translation, -limits.max_translation, limits.max_translation);
  }
}

CupTrajectory MakeTrajectory(TrajectoryFamily family, int frames, uint64_t seed, const PoseLimits& limits) {
  GRAIN_CHECK(frames >= 1);
  std::mt19937_64 generator(seed);
  CupTrajectory trajectory;
  trajectory.cup_present = family != TrajectoryFamily::kNoCup;
  trajectory.poses = Generate(family, frames, generator, limits);
  trajectory.poses[0] = CupPose{};
  ApplyLimits(limits, &trajectory.poses);
  return trajectory;
}

std::vector<CupPose> ViaPointTrajectory(const std::vector<CupPose>& via_points, int frames) {
  const int q = static_cast<int>(via_points.size());
  GRAIN_CHECK(q >= 1 && frames % q == 0);
  std::vector<double> knots_x(q + 1), rotation(q + 1, 0.0), translation(q + 1, 0.0);
  for (int k = 0; k <= q; ++k) knots_x[k] = static_cast<double>(k * (frames / q));
  for (int k = 1; k <= q; ++k) {
    rotation[k] = via_points[k - 1].rotation;
    translation[k] = via_points[k - 1].translation;
  }
  std::vector<double> at(frames + 1);
  for (int t = 0; t <= frames; ++t) at[t] = t;
  const std::vector<double> r = PchipInterpolate(knots_x, rotation, at);
  const std::vector<double> y = PchipInterpolate(knots_x, translation, at);
  std::vector<CupPose> poses(frames + 1);
  for (int t = 0; t <= frames; ++t) poses[t] = {r[t], y[t]};
  return poses;
}

}  // namespace grain
