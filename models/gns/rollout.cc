#include "models/gns/rollout.h"

#include <algorithm>
#include <cstdio>
#include <mutex>
#include <optional>

#include "common/error.h"

namespace grain {
namespace {

constexpr float kDivergenceMargin = 1.0f;  // m outside the scene bounds

bool Diverged(const LearnedSimulator& model, const Positionsf& frame) {
  if (!frame.allFinite()) return true;
  const Eigen::RowVector3f low = model.features.lower.cast<float>().transpose().array() - kDivergenceMargin;
  const Eigen::RowVector3f high = model.features.upper.cast<float>().transpose().array() + kDivergenceMargin;
  return ((frame.colwise().minCoeff().array() < low.array()) || (frame.colwise().maxCoeff().array() > high.array()))
      .any();
}

}  // namespace

Precision UsablePrecision(Precision requested) {
  if (requested != Precision::kBf16 || bf16::Available()) return requested;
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

Positionsf PredictNext(const LearnedSimulator& model, const std::vector<Positionsf>& history,
                       const Positionsf& next_rigid, const std::vector<int>& particle_type, const NetworkPack* pack) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(history.size()) == C + 1);
  const Positionsf& current = history.back();
  const Graph graph = BuildRadiusGraph(current, model.graph);
  const Features features = BuildFeatures(history, next_rigid, particle_type, graph, model.features);
  const MatrixRows<float> normalized = PredictAccelerations(model, graph, features.node, features.edge, pack);
  Positionsf next = current;
  for (Eigen::Index i = 0; i < current.rows(); ++i) {
    if (particle_type[i] != 0) {
      next.row(i) = next_rigid.row(i);
      continue;
    }
    for (int d = 0; d < 3; ++d) {
      const float acceleration = static_cast<float>(normalized(i, d) * model.acc_std(d) + model.acc_mean(d));
      const float velocity = current(i, d) - history[C - 1](i, d) + acceleration;  // Eq. (4)
      next(i, d) = current(i, d) + velocity;
      if (model.clamp_to_bounds) {
        next(i, d) = std::clamp(next(i, d), static_cast<float>(model.features.lower(d)),
                                static_cast<float>(model.features.upper(d)));
      }
    }
  }
  return next;
}

std::vector<Positionsf> Rollout(const LearnedSimulator& model, const std::vector<Positionsf>& frames,
                                const std::vector<int>& particle_type) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(frames.size()) > C);
  std::vector<Positionsf> out(frames.begin(), frames.begin() + C + 1);
  // The weights stay fixed over the rollout: packed for bf16 once.
  std::optional<NetworkPack> pack;
  if (model.precision == Precision::kBf16) pack.emplace(PackNetwork(model.network, false));
  for (size_t t = C; t + 1 < frames.size(); ++t) {
    const std::vector<Positionsf> history(out.end() - (C + 1), out.end());
    Positionsf next = PredictNext(model, history, frames[t + 1], particle_type, pack ? &*pack : nullptr);
    if (Diverged(model, next)) break;
    out.push_back(std::move(next));
  }
  return out;
}

}  // namespace grain
