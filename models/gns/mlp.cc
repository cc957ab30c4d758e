#include "models/gns/mlp.h"

#include <cmath>

#include "common/error.h"
#include "models/gns/tiles.h"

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

template <class T>
void MlpParameters<T>::Add(const MlpParameters& other) {
  for (size_t layer = 0; layer < weight.size(); ++layer) {
    weight[layer] += other.weight[layer];
    bias[layer] += other.bias[layer];
  }
  norm_scale += other.norm_scale;
  norm_shift += other.norm_shift;
}

template <class T>
void MlpParameters<T>::Scale(T factor) {
  for (auto& w : weight) w *= factor;
  for (auto& b : bias) b *= factor;
  norm_scale *= factor;
  norm_shift *= factor;
}

template <class T>
double MlpParameters<T>::SquaredNorm() const {
  double sum = 0;
  const auto add = [&sum](const auto& block) {
    for (Eigen::Index i = 0; i < block.size(); ++i) sum += static_cast<double>(block.data()[i]) * block.data()[i];
  };
  for (const auto& w : weight) add(w);
  for (const auto& b : bias) add(b);
  add(norm_scale);
  add(norm_shift);
  return sum;
}

template <class T>
void MlpTape<T>::Resize(const MlpParameters<T>& mlp, Eigen::Index rows) {
  hidden.resize(mlp.weight.size() - 1);
  for (size_t layer = 0; layer + 1 < mlp.weight.size(); ++layer) hidden[layer].resize(rows, mlp.weight[layer].rows());
  if (mlp.norm_scale.size() > 0) {
    normalized.resize(rows, mlp.norm_scale.size());
    inverse_std.resize(rows);
  }
}

MlpParameters<float> MakeMlp(const std::vector<int>& sizes, bool layer_norm, std::mt19937_64* generator) {
  GRAIN_CHECK(sizes.size() >= 3);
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
void MlpTileForward(const MlpParameters<T>& mlp, Eigen::Index row, Eigen::Index n, MlpTape<T>* tape,
                    std::type_identity_t<RowsRef<T>> out, const bf16::MlpPack* pack) {
  const size_t layers = mlp.weight.size();
  {
    auto h = tape->hidden[0].middleRows(row, n);
    h = (h.rowwise() + mlp.bias[0].transpose()).cwiseMax(T(0));
  }
  for (size_t layer = 1; layer < layers; ++layer) {
    const auto in = tape->hidden[layer - 1].middleRows(row, n);
    const bf16::PackedB* packed = pack ? &pack->forward[layer][0] : nullptr;
    if (layer + 1 < layers) {
      auto h = tape->hidden[layer].middleRows(row, n);
      MultiplyInto<T>(in, mlp.weight[layer].transpose(), packed, h, false);
      h = (h.rowwise() + mlp.bias[layer].transpose()).cwiseMax(T(0));
    } else {
      MultiplyInto<T>(in, mlp.weight[layer].transpose(), packed, out, false);
      out.rowwise() += mlp.bias[layer].transpose();
    }
  }
  if (mlp.norm_scale.size() == 0) return;
  // LayerNorm over each row: (h - mean) / sqrt(var + eps) * gamma + beta (biased variance).
  const T width = static_cast<T>(out.cols());
  for (Eigen::Index i = 0; i < n; ++i) {
    auto y = out.row(i);
    auto x_hat = tape->normalized.row(row + i);
    const T mean = y.sum() / width;
    x_hat = y.array() - mean;
    const T inverse_std = T(1) / std::sqrt(x_hat.squaredNorm() / width + T(kLayerNormEpsilon));
    tape->inverse_std(row + i) = inverse_std;
    x_hat *= inverse_std;
    y = x_hat.cwiseProduct(mlp.norm_scale.transpose()) + mlp.norm_shift.transpose();
  }
}

template <class T>
void MlpTileBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, Eigen::Index row, Eigen::Index n,
                     std::type_identity_t<ConstRowsRef<T>> dy, MlpParameters<T>* grad,
                     std::type_identity_t<RowsRef<T>> d_first, const bf16::MlpPack* pack) {
  MatrixRows<T> d = dy;
  if (mlp.norm_scale.size() > 0) {
    const auto x_hat = tape.normalized.middleRows(row, n);
    grad->norm_scale += (dy.array() * x_hat.array()).colwise().sum().matrix().transpose();
    grad->norm_shift += dy.colwise().sum().transpose();
    // d/dh of LayerNorm: inv_std * (g - mean(g) - x_hat * mean(g * x_hat)), g = dy * gamma.
    const T width = static_cast<T>(d.cols());
    for (Eigen::Index i = 0; i < n; ++i) {
      auto g = d.row(i);
      g = g.cwiseProduct(mlp.norm_scale.transpose());
      const T mean_g = g.sum() / width;
      const T mean_gx = g.dot(x_hat.row(i)) / width;
      g = ((g.array() - mean_g) - x_hat.row(i).array() * mean_gx) * tape.inverse_std(row + i);
    }
  }
  for (size_t layer = mlp.weight.size(); layer-- > 1;) {
    const auto in = tape.hidden[layer - 1].middleRows(row, n);
    AddWeightGradient<T>(d, in, pack != nullptr, grad->weight[layer]);
    grad->bias[layer] += d.colwise().sum().transpose();
    MatrixRows<T> d_in(n, mlp.weight[layer].cols());
    MultiplyInto<T>(d, mlp.weight[layer], pack ? &pack->backward[layer][0] : nullptr, d_in, false);
    d = (in.array() > T(0)).select(d_in, T(0));  // ReLU
  }
  grad->bias[0] += d.colwise().sum().transpose();
  d_first = d;
}

