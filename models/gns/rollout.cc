#include "models/gns/rollout.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <optional>

#include "common/error.h"

namespace grain {
namespace {

constexpr float kDivergenceMargin = 1.0f;  // m outside the scene bounds

}  // namespace

bool Diverged(const LearnedSimulator& model, const Positionsf& frame) {
  if (!frame.allFinite()) return true;
  const Eigen::RowVector3f low = model.features.lower.cast<float>().transpose().array() - kDivergenceMargin;
  const Eigen::RowVector3f high = model.features.upper.cast<float>().transpose().array() + kDivergenceMargin;
  return ((frame.colwise().minCoeff().array() < low.array()) || (frame.colwise().maxCoeff().array() > high.array()))
      .any();
}

Precision UsablePrecision(Precision requested) {
  if (requested != Precision::kBf16) return requested;
  if (bf16::Available()) {
    // The kernel, said once per process (the summaries record the precision).
    static std::once_flag said;
    std::call_once(said, [] {
      const std::string& why = bf16::Unavailable();
      std::fprintf(stderr, "grain: bf16 products on the %s kernel%s\n", bf16::KernelName(bf16::KernelInUse()).c_str(),
                   why.empty() ? "" : (" (" + why + ")").c_str());
    });
    return requested;
  }
  static std::once_flag noticed;
  std::call_once(noticed, [] {
    std::fprintf(stderr, "grain: bf16 products run in fp32 here: %s\n", bf16::Unavailable().c_str());
  });
  return Precision::kFp32;
}

Precision RolloutPrecisionFor(const ModelConfig& config, RolloutPrecision rollout) {
  ModelConfig asked = config;
  asked.rollout_precision = rollout;
  return UsablePrecision(asked.RolloutArithmetic());
}

MatrixRows<float> PredictAccelerations(const LearnedSimulator& model, const Graph& graph,
                                       const MatrixRows<float>& nodes, const MatrixRows<float>& edges,
                                       const NetworkPack* pack) {
  std::optional<NetworkPack> own;
  if (model.precision == Precision::kBf16 && pack == nullptr) pack = &own.emplace(PackNetwork(model.network, false));
  if (model.precision != Precision::kBf16) pack = nullptr;
  NetworkTape<float> tape;
  return NetworkForward(model.network, graph, nodes, edges, &tape, pack);
}

bool ProjectCupContact(const Cup& cup, const PosedCup& before, const PosedCup& after, const Eigen::Vector3d& from,
                       Eigen::Vector3d* to) {
  constexpr double kOff = 1e-6;  // m off the surface
  const Eigen::Vector3d a = before.ToLocal(from);
  Eigen::Vector3d b = after.ToLocal(*to);
  const double rho_b = std::hypot(b.x(), b.y());
  const double inner = cup.inner_radius(), outer = cup.outer_radius(), height = cup.height(),
               floor = cup.bottom_thickness();
  // Scales the horizontal part of b to radius `radius` (the axis itself has no direction: +x).
  const auto at_radius = [&](double radius) {
    if (rho_b > 0) {
      b.x() *= radius / rho_b, b.y() *= radius / rho_b;
    } else {
      b.x() = radius, b.y() = 0;
    }
  };
  Eigen::Vector3d normal;
  if (cup.InCavityLocal(a)) {
    // From the cavity: out of it below the rim is through the wall or the bottom (a straight
    // step between two points below the rim stays below it).
    if (b.z() >= height || cup.InCavityLocal(b)) return false;
    if (rho_b >= inner) at_radius(inner - kOff);
    b.z() = std::max(b.z(), floor + kOff);
  } else if (cup.SignedDistanceLocal(a) < 0) {
    // Already in the solid: onto the nearest surface.
    const double distance = cup.SignedDistanceAndNormalLocal(b, &normal);
    if (distance >= 0) return false;
    b += (-distance + kOff) * normal;
  } else {
    // From outside: into the solid, or through it into the cavity.
    if (cup.SignedDistanceLocal(b) >= 0 && !cup.InCavityLocal(b)) return false;
    if (a.z() >= height) {
      // From above: onto the rim's top; through the open top into the cavity is no crossing,
      // and into the bottom (a step longer than the cup is deep) onto the cavity's floor.
      if (rho_b < inner && cup.InCavityLocal(b)) return false;
      b.z() = rho_b < inner ? floor + kOff : height + kOff;
    } else if (a.z() < 0) {
      b.z() = -kOff;  // onto the bottom's underside
    } else {
      at_radius(outer + kOff);  // onto the outer wall
    }
  }
  *to = after.ToWorld(b);
  return true;
}

bool HasCupParticles(const Trajectory& trajectory) {
  return std::find(trajectory.particle_type.begin(), trajectory.particle_type.end(), 1) !=
         trajectory.particle_type.end();
}

std::vector<CupPose> CupPosesOf(const Trajectory& trajectory) {
  const bool has_cup = HasCupParticles(trajectory);
  std::vector<CupPose> poses;
  if (!has_cup || trajectory.cup_pose.size() != trajectory.position.size()) return poses;
  for (const auto& pose : trajectory.cup_pose) poses.push_back({pose[0], pose[1]});
  return poses;
}

bool CupMotionAt(const Trajectory& trajectory, int t, CupMotion* motion, int past) {
  const bool has_cup = HasCupParticles(trajectory);
  if (!has_cup || t < 0 || t + 1 >= static_cast<int>(trajectory.cup_pose.size())) return false;
  const auto pose = [&](int j) { return CupPose{trajectory.cup_pose[j][0], trajectory.cup_pose[j][1]}; };
  motion->now = pose(t);
  motion->next = pose(t + 1);
  motion->past.clear();
  for (int j = std::max(0, t - past); j < t; ++j) motion->past.push_back(pose(j));
  return true;
}

CupMotion CupMotionOf(const std::vector<CupPose>& poses, int t, int past) {
  GRAIN_CHECK(t >= 0 && t + 1 < static_cast<int>(poses.size()));
  CupMotion motion{poses[t], poses[t + 1], {}};
  motion.past.assign(poses.begin() + std::max(0, t - past), poses.begin() + t);
  return motion;
}

template <class T>
Positions<T> IntegrateStep(const LearnedSimulator& model, const std::vector<Positions<T>>& history,
                           const Positions<T>& next_rigid, const std::vector<int>& particle_type,
                           const MatrixRows<T>& normalized, const FeaturesOf<T>& features, std::vector<char>* clamped) {
  const Positions<T>& carried = features.carried;
  const int C = model.features.C;
  const Positions<T>& current = history.back();
  Positions<T> next = current;
  if (clamped) clamped->assign(static_cast<size_t>(current.rows()) * 3, 0);
  for (Eigen::Index i = 0; i < current.rows(); ++i) {
    if (particle_type[i] != 0) {
      next.row(i) = next_rigid.row(i);
      continue;
    }
    const auto [mean, std] = AccelerationScale(model, features, i);
    for (int d = 0; d < 3; ++d) {
      T acceleration = static_cast<T>(normalized(i, d) * (*std)(d) + (*mean)(d));
      if (carried.rows() > 0) acceleration += carried(i, d);                   // model.frame: cup
      const T velocity = current(i, d) - history[C - 1](i, d) + acceleration;  // Eq. (4)
      next(i, d) = current(i, d) + velocity;
      if (model.clamp_to_bounds) {
        const T held =
            std::clamp(next(i, d), static_cast<T>(model.features.lower(d)), static_cast<T>(model.features.upper(d)));
        if (clamped && held != next(i, d)) (*clamped)[i * 3 + d] = 1;
        next(i, d) = held;
      }
    }
  }
  return next;
}

template Positionsf IntegrateStep(const LearnedSimulator&, const std::vector<Positionsf>&, const Positionsf&,
                                  const std::vector<int>&, const MatrixRows<float>&, const FeaturesOf<float>&,
                                  std::vector<char>*);
template Positionsd IntegrateStep(const LearnedSimulator&, const std::vector<Positionsd>&, const Positionsd&,
                                  const std::vector<int>&, const MatrixRows<double>&, const FeaturesOf<double>&,
                                  std::vector<char>*);

Positionsf PredictNext(const LearnedSimulator& model, const std::vector<Positionsf>& history,
                       const Positionsf& next_rigid, const std::vector<int>& particle_type, const NetworkPack* pack,
                       const CupMotion* cup_motion) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(history.size()) == C + 1);
  const Positionsf& current = history.back();
  const Graph graph = BuildRadiusGraph(current, model.graph, &particle_type);
  const Features features = BuildFeatures(history, next_rigid, particle_type, graph, model.features, cup_motion);
  const MatrixRows<float> normalized = PredictAccelerations(model, graph, features.node, features.edge, pack);
  Positionsf next = IntegrateStep(model, history, next_rigid, particle_type, normalized, features);
  if (model.cup_contact == CupContact::kProject && cup_motion != nullptr) {
    const Cup cup(model.features.cup);
    const PosedCup before = cup.At(cup_motion->now), after = cup.At(cup_motion->next);
    for (Eigen::Index i = 0; i < current.rows(); ++i) {
      if (particle_type[i] != 0) continue;
      Eigen::Vector3d to = next.row(i).cast<double>().transpose();
      if (ProjectCupContact(cup, before, after, current.row(i).cast<double>().transpose(), &to)) {
        next.row(i) = to.transpose().cast<float>();
      }
    }
  }
  return next;
}

std::vector<Positionsf> Rollout(const LearnedSimulator& model, const std::vector<Positionsf>& frames,
                                const std::vector<int>& particle_type, const std::vector<CupPose>& poses) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(frames.size()) > C);
  GRAIN_CHECK(poses.empty() || poses.size() == frames.size());
  std::vector<Positionsf> out(frames.begin(), frames.begin() + C + 1);
  // The weights stay fixed over the rollout: packed for bf16 once.
  std::optional<NetworkPack> pack;
  if (model.precision == Precision::kBf16) pack.emplace(PackNetwork(model.network, false));
  for (size_t t = C; t + 1 < frames.size(); ++t) {
    const std::vector<Positionsf> history(out.end() - (C + 1), out.end());
    const CupMotion motion = poses.empty() ? CupMotion{} : CupMotionOf(poses, static_cast<int>(t), model.PastPoses());
    Positionsf next = PredictNext(model, history, frames[t + 1], particle_type, pack ? &*pack : nullptr,
                                  poses.empty() ? nullptr : &motion);
    if (Diverged(model, next)) break;
    out.push_back(std::move(next));
  }
  return out;
}

}  // namespace grain
