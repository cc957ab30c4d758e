#include "models/gns/unroll.h"

#include <algorithm>
#include <type_traits>

#include "common/error.h"
#include "models/gns/cup_frame.h"

namespace grain {

template <class T>
Positions<T> StepForward(const LearnedSimulator& model, const NetworkParameters<T>& network,
                         const std::vector<Positions<T>>& history, const Positions<T>& next_rigid,
                         const std::vector<int>& particle_type, const CupMotion* cup, StepTape<T>* tape,
                         const NetworkPack* pack, bool contact, const Graph* graph) {
  GRAIN_CHECK(static_cast<int>(history.size()) == model.features.C + 1);
  GRAIN_CHECK((pack == nullptr || std::is_same_v<T, float>));
  const Positions<T>& current = history.back();
  // The graph from the positions as float, as a rollout builds it; held fixed in the backward pass.
  tape->graph = graph ? *graph : BuildRadiusGraph(current.template cast<float>(), model.graph, &particle_type);
  tape->features = BuildFeatures(history, next_rigid, particle_type, tape->graph, model.features, cup);
  const MatrixRows<T> normalized =
      NetworkForward(network, tape->graph, tape->features.node, tape->features.edge, &tape->network, pack);
  Positions<T> next =
      IntegrateStep(model, history, next_rigid, particle_type, normalized, tape->features, &tape->clamped);
  tape->projected.clear();
  tape->unprojected.clear();
  if (contact && model.cup_contact == CupContact::kProject && cup != nullptr) {
    // As PredictNext: in double, each moved grain rounded to T.
    const Cup posed_cup(model.features.cup);
    const PosedCup before = posed_cup.At(cup->now), after = posed_cup.At(cup->next);
    for (Eigen::Index i = 0; i < current.rows(); ++i) {
      if (particle_type[i] != 0) continue;
      const Eigen::Vector3d from = current.row(i).template cast<double>().transpose();
      Eigen::Vector3d to = next.row(i).template cast<double>().transpose();
      const Eigen::Vector3d learned = to;
      if (ProjectCupContact(posed_cup, before, after, from, &to)) {
        tape->projected.push_back(i);
        tape->unprojected.push_back(learned);
        next.row(i) = to.transpose().template cast<T>();
      }
    }
  }
  return next;
}

namespace {

// The contact constraint's adjoint (StepBackward): for each grain it moved, the projection
// p = P(from, to, pose at t, pose at t + 1) differentiated by central differences in double
// (it is piecewise smooth: the wall's faces and edges); replaces d_next's row of the grain by
// dL/d(to), adds dL/d(from) to *d_current and the poses' share to *d_motion.
template <class T>
void ContactBackward(const LearnedSimulator& model, const Positions<T>& current, const CupMotion& cup,
                     const StepTape<T>& tape, Positions<T>* g, Positions<T>* d_current, CupMotionGradient* d_motion) {
  constexpr double kStep = 1e-7;  // m, rad
  const Cup posed_cup(model.features.cup);
  for (size_t k = 0; k < tape.projected.size(); ++k) {
    const Eigen::Index i = tape.projected[k];
    const Eigen::Vector3d upstream = g->row(i).transpose().template cast<double>();
    // The 10 inputs: from (3), to (3), the pose at t (2), at t + 1 (2).
    Eigen::Matrix<double, 10, 1> x;
    x.head<3>() = current.row(i).transpose().template cast<double>();
    x.segment<3>(3) = tape.unprojected[k];
    x.tail<4>() << cup.now.rotation, cup.now.translation, cup.next.rotation, cup.next.translation;
    const auto project = [&](const Eigen::Matrix<double, 10, 1>& in) {
      Eigen::Vector3d to = in.segment<3>(3);
      ProjectCupContact(posed_cup, posed_cup.At({in(6), in(7)}), posed_cup.At({in(8), in(9)}), in.head<3>(), &to);
      return to;
    };
    Eigen::Matrix<double, 10, 1> d;
    for (int j = 0; j < 10; ++j) {
      Eigen::Matrix<double, 10, 1> plus = x, minus = x;
      plus(j) += kStep, minus(j) -= kStep;
      d(j) = upstream.dot(project(plus) - project(minus)) / (2 * kStep);
    }
    d_current->row(i) += d.head<3>().transpose().template cast<T>();
    g->row(i) = d.segment<3>(3).transpose().template cast<T>();
    if (d_motion != nullptr) {
      d_motion->now.rotation += d(6), d_motion->now.translation += d(7);
      d_motion->next.rotation += d(8), d_motion->next.translation += d(9);
    }
  }
}

}  // namespace

template <class T>
void StepBackward(const LearnedSimulator& model, const NetworkParameters<T>& network,
                  const std::vector<Positions<T>>& history, const std::vector<int>& particle_type, const CupMotion* cup,
                  const StepTape<T>& tape, const Positions<T>& d_next, std::vector<Positions<T>>* d_history,
                  NetworkParameters<T>* grad, const NetworkPack* pack, Positions<T>* d_next_rigid,
                  CupMotionGradient* d_motion) {
  const int C = model.features.C;
  const Positions<T>& current = history.back();
  const Eigen::Index n = current.rows();
  GRAIN_CHECK(static_cast<int>(d_history->size()) == C + 1 && d_next.rows() == n);
  GRAIN_CHECK(d_motion == nullptr || cup != nullptr);
  Positions<T> g = d_next;
  // The contact constraint, applied last in the forward step, first here.
  if (!tape.projected.empty()) ContactBackward(model, current, *cup, tape, &g, &(*d_history)[C], d_motion);
  // Eq. (4): p[t+1] = 2 p[t] - p[t-1] + out s + mean (+ w a_glued(p[t])), for the sand's
  // components the bounds did not hold.
  MatrixRows<T> d_out = MatrixRows<T>::Zero(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d& std = *AccelerationScale(model, tape.features, i).second;
    for (int d = 0; d < 3; ++d) {
      if (particle_type[i] != 0 || tape.clamped[i * 3 + d]) g(i, d) = 0;
      d_out(i, d) = g(i, d) * static_cast<T>(std(d));
    }
  }
  (*d_history)[C] += 2 * g;
  (*d_history)[C - 1] -= g;
  if (tape.features.carried.rows() > 0) {
    // d(w A)/dp = A (grad w)^T + w (J_(t+1) + J_(t-1) - 2 I), A the glued grain's acceleration.
    const Cup posed_cup(model.features.cup);
    const CupCarry carry = CupCarryAt(posed_cup, *cup, current, particle_type, C, model.features.CupRange());
    const Eigen::Matrix3d m = carry.jacobian[C + 1] + carry.jacobian[C - 1] - 2 * Eigen::Matrix3d::Identity();
    for (Eigen::Index i = 0; i < n; ++i) {
      if (carry.weight[i] == 0) continue;
      const Eigen::Vector3d gi = g.row(i).transpose().template cast<double>();
      const Eigen::Vector3d a = carry.acceleration.row(i).transpose();
      const Eigen::Vector3d d = carry.weight_gradient[i] * a.dot(gi) + carry.weight[i] * m.transpose() * gi;
      (*d_history)[C].row(i) += d.transpose().template cast<T>();
    }
  }
  NetworkParameters<T> own;
  if (grad == nullptr) {
    own = network.ZerosLike();
    grad = &own;
  }
  MatrixRows<T> d_node, d_edge;
  NetworkBackward(network, tape.graph, tape.network, d_out, grad, pack, &d_node, &d_edge);
  Positions<T> own_rigid;
  if (d_next_rigid == nullptr) {
    own_rigid = Positions<T>::Zero(n, 3);  // the cup's positions are given, not predicted
    d_next_rigid = &own_rigid;
  }
  BuildFeaturesBackward(history, particle_type, tape.graph, model.features, cup, d_node, d_edge, d_history,
                        d_next_rigid, d_motion, &g);
}

template <class T>
T UnrolledLoss(const LearnedSimulator& model, const NetworkParameters<T>& network, const Trajectory& trajectory, int t,
               const std::vector<Positions<T>>& history, int k, const Positions<T>& offset,
               const std::vector<std::vector<float>>& weights, std::type_identity_t<NetworkParameters<T>>* grad,
               std::type_identity_t<std::vector<Positions<T>>>* d_history, const NetworkPack* pack,
               bool bounded_truth) {
  const int C = model.features.C;
  const std::vector<int>& type = trajectory.particle_type;
  const Eigen::Index n = static_cast<Eigen::Index>(type.size());
  GRAIN_CHECK(k >= 1 && t >= 0 && t + k < static_cast<int>(trajectory.position.size()));
  GRAIN_CHECK(static_cast<int>(history.size()) == C + 1 && offset.rows() == n);
  GRAIN_CHECK(weights.empty() || static_cast<int>(weights.size()) == 1 || static_cast<int>(weights.size()) == k);
  for (const std::vector<float>& w : weights) GRAIN_CHECK(w.empty() || static_cast<Eigen::Index>(w.size()) == n);
  // train.unroll_target: bounded (with clamp_to_bounds): the sand of the input frames and of
  // the targets (the truth shifted by the offset) clamped to the scene bounds, as a clamped
  // rollout's sand always is; a grain the simulator spilled past them starts and is scored
  // where the rollout can have it.
  const bool bounded = bounded_truth && model.clamp_to_bounds;
  const auto clamp = [&model](double v, int d) {
    return std::clamp(v, model.features.lower(d), model.features.upper(d));
  };
  std::vector<Positions<T>> frames = history;
  std::vector<std::vector<char>> held;  // [C + 1][N x 3]: 1 where an input frame's component was clamped
  std::vector<Positionsd> target;       // [k + 1]: frames t .. t + k, clamped, offset included
  if (bounded) {
    held.assign(C + 1, std::vector<char>(static_cast<size_t>(n) * 3, 0));
    for (int m = 0; m <= C; ++m) {
      for (Eigen::Index i = 0; i < n; ++i) {
        for (int d = 0; type[i] == 0 && d < 3; ++d) {
          const T v = static_cast<T>(clamp(static_cast<double>(frames[m](i, d)), d));
          held[m][i * 3 + d] = v != frames[m](i, d);
          frames[m](i, d) = v;
        }
      }
    }
    for (int j = 0; j <= k; ++j) {
      Positionsd frame = trajectory.position[t + j].template cast<double>();
      for (Eigen::Index i = 0; i < n; ++i) {
        for (int d = 0; type[i] == 0 && d < 3; ++d) frame(i, d) = clamp(frame(i, d) + offset(i, d), d);
      }
      target.push_back(std::move(frame));
    }
  }
  // The frames: the given C + 1, then the model's own k.
  std::vector<StepTape<T>> tapes(k);
  std::vector<CupMotion> motions(k);
  std::vector<char> has_cup(k);
  for (int j = 0; j < k; ++j) {
    const std::vector<Positions<T>> input(frames.begin() + j, frames.begin() + j + C + 1);
    has_cup[j] = CupMotionAt(trajectory, t + j, &motions[j], model.PastPoses());
    const Positions<T> next_rigid = trajectory.position[t + j + 1].template cast<T>();
    frames.push_back(
        StepForward(model, network, input, next_rigid, type, has_cup[j] ? &motions[j] : nullptr, &tapes[j], pack));
  }
  double sand = 0;
  for (int i : type) sand += i == 0;
  if (sand == 0) return T(0);
  const double scale = 1.0 / (k * 3.0 * sand);
  const Eigen::Array3d s = model.acc_std.array();
  std::vector<Positions<T>> d_frames(frames.size(), Positions<T>::Zero(n, 3));
  double loss = 0;
  for (int j = 1; j <= k; ++j) {
    const Positions<T>& p = frames[C + j];
    const Positions<T>& before = frames[C + j - 1];
    const Positionsf& truth = trajectory.position[t + j];
    const Positionsf& truth_before = trajectory.position[t + j - 1];
    const double c = j * (j + 1) / 2.0;
    const std::vector<float>* weight = weights.empty() ? nullptr : &weights[weights.size() == 1 ? 0 : j - 1];
    if (weight && weight->empty()) weight = nullptr;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (type[i] != 0) continue;
      const double w = weight ? (*weight)[i] : 1.0;
      for (int d = 0; d < 3; ++d) {
        const double ep = bounded ? static_cast<double>(p(i, d)) - target[j](i, d)
                                  : static_cast<double>(p(i, d)) - truth(i, d) - static_cast<double>(offset(i, d));
        const double ev = static_cast<double>(p(i, d) - before(i, d)) -
                          (bounded ? target[j](i, d) - target[j - 1](i, d) : truth(i, d) - truth_before(i, d));
        const double sp = c * s(d), sv = j * s(d);
        loss += 0.5 * w * (ep * ep / (sp * sp) + ev * ev / (sv * sv));
        const double dp = scale * w * ep / (sp * sp), dv = scale * w * ev / (sv * sv);
        d_frames[C + j](i, d) += static_cast<T>(dp + dv);
        d_frames[C + j - 1](i, d) -= static_cast<T>(dv);
      }
    }
  }
  loss *= scale;
  if (grad != nullptr || d_history != nullptr) {
    for (int j = k; j-- > 0;) {
      const std::vector<Positions<T>> input(frames.begin() + j, frames.begin() + j + C + 1);
      std::vector<Positions<T>> d_input(d_frames.begin() + j, d_frames.begin() + j + C + 1);
      StepBackward(model, network, input, type, has_cup[j] ? &motions[j] : nullptr, tapes[j], d_frames[C + 1 + j],
                   &d_input, grad, pack);
      for (int m = 0; m <= C; ++m) d_frames[j + m] = std::move(d_input[m]);
    }
    if (d_history) {
      d_history->assign(d_frames.begin(), d_frames.begin() + C + 1);
      // A clamped input component does not move with the given one.
      for (size_t m = 0; m < held.size(); ++m) {
        for (Eigen::Index i = 0; i < n; ++i) {
          for (int d = 0; d < 3; ++d) {
            if (held[m][i * 3 + d]) (*d_history)[m](i, d) = 0;
          }
        }
      }
    }
  }
  return static_cast<T>(loss);
}

