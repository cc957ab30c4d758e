#include "models/gns/optimizer.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace grain {
namespace {

TEST(OptimizerTest, L1LossAndItsGradientMatchFiniteDifferencesAndTheMask) {
  std::mt19937_64 generator(7);
  std::normal_distribution<double> normal;
  MatrixRows<double> prediction(6, 3), target(6, 3);
  for (int i = 0; i < 18; ++i) prediction.data()[i] = normal(generator), target.data()[i] = normal(generator);
  const std::vector<char> mask = {1, 0, 1, 1, 0, 1};  // L_g: sand rows only
  MatrixRows<double> gradient;
  const double loss = L1Loss(prediction, target, mask, &gradient);
  double expected = 0;
  for (int i : {0, 2, 3, 5}) expected += (prediction.row(i) - target.row(i)).cwiseAbs().sum();
  EXPECT_NEAR(loss, expected / 12, 1e-15);
  const double h = 1e-7;
  for (int i = 0; i < 18; ++i) {
    MatrixRows<double> plus = prediction, minus = prediction, ignored;
    plus.data()[i] += h;
    minus.data()[i] -= h;
    const double numeric = (L1Loss(plus, target, mask, &ignored) - L1Loss(minus, target, mask, &ignored)) / (2 * h);
    EXPECT_NEAR(gradient.data()[i], numeric, 1e-7) << i;
  }
  EXPECT_EQ(gradient.row(1).cwiseAbs().sum(), 0);
}

TEST(OptimizerTest, L2LossIsTheMaskedMeanSquaredErrorAndItsGradientMatchesFiniteDifferences) {
  std::mt19937_64 generator(8);
  std::normal_distribution<double> normal;
  MatrixRows<double> prediction(5, 3), target(5, 3);
  for (int i = 0; i < 15; ++i) prediction.data()[i] = normal(generator), target.data()[i] = normal(generator);
  const std::vector<char> mask = {1, 1, 0, 1, 0};
  MatrixRows<double> gradient;
  const double loss = L2Loss(prediction, target, mask, &gradient);
  double expected = 0;
  for (int i : {0, 1, 3}) expected += (prediction.row(i) - target.row(i)).squaredNorm();
  EXPECT_NEAR(loss, expected / 9, 1e-15);
  const double h = 1e-6;
  for (int i = 0; i < 15; ++i) {
    MatrixRows<double> plus = prediction, minus = prediction, ignored;
    plus.data()[i] += h;
    minus.data()[i] -= h;
    const double numeric = (L2Loss(plus, target, mask, &ignored) - L2Loss(minus, target, mask, &ignored)) / (2 * h);
    EXPECT_NEAR(gradient.data()[i], numeric, 1e-8) << i;
  }
  EXPECT_EQ(gradient.row(2).cwiseAbs().sum() + gradient.row(4).cwiseAbs().sum(), 0);
  EXPECT_EQ(L2Loss(target, target, mask, &gradient), 0);
}

// train.cup_weight: with row weights, both losses are the brute-force weighted sums over the
// masked rows divided by the unweighted count, and their gradients match finite differences.
TEST(OptimizerTest, WeightedLossesAreTheWeightedSumsAndTheirGradientsMatchFiniteDifferences) {
  std::mt19937_64 generator(9);
  std::normal_distribution<double> normal;
  MatrixRows<double> prediction(6, 3), target(6, 3);
  for (int i = 0; i < 18; ++i) prediction.data()[i] = normal(generator), target.data()[i] = normal(generator);
  const std::vector<char> mask = {1, 0, 1, 1, 1, 0};
  const std::vector<float> weight = {4, 7, 1, 0.5f, 4, 2};
  for (bool squared : {false, true}) {
    const auto loss = [&](const MatrixRows<double>& p, MatrixRows<double>* g) {
      return squared ? L2Loss(p, target, mask, g, &weight) : L1Loss(p, target, mask, g, &weight);
    };
    MatrixRows<double> gradient;
    const double value = loss(prediction, &gradient);
    double expected = 0;
    for (int i : {0, 2, 3, 4}) {
      const auto e = (prediction.row(i) - target.row(i)).array();
      expected += weight[i] * (squared ? e.square().sum() : e.abs().sum());
    }
    EXPECT_NEAR(value, expected / 12, 1e-14) << (squared ? "L2" : "L1");
    const double h = 1e-6;
    for (int i = 0; i < 18; ++i) {
      MatrixRows<double> plus = prediction, minus = prediction, ignored;
      plus.data()[i] += h;
      minus.data()[i] -= h;
      EXPECT_NEAR(gradient.data()[i], (loss(plus, &ignored) - loss(minus, &ignored)) / (2 * h), 1e-7) << i;
    }
  }
}

TEST(OptimizerTest, TheWeightAverageIsTheBiasCorrectedExponentialMeanOfEveryBlock) {
  NetworkShape shape;
  shape.latent = shape.hidden = 4;
  shape.K = 2;
  std::mt19937_64 generator(3);
  std::vector<NetworkParameters<float>> steps;
  for (int s = 0; s < 4; ++s) steps.push_back(MakeNetwork(shape, &generator));
  const double d = 0.9;
  WeightAverage average(steps[0], d);
  for (const auto& w : steps) average.Update(w);
  const NetworkParameters<float> a = average.Averaged();
  // The closed form, weight by weight, on the first and the last block.
  const auto expected = [&](const auto& pick) {
    double sum = 0, norm = 0;
    for (int s = 0; s < 4; ++s)
      sum += (1 - d) * std::pow(d, 3 - s) * pick(steps[s]), norm += (1 - d) * std::pow(d, 3 - s);
    return sum / norm;
  };
  EXPECT_NEAR(a.node_encoder.weight[0](1, 2), expected([](const auto& w) { return w.node_encoder.weight[0](1, 2); }),
              1e-6);
  EXPECT_NEAR(a.node_update[1].bias[0](0), expected([](const auto& w) { return w.node_update[1].bias[0](0); }), 1e-6);
  EXPECT_NEAR(a.decoder.weight.back()(0, 0), expected([](const auto& w) { return w.decoder.weight.back()(0, 0); }),
              1e-6);
  // One update returns the weights themselves (the bias correction), and a constant stays.
  WeightAverage once(steps[2], 0.999);
  once.Update(steps[2]);
  EXPECT_NEAR(once.Averaged().edge_update[0].weight[1](2, 3), steps[2].edge_update[0].weight[1](2, 3), 1e-5);
}

TEST(OptimizerTest, ScheduleIsConstantThenDecays) {
  EXPECT_EQ(LearningRate(1e-4, 500, 0.997, 0), 1e-4);
  EXPECT_EQ(LearningRate(1e-4, 500, 0.997, 499), 1e-4);
  EXPECT_NEAR(LearningRate(1e-4, 500, 0.997, 500), 1e-4 * 0.997, 1e-18);
  EXPECT_NEAR(LearningRate(1e-4, 500, 0.997, 1999), 1e-4 * std::pow(0.997, 1500), 1e-18);
}

TEST(OptimizerTest, AdamsFirstStepMovesEachParameterByTheRateAgainstItsGradientSign) {
  std::mt19937_64 generator(8);
  NetworkShape shape;
  shape.node_in = 3, shape.edge_in = 4, shape.latent = 4, shape.hidden = 4, shape.K = 1;
  NetworkParameters<float> network = MakeNetwork(shape, &generator);
  const NetworkParameters<float> before = network;
  NetworkParameters<float> gradient = network.ZerosLike();
  gradient.decoder.weight[0].setConstant(0.5f);
  gradient.decoder.bias[0].setConstant(-2.0f);
  Adam adam(network);
  adam.Step(gradient, 1e-3, &network);
  // m_hat = g, v_hat = g^2: the step is rate * g / (|g| + eps).
  // Weights are float: the difference carries their rounding (~6e-8 at magnitude 1).
  EXPECT_NEAR((network.decoder.weight[0] - before.decoder.weight[0]).maxCoeff(), -1e-3, 2e-7);
  EXPECT_NEAR((network.decoder.bias[0] - before.decoder.bias[0]).minCoeff(), 1e-3, 2e-7);
  EXPECT_EQ(network.node_encoder.weight[0], before.node_encoder.weight[0]);  // zero gradient: no move
}

TEST(OptimizerTest, ClippingScalesTheGradientToTheCapAlongItsDirection) {
  NetworkShape shape;
  shape.latent = shape.hidden = 4;
  shape.K = 2;
  std::mt19937_64 generator(5);
  const NetworkParameters<float> gradient = MakeNetwork(shape, &generator);
  // The norm by brute force over every block of every MLP.
  double sum = 0;
  std::vector<const MlpParameters<float>*> mlps = {&gradient.node_encoder, &gradient.edge_encoder, &gradient.decoder};
  for (const auto& m : gradient.edge_update) mlps.push_back(&m);
  for (const auto& m : gradient.node_update) mlps.push_back(&m);
  for (const MlpParameters<float>* m : mlps) {
    for (const auto& w : m->weight) sum += w.cast<double>().squaredNorm();
    for (const auto& b : m->bias) sum += b.cast<double>().squaredNorm();
    sum += m->norm_scale.cast<double>().squaredNorm() + m->norm_shift.cast<double>().squaredNorm();
  }
  const double norm = std::sqrt(sum);
  ASSERT_GT(norm, 1);
  EXPECT_NEAR(gradient.SquaredNorm(), sum, 1e-9 * sum);
  // Above the norm, or 0: left bit for bit.
  for (double cap : {0.0, 2 * norm}) {
    NetworkParameters<float> same = gradient;
    EXPECT_NEAR(ClipGradientNorm(&same, cap), norm, 1e-9 * norm);
    EXPECT_EQ(same.decoder.weight[0], gradient.decoder.weight[0]);
    EXPECT_EQ(same.node_update[1].bias[0], gradient.node_update[1].bias[0]);
  }
  // Below it: the norm is the cap, every entry scaled by cap / norm.
  NetworkParameters<float> clipped = gradient;
  const double cap = norm / 4;
  EXPECT_NEAR(ClipGradientNorm(&clipped, cap), norm, 1e-9 * norm);
  EXPECT_NEAR(std::sqrt(clipped.SquaredNorm()), cap, 1e-5 * cap);
  EXPECT_NEAR(clipped.edge_update[0].weight[1](2, 3), gradient.edge_update[0].weight[1](2, 3) / 4, 1e-6);
  EXPECT_NEAR(clipped.decoder.weight[0](0, 0), gradient.decoder.weight[0](0, 0) / 4, 1e-6);
}

}  // namespace
}  // namespace grain
