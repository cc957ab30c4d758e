#include "models/gns/mlp.h"

#include <random>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace grain {
namespace {

using MatrixD = MatrixRows<double>;

MatrixD Random(int rows, int cols, std::mt19937_64* generator) {
  return testing::RandomNormal<MatrixD>(rows, cols, generator);
}

// L = sum(y .* R): dL/dy = R.
double Loss(const MlpParameters<double>& mlp, const MatrixD& x, const MatrixD& r) {
  MlpTape<double> tape;
  return (MlpForward(mlp, x, &tape).array() * r.array()).sum();
}

// Central differences of the loss for each entry of `value`, against `analytic`.
template <class Block>
double WorstRelativeError(MlpParameters<double>* mlp, Block* value, const Block& analytic, const MatrixD& x,
                          const MatrixD& r) {
  const double h = 1e-6;
  double worst = 0;
  for (int i = 0; i < value->size(); ++i) {
    const double saved = value->data()[i];
    value->data()[i] = saved + h;
    const double plus = Loss(*mlp, x, r);
    value->data()[i] = saved - h;
    const double minus = Loss(*mlp, x, r);
    value->data()[i] = saved;
    const double numeric = (plus - minus) / (2 * h);
    worst = std::max(worst, std::abs(numeric - analytic.data()[i]) / std::max(1.0, std::abs(numeric)));
  }
  return worst;
}

TEST(MlpTest, EveryParameterBlockAndTheInputGradientMatchFiniteDifferences) {
  for (bool layer_norm : {false, true}) {
    std::mt19937_64 generator(layer_norm ? 2 : 1);
    MlpParameters<double> mlp = MakeMlp({7, 16, 16, 5}, layer_norm, &generator).Cast<double>();
    if (layer_norm) {  // away from the identity so that gamma and beta matter
      mlp.norm_scale = Random(5, 1, &generator).col(0);
      mlp.norm_shift = Random(5, 1, &generator).col(0);
    }
    MatrixD x = Random(6, 7, &generator);
    const MatrixD r = Random(6, 5, &generator);
    MlpTape<double> tape;
    MlpForward(mlp, x, &tape);
    MlpParameters<double> grad = mlp.ZerosLike();
    const MatrixD dx = MlpBackward(mlp, tape, r, &grad);
    // Stated tolerance: 1e-6 relative (double evaluation, step 1e-6).
    for (size_t layer = 0; layer < mlp.weight.size(); ++layer) {
      EXPECT_LT(WorstRelativeError(&mlp, &mlp.weight[layer], grad.weight[layer], x, r), 1e-6) << "weight " << layer;
      EXPECT_LT(WorstRelativeError(&mlp, &mlp.bias[layer], grad.bias[layer], x, r), 1e-6) << "bias " << layer;
    }
    if (layer_norm) {
      EXPECT_LT(WorstRelativeError(&mlp, &mlp.norm_scale, grad.norm_scale, x, r), 1e-6);
      EXPECT_LT(WorstRelativeError(&mlp, &mlp.norm_shift, grad.norm_shift, x, r), 1e-6);
    }
    // dL/dx by differences of the input.
    const double h = 1e-6;
    double worst = 0;
    for (int i = 0; i < x.size(); ++i) {
      const double saved = x.data()[i];
      x.data()[i] = saved + h;
      const double plus = Loss(mlp, x, r);
      x.data()[i] = saved - h;
      const double minus = Loss(mlp, x, r);
      x.data()[i] = saved;
      worst = std::max(worst, std::abs((plus - minus) / (2 * h) - dx.data()[i]));
    }
    EXPECT_LT(worst, 1e-6) << "input, layer_norm " << layer_norm;
  }
}

TEST(MlpTest, FloatPassesAgreeWithDoubleToSinglePrecision) {
  std::mt19937_64 generator(3);
  const MlpParameters<float> mlp = MakeMlp({9, 32, 32, 8}, true, &generator);
  const MatrixD x = Random(10, 9, &generator), r = Random(10, 8, &generator);
  MlpTape<float> tape_f;
  MlpTape<double> tape_d;
  const MatrixRows<float> y_f = MlpForward(mlp, MatrixRows<float>(x.cast<float>()), &tape_f);
  const MatrixD y_d = MlpForward(mlp.Cast<double>(), x, &tape_d);
  EXPECT_LT((y_f.cast<double>() - y_d).cwiseAbs().maxCoeff(), 1e-4);
  MlpParameters<float> grad_f = mlp.ZerosLike();
  MlpParameters<double> grad_d = mlp.Cast<double>().ZerosLike();
  MlpBackward(mlp, tape_f, MatrixRows<float>(r.cast<float>()), &grad_f);
  MlpBackward(mlp.Cast<double>(), tape_d, r, &grad_d);
  for (size_t layer = 0; layer < 3; ++layer) {
    EXPECT_LT((grad_f.weight[layer].cast<double>() - grad_d.weight[layer]).cwiseAbs().maxCoeff(),
              1e-4 * std::max(1.0, grad_d.weight[layer].cwiseAbs().maxCoeff()));
  }
}

}  // namespace
}  // namespace grain