template Positionsf StepForward(const LearnedSimulator&, const NetworkParameters<float>&,
                                const std::vector<Positionsf>&, const Positionsf&, const std::vector<int>&,
                                const CupMotion*, StepTape<float>*, const NetworkPack*, bool, const Graph*);
template Positionsd StepForward(const LearnedSimulator&, const NetworkParameters<double>&,
                                const std::vector<Positionsd>&, const Positionsd&, const std::vector<int>&,
                                const CupMotion*, StepTape<double>*, const NetworkPack*, bool, const Graph*);
template void StepBackward(const LearnedSimulator&, const NetworkParameters<float>&, const std::vector<Positionsf>&,
                           const std::vector<int>&, const CupMotion*, const StepTape<float>&, const Positionsf&,
                           std::vector<Positionsf>*, NetworkParameters<float>*, const NetworkPack*, Positionsf*,
                           CupMotionGradient*);
template void StepBackward(const LearnedSimulator&, const NetworkParameters<double>&, const std::vector<Positionsd>&,
                           const std::vector<int>&, const CupMotion*, const StepTape<double>&, const Positionsd&,
                           std::vector<Positionsd>*, NetworkParameters<double>*, const NetworkPack*, Positionsd*,
                           CupMotionGradient*);
template float UnrolledLoss(const LearnedSimulator&, const NetworkParameters<float>&, const Trajectory&, int,
                            const std::vector<Positionsf>&, int, const Positionsf&,
                            const std::vector<std::vector<float>>&, NetworkParameters<float>*, std::vector<Positionsf>*,
                            const NetworkPack*, bool);
template double UnrolledLoss(const LearnedSimulator&, const NetworkParameters<double>&, const Trajectory&, int,
                             const std::vector<Positionsd>&, int, const Positionsd&,
                             const std::vector<std::vector<float>>&, NetworkParameters<double>*,
                             std::vector<Positionsd>*, const NetworkPack*, bool);

}  // namespace grain
