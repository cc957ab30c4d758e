#include "models/gns/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "common/error.h"
#include "metrics/wasserstein.h"

namespace grain {
namespace {

double SandMse(const Positionsd& a, const Positionsd& b) {
  return (a - b).squaredNorm() / static_cast<double>(a.size());
}

// Sand particles that went through the cup wall over `frames`, given the cup pose of each.
int CountLeaks(const std::vector<Positionsf>& frames, const Trajectory& truth, const Cup& cup) {
  std::vector<char> in_cavity(truth.particle_type.size(), 0), leaked(truth.particle_type.size(), 0);
  for (size_t t = 0; t < frames.size(); ++t) {
    const PosedCup posed = cup.At({truth.cup_pose[t][0], truth.cup_pose[t][1]});
    for (size_t i = 0; i < truth.particle_type.size(); ++i) {
      if (truth.particle_type[i] != 0) continue;
      const Eigen::Vector3d local =
          posed.ToLocal(frames[t].row(static_cast<Eigen::Index>(i)).cast<double>().transpose());
      cup.TrackLeak(local, &in_cavity[i], &leaked[i]);
    }
  }
  int count = 0;
  for (char c : leaked) count += c;
  return count;
}

// Per frame, the share of the sand `truth` has in the cavity that `frames` has outside it.
std::vector<double> CavityOutside(const std::vector<Positionsf>& frames, const Trajectory& truth, const Cup& cup,
                                  size_t first) {
  std::vector<double> share;
  for (size_t t = first; t < frames.size(); ++t) {
    const PosedCup posed = cup.At({truth.cup_pose[t][0], truth.cup_pose[t][1]});
    int inside = 0, outside = 0;
    for (size_t i = 0; i < truth.particle_type.size(); ++i) {
      if (truth.particle_type[i] != 0) continue;
      const auto row = static_cast<Eigen::Index>(i);
      if (!cup.InCavityLocal(posed.ToLocal(truth.position[t].row(row).cast<double>().transpose()))) continue;
      ++inside;
      outside += !cup.InCavityLocal(posed.ToLocal(frames[t].row(row).cast<double>().transpose()));
    }
    share.push_back(inside > 0 ? static_cast<double>(outside) / inside : std::numeric_limits<double>::quiet_NaN());
  }
  return share;
}

// The resting-sand bias of RolloutEvaluation, one step at a time along the truth.
void RestingBias(const LearnedSimulator& trained, const Trajectory& truth, const Cup& cup,
                 const EvaluationOptions& options, RolloutEvaluation* result) {
  LearnedSimulator model = trained;  // the network's step alone
  model.clamp_to_bounds = false;
  model.cup_contact = CupContact::kNone;
  const int C = model.features.C;
  const double g = 9.81 * options.frame_seconds * options.frame_seconds;  // m per frame^2
  const double still = 0.02 * options.frame_seconds;                      // m per frame
  const int last = std::min<int>(C + options.resting_frames - 1, static_cast<int>(truth.position.size()) - 2);
  double z = 0, norm = 0, stiffness = 0;
  int samples = 0, contact = 0;
  for (int t = C; t <= last; ++t) {
    const std::vector<Positionsf> history(truth.position.begin() + (t - C), truth.position.begin() + t + 1);
    CupMotion motion;
    const bool has_cup = CupMotionAt(truth, t, &motion, model.PastPoses());
    const Positionsf next =
        PredictNext(model, history, truth.position[t + 1], truth.particle_type, nullptr, has_cup ? &motion : nullptr);
    // The stiffness probe: every sand frame of the history lowered by probe_shift.
    std::vector<Positionsf> lowered = history;
    for (Positionsf& frame : lowered) {
      for (size_t i = 0; i < truth.particle_type.size(); ++i) {
        if (truth.particle_type[i] == 0)
          frame(static_cast<Eigen::Index>(i), 2) -= static_cast<float>(options.probe_shift);
      }
    }
    const Positionsf lowered_next =
        PredictNext(model, lowered, truth.position[t + 1], truth.particle_type, nullptr, has_cup ? &motion : nullptr);
    const CupPose before{truth.cup_pose[t - 1][0], truth.cup_pose[t - 1][1]};
    const PosedCup then = cup.At(before), now = cup.At(motion.now);
    for (size_t i = 0; i < truth.particle_type.size(); ++i) {
      if (truth.particle_type[i] != 0) continue;
      const auto row = static_cast<Eigen::Index>(i);
      const Eigen::Vector3d p = truth.position[t].row(row).cast<double>().transpose();
      const Eigen::Vector3d previous = truth.position[t - 1].row(row).cast<double>().transpose();
      if (!cup.InCavityLocal(now.ToLocal(p))) continue;
      // Moving with the cup: where the cup's material at the previous position went.
      const Eigen::Vector3d carried = now.ToWorld(then.ToLocal(previous));
      if ((p - carried).norm() > still) continue;
      const Eigen::Vector3d actual =
          (truth.position[t + 1].row(row) - 2 * truth.position[t].row(row) + truth.position[t - 1].row(row))
              .cast<double>()
              .transpose();
      const Eigen::Vector3d predicted =
          (next.row(row) - 2 * truth.position[t].row(row) + truth.position[t - 1].row(row)).cast<double>().transpose();
      z += (predicted.z() - actual.z()) / g;
      norm += (predicted - actual).norm() / g;
      ++samples;
      if (cup.SignedDistanceLocal(now.ToLocal(p)) < options.contact_distance) {
        // Eq. (4) from the lowered history: the acceleration is the lowered prediction minus
        // twice the lowered current plus the lowered previous; the shifts cancel but the first.
        const double lowered_z = static_cast<double>(lowered_next(row, 2)) + options.probe_shift -
                                 2 * truth.position[t](row, 2) + truth.position[t - 1](row, 2);
        stiffness += (lowered_z - predicted.z()) / options.probe_shift;
        ++contact;
      }
    }
  }
  result->resting_samples = samples;
  result->contact_samples = contact;
  if (samples == 0) return;
  result->resting_bias_z_g = z / samples;
  result->resting_bias_norm_g = norm / samples;
  const double frames = options.resting_frames;
  result->resting_drift = 0.5 * result->resting_bias_z_g * g * frames * frames;
  if (contact > 0) {
    result->resting_stiffness = stiffness / contact;
    result->resting_balance = result->resting_stiffness > 0 ? result->resting_bias_z_g * g / result->resting_stiffness
                                                            : std::numeric_limits<double>::quiet_NaN();
  }
}

}  // namespace

Positionsd SandOf(const Positionsf& positions, const std::vector<int>& particle_type) {
  int sand = 0;
  for (int type : particle_type) sand += type == 0;
  Positionsd out(sand, 3);
  Eigen::Index row = 0;
  for (size_t i = 0; i < particle_type.size(); ++i) {
    if (particle_type[i] == 0) out.row(row++) = positions.row(static_cast<Eigen::Index>(i)).cast<double>();
  }
  return out;
}

RolloutEvaluation ScoreSandFrames(const std::vector<Positionsd>& predicted, const std::vector<Positionsd>& actual,
                                  const EvaluationOptions& options, bool paired) {
  GRAIN_CHECK(!predicted.empty() && predicted.size() == actual.size());
  RolloutEvaluation result;
  result.steps = static_cast<int>(predicted.size());
  for (int step = 1; step <= result.steps; ++step) {
    const Positionsd& p = predicted[step - 1];
    const Positionsd& a = actual[step - 1];
    if (paired) result.mse.push_back(SandMse(p, a));
    if (options.per_frame_sinkhorn || step == result.steps) {
      const double s = SinkhornDivergence(a, p, options.sinkhorn).value;
      if (options.per_frame_sinkhorn) result.sinkhorn.push_back(s);
      if (step == result.steps) result.final_sinkhorn = s;
    }
    if (step == result.steps && options.exact_w2) result.final_w2 = ExactW2(a, p).w2;
  }
  if (paired) {
    for (int horizon : options.horizons) {
      if (horizon <= result.steps) result.mse_at.emplace_back(horizon, result.mse[horizon - 1]);
    }
  }
  double total = 0;
  for (double s : result.sinkhorn) total += s;
  result.mean_sinkhorn = result.sinkhorn.empty() ? result.final_sinkhorn : total / result.sinkhorn.size();
  return result;
}

RolloutEvaluation EvaluateRollout(const LearnedSimulator& model, const Trajectory& truth,
                                  const EvaluationOptions& options, const Cup* cup,
                                  std::vector<Positionsf>* rollout_out) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(truth.position.size()) > C + 1);
  RolloutEvaluation result;
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Positionsf> rollout = Rollout(model, truth.position, truth.particle_type, CupPosesOf(truth));
  result.steps = static_cast<int>(rollout.size()) - (C + 1);
  result.seconds_per_step =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / std::max(1, result.steps);
  if (rollout.size() < truth.position.size()) {
    result.status = JobStatus::kFailed;
    result.reason = "the rollout diverged at step " + std::to_string(result.steps + 1) +
                    " (non-finite, or sand more than 1 m outside the scene)";
    if (rollout_out) *rollout_out = rollout;
    return result;
  }
  std::vector<Positionsd> predicted, actual;
  for (int step = 1; step <= result.steps; ++step) {
    const size_t t = static_cast<size_t>(C + step);
    predicted.push_back(SandOf(rollout[t], truth.particle_type));
    actual.push_back(SandOf(truth.position[t], truth.particle_type));
  }
  const double seconds_per_step = result.seconds_per_step;
  const int steps = result.steps;
  result = ScoreSandFrames(predicted, actual, options, true);
  result.steps = steps;
  result.seconds_per_step = seconds_per_step;
  const bool has_cup = HasCupParticles(truth);
  if (cup != nullptr && has_cup && !truth.cup_pose.empty()) {
    result.leaked = CountLeaks(rollout, truth, *cup);
    result.truth_leaked = CountLeaks(truth.position, truth, *cup);
    result.cavity_outside = CavityOutside(rollout, truth, *cup, static_cast<size_t>(C + 1));
    double total = 0;
    int counted = 0;
    for (double share : result.cavity_outside) {
      if (std::isnan(share)) continue;
      total += share;
      ++counted;
    }
    result.mean_cavity_outside = counted > 0 ? total / counted : std::numeric_limits<double>::quiet_NaN();
    if (truth.position.size() > static_cast<size_t>(C + 2)) RestingBias(model, truth, *cup, options, &result);
  }
  if (rollout_out) *rollout_out = rollout;
  return result;
}

}  // namespace grain
