#include "models/gns/optimizer.h"

#include <cmath>

#include "common/error.h"

namespace grain {
namespace {

// Applies `update(parameter, gradient, first, second)` to every pair of matching blocks.
template <class Update>
void ForEachBlock(MlpParameters<float>* network, const MlpParameters<float>& gradient, MlpParameters<float>* first,
                  MlpParameters<float>* second, const Update& update) {
  for (size_t layer = 0; layer < network->weight.size(); ++layer) {
    update(network->weight[layer].data(), gradient.weight[layer].data(), first->weight[layer].data(),
           second->weight[layer].data(), network->weight[layer].size());
    update(network->bias[layer].data(), gradient.bias[layer].data(), first->bias[layer].data(),
           second->bias[layer].data(), network->bias[layer].size());
  }
  update(network->norm_scale.data(), gradient.norm_scale.data(), first->norm_scale.data(), second->norm_scale.data(),
         network->norm_scale.size());
  update(network->norm_shift.data(), gradient.norm_shift.data(), first->norm_shift.data(), second->norm_shift.data(),
         network->norm_shift.size());
}

}  // namespace

// The mean of `term(error)` over the entries of the masked rows, with the gradient
// `slope(error) / count` of each entry, both times the row's weight when given; shared by
// the L1 and L2 losses.
template <class T, class Term, class Slope>
T MaskedMeanLoss(const MatrixRows<T>& prediction, const MatrixRows<T>& target, const std::vector<char>& mask,
                 MatrixRows<T>* gradient, const std::vector<float>* weight, const Term& term, const Slope& slope) {
  GRAIN_CHECK(prediction.rows() == target.rows() && prediction.cols() == target.cols());
  GRAIN_CHECK(static_cast<Eigen::Index>(mask.size()) == prediction.rows());
  GRAIN_CHECK(weight == nullptr || static_cast<Eigen::Index>(weight->size()) == prediction.rows());
  *gradient = MatrixRows<T>::Zero(prediction.rows(), prediction.cols());
  long long count = 0;
  for (char m : mask) count += m != 0;
  if (count == 0) return T(0);
  const T scale = T(1) / static_cast<T>(count * prediction.cols());
  T loss = 0;
  for (Eigen::Index i = 0; i < prediction.rows(); ++i) {
    if (!mask[i]) continue;
    const T w = weight ? static_cast<T>((*weight)[i]) : T(1);
    for (Eigen::Index d = 0; d < prediction.cols(); ++d) {
      const T error = prediction(i, d) - target(i, d);
      loss += w * term(error);
      (*gradient)(i, d) = w * slope(error) * scale;
    }
  }
  return loss * scale;
}

template <class T>
T L1Loss(const MatrixRows<T>& prediction, const MatrixRows<T>& target, const std::vector<char>& mask,
         MatrixRows<T>* gradient, const std::vector<float>* weight) {
  return MaskedMeanLoss(
      prediction, target, mask, gradient, weight, [](T e) { return std::abs(e); },
      [](T e) { return e > 0   ? T(1)
                       : e < 0 ? T(-1)
                               : T(0); });
}

template <class T>
T L2Loss(const MatrixRows<T>& prediction, const MatrixRows<T>& target, const std::vector<char>& mask,
         MatrixRows<T>* gradient, const std::vector<float>* weight) {
  return MaskedMeanLoss(
      prediction, target, mask, gradient, weight, [](T e) { return e * e; }, [](T e) { return 2 * e; });
}

double ClipGradientNorm(NetworkParameters<float>* gradient, double max_norm) {
  const double norm = std::sqrt(gradient->SquaredNorm());
  if (max_norm > 0 && norm > max_norm) gradient->Scale(static_cast<float>(max_norm / norm));
  return norm;
}

double LearningRate(double rate, int constant_epochs, double decay, int epoch) {
  return epoch < constant_epochs ? rate : rate * std::pow(decay, epoch - constant_epochs + 1);
}

Adam::Adam(const NetworkParameters<float>& like, double beta1, double beta2, double epsilon)
    : first_(like.ZerosLike()), second_(like.ZerosLike()), beta1_(beta1), beta2_(beta2), epsilon_(epsilon) {}

void Adam::Step(const NetworkParameters<float>& gradient, double rate, NetworkParameters<float>* network) {
  ++steps_;
  const double correction1 = 1 - std::pow(beta1_, static_cast<double>(steps_));
  const double correction2 = 1 - std::pow(beta2_, static_cast<double>(steps_));
  const auto update = [&](float* value, const float* g, float* m, float* v, Eigen::Index size) {
    for (Eigen::Index i = 0; i < size; ++i) {
      m[i] = static_cast<float>(beta1_ * m[i] + (1 - beta1_) * g[i]);
      v[i] = static_cast<float>(beta2_ * v[i] + (1 - beta2_) * g[i] * g[i]);
      const double m_hat = m[i] / correction1, v_hat = v[i] / correction2;
      value[i] -= static_cast<float>(rate * m_hat / (std::sqrt(v_hat) + epsilon_));
    }
  };
  ForEachBlock(&network->node_encoder, gradient.node_encoder, &first_.node_encoder, &second_.node_encoder, update);
  ForEachBlock(&network->edge_encoder, gradient.edge_encoder, &first_.edge_encoder, &second_.edge_encoder, update);
  ForEachBlock(&network->decoder, gradient.decoder, &first_.decoder, &second_.decoder, update);
  for (size_t k = 0; k < network->edge_update.size(); ++k) {
    ForEachBlock(&network->edge_update[k], gradient.edge_update[k], &first_.edge_update[k], &second_.edge_update[k],
                 update);
    ForEachBlock(&network->node_update[k], gradient.node_update[k], &first_.node_update[k], &second_.node_update[k],
                 update);
  }
}

WeightAverage::WeightAverage(const NetworkParameters<float>& like, double decay)
    : sum_(like.ZerosLike()), decay_(decay) {
  GRAIN_CHECK(decay >= 0 && decay < 1);
}

void WeightAverage::Update(const NetworkParameters<float>& network) {
  ++updates_;
  const float keep = static_cast<float>(decay_), take = static_cast<float>(1 - decay_);
  // ForEachBlock's moment slots are unused here: the sum is both the value and its slots.
  const auto update = [&](float* sum, const float* w, float*, float*, Eigen::Index size) {
    for (Eigen::Index i = 0; i < size; ++i) sum[i] = keep * sum[i] + take * w[i];
  };
  ForEachBlock(&sum_.node_encoder, network.node_encoder, &sum_.node_encoder, &sum_.node_encoder, update);
  ForEachBlock(&sum_.edge_encoder, network.edge_encoder, &sum_.edge_encoder, &sum_.edge_encoder, update);
  ForEachBlock(&sum_.decoder, network.decoder, &sum_.decoder, &sum_.decoder, update);
  for (size_t k = 0; k < sum_.edge_update.size(); ++k) {
    ForEachBlock(&sum_.edge_update[k], network.edge_update[k], &sum_.edge_update[k], &sum_.edge_update[k], update);
    ForEachBlock(&sum_.node_update[k], network.node_update[k], &sum_.node_update[k], &sum_.node_update[k], update);
  }
}

NetworkParameters<float> WeightAverage::Averaged() const {
  GRAIN_CHECK(updates_ > 0);
  NetworkParameters<float> average = sum_;
  average.Scale(static_cast<float>(1 / (1 - std::pow(decay_, static_cast<double>(updates_)))));
  return average;
}

template float L1Loss(const MatrixRows<float>&, const MatrixRows<float>&, const std::vector<char>&, MatrixRows<float>*,
                      const std::vector<float>*);
template double L1Loss(const MatrixRows<double>&, const MatrixRows<double>&, const std::vector<char>&,
                       MatrixRows<double>*, const std::vector<float>*);
template float L2Loss(const MatrixRows<float>&, const MatrixRows<float>&, const std::vector<char>&, MatrixRows<float>*,
                      const std::vector<float>*);
template double L2Loss(const MatrixRows<double>&, const MatrixRows<double>&, const std::vector<char>&,
                       MatrixRows<double>*, const std::vector<float>*);

}  // namespace grain
