#pragma once
// Training pieces of the GNS (docs/reference.md, "Training"; paper Sec. IV-B): the L1 loss on
// normalised accelerations and Adam with the paper's learning-rate schedule.
#include <utility>
#include <vector>

#include "models/gns/mlp.h"
#include "models/gns/network.h"

namespace grain {

// Mean absolute error over the entries (particle x component) of the rows where `mask` is
// 1: L_g masks the rigid particles, L_g+r keeps all (torch.nn.L1Loss on the selection).
// Writes dL/dprediction into *gradient (zero on masked-out rows and where the error is 0).
// Returns 0 (and a zero gradient) when no row is selected.
// With `weight` (one per row), each row's entries count weight[i] times (train.cup_weight):
// the loss is sum_i weight_i sum_d |e_id| / (count x columns), the count of masked rows unweighted.
template <class T>
T L1Loss(const MatrixRows<T>& prediction, const MatrixRows<T>& target, const std::vector<char>& mask,
         MatrixRows<T>* gradient, const std::vector<float>* weight = nullptr);

// Mean squared error over the same entries (torch.nn.MSELoss on the selection; DeepMind's
// GNS trains on it), with its gradient into *gradient like L1Loss. An option beside the
// paper's L1: it weighs the large, coherent accelerations (a cup pushing the sand, free
// fall) above the small frame-to-frame jitter of sand at rest.
template <class T>
T L2Loss(const MatrixRows<T>& prediction, const MatrixRows<T>& target, const std::vector<char>& mask,
         MatrixRows<T>* gradient, const std::vector<float>* weight = nullptr);

// train.max_grad_norm: scales *gradient so that its L2 norm over every parameter is at most
// `max_norm` (> 0; 0: left as it is), the direction kept. Returns the norm before.
double ClipGradientNorm(NetworkParameters<float>* gradient, double max_norm);

// The learning rate of an epoch: `rate` for the first `constant_epochs`, then times `decay`
// per epoch (paper: 1e-4 for 500 epochs, then x 0.997).
double LearningRate(double rate, int constant_epochs, double decay, int epoch);

// Adam (Kingma & Ba 2015) with bias correction, on every parameter block of a network.
class Adam {
 public:
  explicit Adam(const NetworkParameters<float>& like, double beta1 = 0.9, double beta2 = 0.999, double epsilon = 1e-8);
  // One step with learning rate `rate` along `gradient`.
  void Step(const NetworkParameters<float>& gradient, double rate, NetworkParameters<float>* network);
  long long steps() const { return steps_; }
  // The moments and the step count, to save and restore a training run (models/gns/trainer.h).
  const NetworkParameters<float>& first() const { return first_; }
  const NetworkParameters<float>& second() const { return second_; }
  void Restore(NetworkParameters<float> first, NetworkParameters<float> second, long long steps) {
    first_ = std::move(first);
    second_ = std::move(second);
    steps_ = steps;
  }

 private:
  NetworkParameters<float> first_, second_;
  double beta1_, beta2_, epsilon_;
  long long steps_ = 0;
};

// An exponential moving average of the weights along training (Polyak averaging), with
// Adam's bias correction: after t updates Averaged() is
// sum_s (1 - d) d^(t - s) w_s / (1 - d^t). Averaging the weights of many steps removes
// much of the noise of steps whose gradients are dominated by the targets' jitter.
class WeightAverage {
 public:
  WeightAverage(const NetworkParameters<float>& like, double decay);
  void Update(const NetworkParameters<float>& network);
  NetworkParameters<float> Averaged() const;
  long long updates() const { return updates_; }
  // The running sum, to save and restore a training run.
  const NetworkParameters<float>& sum() const { return sum_; }
  void Restore(NetworkParameters<float> sum, long long updates) {
    sum_ = std::move(sum);
    updates_ = updates;
  }

 private:
  NetworkParameters<float> sum_;
  double decay_;
  long long updates_ = 0;
};

}  // namespace grain
