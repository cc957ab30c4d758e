#include "models/gns/rollout.h"

#include "common/error.h"

namespace grain {

Positionsf PredictNext(const LearnedSimulator& model, const std::vector<Positionsf>& history,
                       const Positionsf& next_rigid, const std::vector<int>& particle_type) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(history.size()) == C + 1);
  const Positionsf& current = history.back();
  const Graph graph = BuildRadiusGraph(current, model.graph);
  const Features features = BuildFeatures(history, next_rigid, particle_type, graph, model.features);
  NetworkTape<float> tape;
  const MatrixRows<float> normalized = NetworkForward(model.network, graph, features.node, features.edge, &tape);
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
    }
  }
  return next;
}

std::vector<Positionsf> Rollout(const LearnedSimulator& model, const std::vector<Positionsf>& frames,
                                const std::vector<int>& particle_type) {
  const int C = model.features.C;
  GRAIN_CHECK(static_cast<int>(frames.size()) > C);
  std::vector<Positionsf> out(frames.begin(), frames.begin() + C + 1);
  for (size_t t = C; t + 1 < frames.size(); ++t) {
    const std::vector<Positionsf> history(out.end() - (C + 1), out.end());
    out.push_back(PredictNext(model, history, frames[t + 1], particle_type));
  }
  return out;
}

}  // namespace grain