template <class T>
MatrixRows<T> MlpForward(const MlpParameters<T>& mlp, const MatrixRows<T>& x, MlpTape<T>* tape,
                         const bf16::MlpPack* pack) {
  GRAIN_CHECK(x.cols() == mlp.weight[0].cols());
  tape->input = x;
  tape->Resize(mlp, x.rows());
  MatrixRows<T> out(x.rows(), mlp.OutputWidth());
  ForEachTile(x.rows(), [&](Eigen::Index row, Eigen::Index n, int) {
    MultiplyInto<T>(x.middleRows(row, n), mlp.weight[0].transpose(), pack ? &pack->forward[0][0] : nullptr,
                    tape->hidden[0].middleRows(row, n), false);
    MlpTileForward(mlp, row, n, tape, out.middleRows(row, n), pack);
  });
  return out;
}

template <class T>
MatrixRows<T> MlpBackward(const MlpParameters<T>& mlp, const MlpTape<T>& tape, const MatrixRows<T>& dy,
                          MlpParameters<T>* grad, const bf16::MlpPack* pack) {
  MatrixRows<T> dx(dy.rows(), mlp.weight[0].cols());
  std::vector<MlpParameters<T>> partials = PartialGradients(mlp);
  ForEachTile(dy.rows(), [&](Eigen::Index row, Eigen::Index n, int thread) {
    MatrixRows<T> d_first(n, mlp.weight[0].rows());
    MlpTileBackward(mlp, tape, row, n, dy.middleRows(row, n), &partials[thread], d_first, pack);
    AddWeightGradient<T>(d_first, tape.input.middleRows(row, n), pack != nullptr, partials[thread].weight[0]);
    MultiplyInto<T>(d_first, mlp.weight[0], pack ? &pack->backward[0][0] : nullptr, dx.middleRows(row, n), false);
  });
  SumPartials(partials, grad);
  return dx;
}

template struct MlpParameters<float>;
template struct MlpParameters<double>;
template struct MlpTape<float>;
template struct MlpTape<double>;
template MlpParameters<double> MlpParameters<float>::Cast<double>() const;
template MlpParameters<float> MlpParameters<double>::Cast<float>() const;
template MatrixRows<float> MlpForward(const MlpParameters<float>&, const MatrixRows<float>&, MlpTape<float>*,
                                      const bf16::MlpPack*);
template MatrixRows<double> MlpForward(const MlpParameters<double>&, const MatrixRows<double>&, MlpTape<double>*,
                                       const bf16::MlpPack*);
template MatrixRows<float> MlpBackward(const MlpParameters<float>&, const MlpTape<float>&, const MatrixRows<float>&,
                                       MlpParameters<float>*, const bf16::MlpPack*);
template MatrixRows<double> MlpBackward(const MlpParameters<double>&, const MlpTape<double>&, const MatrixRows<double>&,
                                        MlpParameters<double>*, const bf16::MlpPack*);
template void MlpTileForward(const MlpParameters<float>&, Eigen::Index, Eigen::Index, MlpTape<float>*, RowsRef<float>,
                             const bf16::MlpPack*);
template void MlpTileForward(const MlpParameters<double>&, Eigen::Index, Eigen::Index, MlpTape<double>*,
                             RowsRef<double>, const bf16::MlpPack*);
template void MlpTileBackward(const MlpParameters<float>&, const MlpTape<float>&, Eigen::Index, Eigen::Index,
                              ConstRowsRef<float>, MlpParameters<float>*, RowsRef<float>, const bf16::MlpPack*);
template void MlpTileBackward(const MlpParameters<double>&, const MlpTape<double>&, Eigen::Index, Eigen::Index,
                              ConstRowsRef<double>, MlpParameters<double>*, RowsRef<double>, const bf16::MlpPack*);

}  // namespace grain
