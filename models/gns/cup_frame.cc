#include "models/gns/cup_frame.h"

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "models/gns/rollout.h"

namespace grain {

double EnvelopeWeight(const Cup& cup, const Eigen::Vector3d& local, double range, Eigen::Vector3d* gradient) {
  GRAIN_CHECK(range > 0);
  // The distance from the solid cylinder rho <= outer, 0 <= z <= height (0 inside it).
  const double rho = std::hypot(local.x(), local.y());
  const double out_rho = std::max(rho - cup.outer_radius(), 0.0);
  const double below = -local.z(), above = local.z() - cup.height();
  const double out_z = std::max({below, above, 0.0});
  const double distance = std::hypot(out_rho, out_z);
  if (gradient) gradient->setZero();
  if (distance == 0) return 1;
  if (distance >= range) return 0;
  if (gradient) {
    // -(1 / range) times the distance's gradient: the unit vector from the closest point.
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    if (out_rho > 0) d.head<2>() = local.head<2>() / rho * out_rho;
    if (out_z > 0) d.z() = below > 0 ? -out_z : out_z;
    *gradient = -d / (distance * range);
  }
  return 1 - distance / range;
}

template <class T>
CupCarry CupCarryAt(const Cup& cup, const CupMotion& motion, const Positions<T>& current,
                    const std::vector<int>& particle_type, int C, double range) {
  GRAIN_CHECK(C >= 1 && static_cast<int>(motion.past.size()) >= C);
  const Eigen::Index n = current.rows();
  GRAIN_CHECK(static_cast<Eigen::Index>(particle_type.size()) == n);
  // The cup frame at t - C .. t + 1.
  std::vector<PosedCup> posed;
  for (size_t j = motion.past.size() - C; j < motion.past.size(); ++j) posed.push_back(cup.At(motion.past[j]));
  posed.push_back(cup.At(motion.now));
  posed.push_back(cup.At(motion.next));
  const PosedCup& now = posed[C];
  CupCarry carry;
  carry.weight.assign(n, 0.0);
  carry.weight_gradient.assign(n, Eigen::Vector3d::Zero());
  carry.velocity.assign(C, Positionsd::Zero(n, 3));
  carry.acceleration = Positionsd::Zero(n, 3);
  for (const PosedCup& p : posed) carry.jacobian.push_back(p.rotation * now.rotation.transpose());
  std::vector<Eigen::Vector3d> glued(C + 2);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (particle_type[i] != 0) continue;
    const Eigen::Vector3d local = now.ToLocal(current.row(i).template cast<double>().transpose());
    Eigen::Vector3d gradient;
    carry.weight[i] = EnvelopeWeight(cup, local, range, &gradient);
    carry.weight_gradient[i] = now.rotation * gradient;
    for (int j = 0; j < C + 2; ++j) glued[j] = posed[j].ToWorld(local);
    for (int k = 1; k <= C; ++k) carry.velocity[k - 1].row(i) = (glued[k] - glued[k - 1]).transpose();
    carry.acceleration.row(i) = (glued[C + 1] - 2 * glued[C] + glued[C - 1]).transpose();
  }
  return carry;
}

template CupCarry CupCarryAt(const Cup&, const CupMotion&, const Positionsf&, const std::vector<int>&, int, double);
template CupCarry CupCarryAt(const Cup&, const CupMotion&, const Positionsd&, const std::vector<int>&, int, double);

namespace {

// Calls visit(type, velocity at t, acceleration at t, has a next frame) for every particle
// and frame t >= 1 of the trajectories, the sand's motion less w times the carry of the grain
// glued to the cup where it is at t when `cup` is given (and the trajectory has a cup).
template <class Visit>
void ForEachMotion(const std::vector<Trajectory>& trajectories, const Cup* cup, double range, const Visit& visit) {
  for (const Trajectory& trajectory : trajectories) {
    const auto& p = trajectory.position;
    const std::vector<CupPose> poses = CupPosesOf(trajectory);  // none without a cup
    const bool has_cup = cup != nullptr && !poses.empty();
    for (size_t t = 1; t < p.size(); ++t) {
      const bool with_next = t + 1 < p.size();
      PosedCup before, now, after;
      if (has_cup) {
        before = cup->At(poses[t - 1]), now = cup->At(poses[t]);
        after = cup->At(poses[with_next ? t + 1 : t]);
      }
      for (Eigen::Index i = 0; i < p[t].rows(); ++i) {
        Eigen::Vector3d vel = (p[t].row(i) - p[t - 1].row(i)).transpose().cast<double>();
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        if (with_next) acc = (p[t + 1].row(i) - 2 * p[t].row(i) + p[t - 1].row(i)).transpose().cast<double>();
        if (has_cup && trajectory.particle_type[i] == 0) {
          const Eigen::Vector3d x = p[t].row(i).transpose().cast<double>();
          const Eigen::Vector3d local = now.ToLocal(x);
          const double w = EnvelopeWeight(*cup, local, range);
          const Eigen::Vector3d g_before = before.ToWorld(local), g_after = after.ToWorld(local);
          vel -= w * (x - g_before);
          if (with_next) acc -= w * (g_after - 2 * x + g_before);
        }
        visit(trajectory.particle_type[i], vel, acc, with_next);
      }
    }
  }
}

}  // namespace

MotionStatistics CupFrameStatistics(const std::vector<Trajectory>& trajectories, const Cup& cup, double range) {
  MotionMoments m;
  ForEachMotion(trajectories, &cup, range,
                [&m](int, const Eigen::Vector3d& vel, const Eigen::Vector3d& acc, bool with_next) {
                  m.vel_sum += vel;
                  m.vel_squares += vel.cwiseAbs2();
                  ++m.vel_count;
                  if (with_next) {
                    m.acc_sum += acc;
                    m.acc_squares += acc.cwiseAbs2();
                    ++m.acc_count;
                  }
                });
  return m.Statistics();
}

MotionStatistics RestAccelerationStatistics(const std::vector<Trajectory>& trajectories, const Cup* cup, double range,
                                            double rest_speed) {
  MotionMoments m;
  ForEachMotion(trajectories, cup, range,
                [&m, rest_speed](int type, const Eigen::Vector3d& vel, const Eigen::Vector3d& acc, bool with_next) {
                  if (type != 0 || !with_next || vel.norm() >= rest_speed) return;
                  m.acc_sum += acc;
                  m.acc_squares += acc.cwiseAbs2();
                  ++m.acc_count;
                });
  return m.Statistics();
}

}  // namespace grain
