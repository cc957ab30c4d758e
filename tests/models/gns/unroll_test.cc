#include "models/gns/unroll.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "models/gns/optimizer.h"

namespace grain {
namespace {

// A small scene: 14 sand grains in and around a cup that tilts and slides, each grain
// drifting on its own (so the truth is neither glued nor at rest), and 8 cup particles.
Trajectory SmallScene(const Cup& cup, int frames) {
  const int sand = 14, rigid = 8;
  Trajectory trajectory;
  trajectory.particle_type.assign(sand + rigid, 0);
  std::fill(trajectory.particle_type.begin() + sand, trajectory.particle_type.end(), 1);
  std::vector<Eigen::Vector3d> local;
  for (int i = 0; i < sand; ++i) {
    // Most in the cavity, two beside the wall and two above the rim (the carry's fade).
    const double angle = 0.9 * i;
    const double radius = i < 10 ? 0.006 + 0.002 * (i % 4) : cup.outer_radius() + 0.004;
    const double z = i < 12 ? 0.015 + 0.006 * (i % 5) : cup.height() + 0.006;
    local.emplace_back(radius * std::cos(angle), radius * std::sin(angle), z);
  }
  for (int i = 0; i < rigid; ++i) {
    local.emplace_back(cup.outer_radius() * std::cos(0.8 * i), cup.outer_radius() * std::sin(0.8 * i), 0.012 * i);
  }
  for (int t = 0; t < frames; ++t) {
    const CupPose pose{0.01 * t + 0.001 * t * t, 0.0015 * t};
    Positionsf p(sand + rigid, 3);
    for (int i = 0; i < sand + rigid; ++i) {
      Eigen::Vector3d x = cup.ToWorld(pose, local[i]);
      if (i < sand) x += Eigen::Vector3d(1e-4 * std::sin(0.7 * t + i), -2e-4 * t * (i % 3), -1e-4 * t * t * (i % 2));
      p.row(i) = x.transpose().cast<float>();
    }
    trajectory.position.push_back(p);
    trajectory.cup_pose.push_back({static_cast<float>(pose.rotation), static_cast<float>(pose.translation)});
  }
  return trajectory;
}

LearnedSimulator SmallModel(bool cup_frame, bool cup_features) {
  LearnedSimulator model;
  model.features.C = 2;
  model.features.cup = CupConfig{};
  model.features.cup_frame = cup_frame;
  model.features.cup_distance = cup_features;
  model.features.radius = 0.02;
  model.features.lower = Eigen::Vector3d(-0.2, -0.2, -0.2);
  model.features.upper = Eigen::Vector3d(0.3, 0.4, 0.45);
  model.features.vel_mean = Eigen::Vector3d(1e-5, 2e-4, -1e-4);
  model.features.vel_std = Eigen::Vector3d(1e-3, 2e-3, 1.5e-3);
  model.graph.radius = 0.02;
  model.acc_mean = Eigen::Vector3d(0, 1e-5, -1e-4);
  model.acc_std = Eigen::Vector3d(2e-4, 5e-4, 6e-4);
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 2;
  std::mt19937_64 generator(7);
  model.network = MakeNetwork(shape, &generator);
  // A decoder of larger weights, so that the network's output moves the grains by more than
  // the acceleration std and the unrolled frames depend on it.
  model.network.decoder.weight.back() *= 3.0f;
  return model;
}

struct Case {
  LearnedSimulator model;
  Trajectory truth;
  std::vector<Positionsd> history;
  Positionsd offset;
  std::vector<std::vector<float>> weights;  // one per step
  int t = 4, k = 4;
  bool bounded = false;  // train.unroll_target: bounded
};

Case MakeCase(bool cup_frame, bool cup_features) {
  const Cup cup{CupConfig{}};
  Case c{SmallModel(cup_frame, cup_features), SmallScene(cup, 14), {}, {}, {}};
  std::mt19937_64 generator(11);
  std::normal_distribution<double> noise(0, 2e-4);
  const int C = c.model.features.C;
  for (int j = c.t - C; j <= c.t; ++j) {
    Positionsd frame = c.truth.position[j].cast<double>();
    for (Eigen::Index i = 0; i < 14; ++i)
      for (int d = 0; d < 3; ++d) frame(i, d) += noise(generator);
    c.history.push_back(frame);
  }
  c.offset = c.history.back() - c.truth.position[c.t].cast<double>();
  c.offset.bottomRows(8).setZero();
  // Weights of their own per step enter each step's terms.
  for (int j = 0; j < c.k; ++j) {
    c.weights.emplace_back(22, 1.0f);
    for (int i = j % 3; i < 14; i += 3) c.weights[j][i] = 2.0f + j;
  }
  return c;
}

double Loss(const Case& c, const NetworkParameters<double>& network, const std::vector<Positionsd>& history) {
  return UnrolledLoss(c.model, network, c.truth, c.t, history, c.k, c.offset, c.weights,
                      static_cast<NetworkParameters<double>*>(nullptr), nullptr, nullptr, c.bounded);
}

// Central differences of the loss in every entry of `block` (every `stride`-th), held to
// the analytic gradient; returns the number checked.
template <class Block>
int CheckBlock(const Case& c, NetworkParameters<double>* network, Block* block, const Block& analytic,
               const std::vector<Positionsd>& history, int stride, const std::string& name) {
  const double h = 1e-6;
  int checked = 0;
  for (Eigen::Index i = 0; i < block->size(); i += stride) {
    const double saved = block->data()[i];
    block->data()[i] = saved + h;
    const double plus = Loss(c, *network, history);
    block->data()[i] = saved - h;
    const double minus = Loss(c, *network, history);
    block->data()[i] = saved;
    const double numeric = (plus - minus) / (2 * h);
    EXPECT_NEAR(analytic.data()[i], numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << name << " entry " << i;
    ++checked;
  }
  return checked;
}

// A z bound between the sand's heights in the input frames, at least 1 mm from each (central
// differences must not cross it), with sand on both sides.
double BoundBetweenTheSand(const Case& c) {
  std::vector<double> z;
  for (const Positionsd& frame : c.history)
    for (Eigen::Index i = 0; i < 14; ++i) z.push_back(frame(i, 2));
  std::sort(z.begin(), z.end());
  for (size_t i = z.size() / 2; i + 1 < z.size(); ++i) {
    if (z[i + 1] - z[i] > 2e-3) return (z[i] + z[i + 1]) / 2;
  }
  ADD_FAILURE() << "no gap of 2 mm in the sand's heights";
  return z.back();
}

void CheckGradients(bool cup_frame, bool cup_features, bool bounded = false, bool rest_statistics = false) {
  Case c = MakeCase(cup_frame, cup_features);
  if (bounded) {
    c.bounded = true;
    c.model.clamp_to_bounds = true;
    c.model.features.upper(2) = BoundBetweenTheSand(c);
  }
  if (rest_statistics) {
    // Every grain at rest (a speed no grain reaches, so that no difference crosses it): the
    // flag's column and the resting statistics in the decoder, forward and backward.
    c.model.features.rest_flag = true;
    c.model.features.rest_speed = 1.0;
    c.model.rest_acc_mean = Eigen::Vector3d(2e-5, -1e-5, 3e-5);
    c.model.rest_acc_std = Eigen::Vector3d(4e-4, 3e-4, 8e-4);
    NetworkShape shape;
    shape.node_in = c.model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 2;
    std::mt19937_64 generator(7);
    c.model.network = MakeNetwork(shape, &generator);
    c.model.network.decoder.weight.back() *= 3.0f;
  }
  NetworkParameters<double> network = c.model.network.Cast<double>();
  NetworkParameters<double> grad = network.ZerosLike();
  std::vector<Positionsd> d_history;
  const double loss = UnrolledLoss(c.model, network, c.truth, c.t, c.history, c.k, c.offset, c.weights, &grad,
                                   &d_history, nullptr, c.bounded);
  ASSERT_TRUE(std::isfinite(loss));
  ASSERT_GT(loss, 0.1) << "the unrolled frames should be far enough from the truth to be scored";
  int checked = 0;
  for (auto* pair : {&network.node_encoder, &network.edge_encoder, &network.decoder, &network.edge_update[1],
                     &network.node_update[0]}) {
    const MlpParameters<double>& g = pair == &network.node_encoder     ? grad.node_encoder
                                     : pair == &network.edge_encoder   ? grad.edge_encoder
                                     : pair == &network.decoder        ? grad.decoder
                                     : pair == &network.edge_update[1] ? grad.edge_update[1]
                                                                       : grad.node_update[0];
    for (size_t layer = 0; layer < pair->weight.size(); ++layer) {
      checked += CheckBlock(c, &network, &pair->weight[layer], g.weight[layer], c.history, 7, "weight");
      checked += CheckBlock(c, &network, &pair->bias[layer], g.bias[layer], c.history, 3, "bias");
    }
  }
  // The input frames, every sand row and two cup rows: through the features, Eq. (4), the
  // carry and k steps of the model's own predictions.
  const double h = 1e-7;
  int positions = 0;
  for (int j = 0; j < static_cast<int>(c.history.size()); ++j) {
    for (Eigen::Index i : {0, 1, 2, 5, 9, 10, 11, 12, 13, 15, 18}) {
      for (int d = 0; d < 3; ++d) {
        std::vector<Positionsd> plus = c.history, minus = c.history;
        plus[j](i, d) += h, minus[j](i, d) -= h;
        const double numeric = (Loss(c, network, plus) - Loss(c, network, minus)) / (2 * h);
        EXPECT_NEAR(d_history[j](i, d), numeric, 1e-4 * std::max(1.0, std::abs(numeric)))
            << "frame " << j << " particle " << i << " axis " << d;
        ++positions;
      }
    }
  }
  EXPECT_GT(checked, 100);
  EXPECT_EQ(positions, 3 * 11 * 3);
}

TEST(UnrollTest, TheUnrolledLossGradientEqualsCentralDifferencesInTheWorldFrame) { CheckGradients(false, false); }

TEST(UnrollTest, TheUnrolledLossGradientEqualsCentralDifferencesInTheCupFrameWithCupFeatures) {
  CheckGradients(true, true);
}

TEST(UnrollTest, OneUnrolledStepIsTheOneStepSquaredLossOfTheNormalisedAcceleration) {
  // k = 1: the position and velocity errors are both the acceleration's, so the loss is the
  // L2 loss (optimizer.h) of the network's output against (a - mean) / std, with the weights.
  Case c = MakeCase(true, true);
  c.k = 1;
  c.weights.resize(1);
  const double unrolled = Loss(c, c.model.network.Cast<double>(), c.history);
  const NetworkParameters<double> network = c.model.network.Cast<double>();
  StepTape<double> tape;
  CupMotion motion;
  ASSERT_TRUE(CupMotionAt(c.truth, c.t, &motion, c.model.PastPoses()));
  const Positionsd next_rigid = c.truth.position[c.t + 1].cast<double>();
  StepForward(c.model, network, c.history, next_rigid, c.truth.particle_type, &motion, &tape);
  const MatrixRows<double> output = NetworkForward(network, tape.graph, tape.features.node, tape.features.edge,
                                                   static_cast<NetworkTape<double>*>(nullptr));
  MatrixRows<double> target(22, 3);
  std::vector<char> mask(22);
  for (Eigen::Index i = 0; i < 22; ++i) {
    mask[i] = c.truth.particle_type[i] == 0;
    for (int d = 0; d < 3; ++d) {
      // The target keeps the last input's displacement: p[t+1] + o - 2 p~[t] + p~[t-1], less the carry.
      const double a = c.truth.position[c.t + 1](i, d) + c.offset(i, d) - 2 * c.history[2](i, d) + c.history[1](i, d) -
                       tape.features.carried(i, d);
      target(i, d) = (a - c.model.acc_mean(d)) / c.model.acc_std(d);
    }
  }
  MatrixRows<double> gradient;
  const double one_step = L2Loss(output, target, mask, &gradient, &c.weights[0]);
  EXPECT_NEAR(unrolled, one_step, 1e-9 * one_step);
}

TEST(UnrollTest, TheBoundedTargetIsTheTruthClampedToTheScenesBounds) {
  // train.unroll_target: bounded starts the unroll from the input frames' sand clamped to the
  // bounds a clamped model is held to and scores it against the truth + offset clamped
  // alike: the same loss as the default mode from frames clamped by hand with no offset, and
  // another than the default mode's from the raw frames when the sand leaves the bounds.
  Case c = MakeCase(true, true);
  c.model.clamp_to_bounds = true;
  c.model.features.upper(2) = BoundBetweenTheSand(c);
  const auto clamped = [&](double v, int d) {
    return std::clamp(v, c.model.features.lower(d), c.model.features.upper(d));
  };
  Trajectory truth = c.truth;
  std::vector<Positionsd> history = c.history;
  int outside = 0;
  for (int j = 0; j < static_cast<int>(truth.position.size()); ++j) {
    for (Eigen::Index i = 0; i < 14; ++i) {  // the sand's rows (the cup's are given, not scored)
      for (int d = 0; d < 3; ++d) {
        const double v = truth.position[j](i, d) + (j >= c.t ? c.offset(i, d) : 0.0);
        outside += j > c.t && clamped(v, d) != v;
        truth.position[j](i, d) = static_cast<float>(clamped(v, d));
      }
    }
  }
  for (Positionsd& frame : history) {
    for (Eigen::Index i = 0; i < 14; ++i) {
      for (int d = 0; d < 3; ++d) {
        outside += clamped(frame(i, d), d) != frame(i, d);
        frame(i, d) = clamped(frame(i, d), d);
      }
    }
  }
  ASSERT_GT(outside, 10) << "the case should have sand outside the bounds";
  const NetworkParameters<double> network = c.model.network.Cast<double>();
  const auto loss = [&](const Trajectory& frames, const std::vector<Positionsd>& input, const Positionsd& offset,
                        bool bounded) {
    return UnrolledLoss(c.model, network, frames, c.t, input, c.k, offset, c.weights,
                        static_cast<NetworkParameters<double>*>(nullptr), nullptr, nullptr, bounded);
  };
  const Positionsd none = Positionsd::Zero(22, 3);
  const double bounded = loss(c.truth, c.history, c.offset, true);
  // The hand-clamped truth is float: equal to its rounding.
  EXPECT_NEAR(bounded, loss(truth, history, none, false), 1e-5 * bounded);
  EXPECT_GT(std::abs(bounded - loss(c.truth, c.history, c.offset, false)), 1e-3 * bounded);
  // Without clamp_to_bounds there is nothing to clamp to: the default mode.
  c.model.clamp_to_bounds = false;
  EXPECT_EQ(loss(c.truth, c.history, c.offset, true), loss(c.truth, c.history, c.offset, false));
}

TEST(UnrollTest, TheUnrolledLossGradientEqualsCentralDifferencesWithTheRestingSandsStatistics) {
  CheckGradients(true, true, false, /*rest_statistics=*/true);
}

TEST(UnrollTest, TheBoundedUnrolledLossGradientEqualsCentralDifferencesAndIsZeroWhereTheInputWasClamped) {
  CheckGradients(true, true, /*bounded=*/true);
}

}  // namespace
}  // namespace grain
