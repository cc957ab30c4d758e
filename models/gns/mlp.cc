#include "models/gns/mlp.h"

#include <cmath>

#include "common/error.h"

namespace grain {

template <class T>
MlpParameters<T> MlpParameters<T>::ZerosLike() const {
  MlpParameters<T> zeros;
  for (const auto& w : weight) zeros.weight.push_back(MatrixRows<T>::Zero(w.rows(), w.cols()));
  for (const auto& b : bias) zeros.bias.push_back(Eigen::Matrix<T, Eigen::Dynamic, 1>::Zero(b.size()));
  zeros.norm_scale = Eigen::Matrix<T, Eigen::Dynamic, 1>::Zero(norm_scale.size());
  zeros.norm_shift = Eigen::Matrix<T, Eigen::Dynamic, 1>::Zero(norm_shift.size());
  return zeros;
}

template <class T>
template <class U>
MlpParameters<U> MlpParameters<T>::Cast() const {
  MlpParameters<U> out;
  for (const auto& w : weight) out.weight.push_back(w.template cast<U>());
  for (const auto& b : bias) out.bias.push_back(b.template cast<U>());
  out.norm_scale = norm_scale.template cast<U>();
  out.norm_shift = norm_shift.template cast<U>();
  return out;
}

MlpParameters<float> MakeMlp(const std::vector<int>& sizes, bool layer_norm, std::mt19937_64* generator) {
  GRAIN_CHECK(sizes.size() >= 2);
  MlpParameters<float> mlp;
  for (size_t layer = 0; layer + 1 < sizes.size(); ++layer) {
    const int in = sizes[layer], out = sizes[layer + 1];
    const float bound = 1.0f / std::sqrt(static_cast<float>(in));
    std::uniform_real_distribution<float> uniform(-bound, bound);
    MatrixRows<float> w(out, in);
    for (int i = 0; i < w.size(); ++i) w.data()[i] = uniform(*generator);
    Eigen::VectorXf b(out);
    for (int i = 0; i < out; ++i) b(i) = uniform(*generator);
    mlp.weight.push_back(std::move(w));
    mlp.bias.push_back(std::move(b));
  }
  if (layer_norm) {
    mlp.norm_scale = Eigen::VectorXf::Ones(sizes.back());
    mlp.norm_shift = Eigen::VectorXf::Zero(sizes.back());
  }
  return mlp;
}

template <class T>
MatrixRows<T> MlpForward(const MlpParameters<T>& mlp, const MatrixRows<T>& x, MlpTape<T>* tape) {
  const size_t layers = mlp.weight.size();
  tape->inputs.resize(layers);
  tape->pre.resize(layers);
  MatrixRows<T> h = x;
  for (size_t layer = 0; layer < layers; ++layer) {
    GRAIN_CHECK(h.cols() == mlp.weight[layer].cols());
    tape->inputs[layer] = h;
    tape->pre[layer] = (h * mlp.weight[layer].transpose()).rowwise() + mlp.bias[layer].transpose();
    h = layer + 1 < layers ? MatrixRows<T>(tape->pre[layer].cwiseMax(T(0))) : tape->pre[layer];
  }
  if (mlp.norm_scale.size() == 0) return h;
  // LayerNorm over each row: (h - mean) / sqrt(var + eps) * gamma + beta (biased variance).
  const Eigen::Matrix<T, Eigen::Dynamic, 1> mean = h.rowwise().mean();
  MatrixRows<T> centred = h.colwise() - mean;
  const Eigen::Matrix<T, Eigen::Dynamic, 1> variance = centred.cwiseAbs2().rowwise().mean();
  tape->inverse_std = (variance.array() + T(kLayerNormEpsilon)).rsqrt().matrix();
  tape->normalized = centred.array().colwise() * tape->inverse_std.array();
  return (tape->normalized.array().rowwise() * mlp.norm_scale.transpose().array()).rowwise() +
         mlp.norm_shift.transpose().array();
}

template <class T>
MatrixRows<T> MlpBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, const MatrixRows<T>& dy,
                          MlpParameters<T>* grad) {
  MatrixRows<T> d = dy;
  if (mlp.norm_scale.size() > 0) {
    grad->norm_scale += (dy.array() * tape.normalized.array()).colwise().sum().matrix().transpose();
    grad->norm_shift += dy.colwise().sum().transpose();
    // d/dh of LayerNorm: inv_std * (g - mean(g) - xhat * mean(g * xhat)), g = dy * gamma.
    const MatrixRows<T> g = dy.array().rowwise() * mlp.norm_scale.transpose().array();
    const Eigen::Matrix<T, Eigen::Dynamic, 1> mean_g = g.rowwise().mean();
    const Eigen::Matrix<T, Eigen::Dynamic, 1> mean_gx = (g.array() * tape.normalized.array()).rowwise().mean();
    d = ((g.colwise() - mean_g).array() - tape.normalized.array().colwise() * mean_gx.array()).colwise() *
        tape.inverse_std.array();
  }
  for (size_t layer = mlp.weight.size(); layer-- > 0;) {
    if (layer + 1 < mlp.weight.size()) {
      d = (tape.pre[layer].array() > T(0)).select(d, T(0));  // ReLU
    }
    grad->weight[layer] += d.transpose() * tape.inputs[layer];
    grad->bias[layer] += d.colwise().sum().transpose();
    d = d * mlp.weight[layer];
  }
  return d;
}

template struct MlpParameters<float>;
template struct MlpParameters<double>;
template MlpParameters<double> MlpParameters<float>::Cast<double>() const;
template MlpParameters<float> MlpParameters<double>::Cast<float>() const;
template MatrixRows<float> MlpForward(const MlpParameters<float>&, const MatrixRows<float>&, MlpTape<float>*);
template MatrixRows<double> MlpForward(const MlpParameters<double>&, const MatrixRows<double>&, MlpTape<double>*);
template MatrixRows<float> MlpBackward(const MlpParameters<float>&, const MlpTape<float>&, const MatrixRows<float>&,
                                       MlpParameters<float>*);
template MatrixRows<double> MlpBackward(const MlpParameters<double>&, const MlpTape<double>&,
                                        const MatrixRows<double>&, MlpParameters<double>*);

}  // namespace grain
