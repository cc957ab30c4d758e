#include "models/gns/sample.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "common/error.h"
#include "models/gns/cup_frame.h"
#include "models/gns/rollout.h"

namespace grain {

TrainingSample MakeTrainingSample(const std::vector<Positionsf>& frames, const std::vector<int>& particle_type, int t,
                                  int C, double noise_std, std::mt19937_64* generator) {
  GRAIN_CHECK(C >= 1 && t >= C && t + 1 < static_cast<int>(frames.size()));
  const Eigen::Index n = frames[t].rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(particle_type.size()) == n);
  std::normal_distribution<float> step(0.0f, static_cast<float>(noise_std / std::sqrt(static_cast<double>(C))));
  TrainingSample sample;
  sample.history.assign(frames.begin() + (t - C), frames.begin() + t + 1);
  Positionsf velocity_noise = Positionsf::Zero(n, 3), position_noise = Positionsf::Zero(n, 3);
  for (int k = 1; k <= C; ++k) {
    for (Eigen::Index i = 0; i < n; ++i) {
      if (particle_type[i] != 0) continue;
      for (int d = 0; d < 3; ++d) velocity_noise(i, d) += step(*generator);
    }
    position_noise += velocity_noise;
    sample.history[k] += position_noise;
  }
  sample.next = frames[t + 1];
  // The target keeps the true next position but starts from the noisy last one.
  sample.acceleration = (frames[t + 1] + position_noise) - 2 * sample.history[C] + sample.history[C - 1];
  return sample;
}

Positionsf PositionRestoringTarget(const TrainingSample& sample, const Positionsf& next_true, double fraction) {
  const size_t C = sample.history.size() - 1;
  GRAIN_CHECK(C >= 1 && next_true.rows() == sample.history[C].rows());
  GRAIN_CHECK(fraction >= 0 && fraction <= 1 && sample.acceleration.rows() == next_true.rows());
  const Positionsf restoring = next_true - 2 * sample.history[C] + sample.history[C - 1];
  if (fraction == 1) return restoring;
  const float f = static_cast<float>(fraction);
  return f * restoring + (1 - f) * sample.acceleration;
}

void OffsetSample(TrainingSample* sample, const std::vector<int>& particle_type, double offset_std, double fraction,
                  std::mt19937_64* generator, const Eigen::Vector3d& axis_scale) {
  if (offset_std == 0) return;
  GRAIN_CHECK(offset_std > 0 && fraction >= 0 && fraction <= 1 && !sample->history.empty());
  const Eigen::Index n = sample->history.back().rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(particle_type.size()) == n && sample->acceleration.rows() == n);
  std::normal_distribution<float> draw(0.0f, static_cast<float>(offset_std));
  const float f = static_cast<float>(fraction);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (particle_type[i] != 0) continue;
    for (int d = 0; d < 3; ++d) {
      const float o = draw(*generator) * static_cast<float>(axis_scale(d));
      for (Positionsf& frame : sample->history) frame(i, d) += o;
      sample->acceleration(i, d) -= f * o;
    }
  }
}

namespace {

// The sand's true velocities into frame t and out of it, p[t] - p[t-1] and p[t+1] - p[t],
// relative to the cup with `cup` (less w times the glued grain's; *carry and *motion then set).
struct VelocitiesAround {
  Positionsf before, after;
  std::optional<CupCarry> carry;
  CupMotion motion;
};

VelocitiesAround TrueVelocitiesAround(const Trajectory& trajectory, int t, const Cup* cup, double range) {
  const auto& p = trajectory.position;
  GRAIN_CHECK(t >= 1 && t + 1 < static_cast<int>(p.size()));
  const Eigen::Index n = p[t].rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(trajectory.particle_type.size()) == n);
  VelocitiesAround v{p[t] - p[t - 1], p[t + 1] - p[t], std::nullopt, CupMotion{}};
  if (cup != nullptr && CupMotionAt(trajectory, t, &v.motion, 1)) {
    v.carry.emplace(CupCarryAt(*cup, v.motion, p[t], trajectory.particle_type, 1, range));
    for (Eigen::Index i = 0; i < n; ++i) {
      // The glued grain's velocity into t, and out of it: its acceleration plus that.
      const Eigen::RowVector3d in = v.carry->velocity[0].row(i), out = in + v.carry->acceleration.row(i);
      v.before.row(i) -= (v.carry->weight[i] * in).cast<float>();
      v.after.row(i) -= (v.carry->weight[i] * out).cast<float>();
    }
  }
  return v;
}

}  // namespace

std::vector<char> SandAtRest(const Trajectory& trajectory, int t, double speed, const Cup* cup, double range,
                             double max_tilt, double gravity) {
  const VelocitiesAround v = TrueVelocitiesAround(trajectory, t, cup, range);
  const Eigen::Index n = v.before.rows();
  std::vector<char> upright(n, 1);  // the effective gravity within max_tilt of the cup's axis
  if (v.carry && max_tilt > 0) {
    const Eigen::Vector3d down = -(cup->At(v.motion.now).rotation * Eigen::Vector3d::UnitZ());
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d effective =
          Eigen::Vector3d(0, 0, -gravity) - v.carry->weight[i] * v.carry->acceleration.row(i).transpose();
      const double cosine = effective.dot(down) / std::max(effective.norm(), 1e-300);
      upright[i] = cosine > std::cos(max_tilt);
    }
  }
  std::vector<char> rest(n, 0);
  const float limit = static_cast<float>(speed);
  for (Eigen::Index i = 0; i < n; ++i) {
    rest[i] = trajectory.particle_type[i] == 0 && upright[i] && v.before.row(i).norm() < limit &&
              v.after.row(i).norm() < limit;
  }
  return rest;
}

std::vector<char> SandStartingToMove(const Trajectory& trajectory, int t, double speed, const Cup* cup, double range) {
  const VelocitiesAround v = TrueVelocitiesAround(trajectory, t, cup, range);
  std::vector<char> onset(v.before.rows(), 0);
  const float limit = static_cast<float>(speed);
  for (Eigen::Index i = 0; i < v.before.rows(); ++i) {
    onset[i] = trajectory.particle_type[i] == 0 && v.before.row(i).norm() < limit && v.after.row(i).norm() >= limit;
  }
  return onset;
}

Positionsf AveragedAccelerationShift(const Trajectory& trajectory, int t, int m) {
  const auto& p = trajectory.position;
  const int frames = static_cast<int>(p.size());
  GRAIN_CHECK(m >= 0 && t >= 1 && t + 1 < frames);
  const Eigen::Index n = p[t].rows();
  Positionsd mean = Positionsd::Zero(n, 3);
  int count = 0;
  for (int j = std::max(1, t - m); j <= std::min(frames - 2, t + m); ++j) {
    mean += (p[j + 1] - 2 * p[j] + p[j - 1]).cast<double>();
    ++count;
  }
  mean /= count;
  Positionsf shift = (mean - (p[t + 1] - 2 * p[t] + p[t - 1]).cast<double>()).cast<float>();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (trajectory.particle_type[i] != 0) shift.row(i).setZero();
  }
  return shift;
}

}  // namespace grain
