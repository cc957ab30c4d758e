#include "models/gns/trainer.h"

#include <cmath>
#include <random>

#include "common/error.h"
#include "models/gns/optimizer.h"
#include "models/gns/sample.h"

namespace grain {
namespace {

// Loss and, when `grad` is given, its gradient (added) for one sample.
double SampleLoss(const LearnedSimulator& model, const Trajectory& trajectory, int t, double noise_std, bool rigid_loss,
                  std::mt19937_64* generator, NetworkParameters<float>* grad) {
  const int C = model.features.C;
  const TrainingSample sample = MakeTrainingSample(trajectory.position, trajectory.particle_type, t, C, noise_std, generator);
  const Graph graph = BuildRadiusGraph(sample.history.back(), model.graph);
  const Features features = BuildFeatures(sample.history, sample.next, trajectory.particle_type, graph, model.features);
  NetworkTape<float> tape;
  const MatrixRows<float> prediction = NetworkForward(model.network, graph, features.node, features.edge, &tape);
  MatrixRows<float> target(sample.acceleration.rows(), 3);
  for (Eigen::Index i = 0; i < target.rows(); ++i) {
    for (int d = 0; d < 3; ++d) {
      target(i, d) = static_cast<float>((sample.acceleration(i, d) - model.acc_mean(d)) / model.acc_std(d));
    }
  }
  std::vector<char> mask(trajectory.particle_type.size());
  for (size_t i = 0; i < mask.size(); ++i) mask[i] = rigid_loss || trajectory.particle_type[i] == 0;
  MatrixRows<float> d_prediction;
  const float loss = L1Loss(prediction, target, mask, &d_prediction);
  if (grad) NetworkBackward(model.network, graph, tape, d_prediction, grad);
  return loss;
}

std::pair<size_t, int> RandomFrame(const std::vector<Trajectory>& trajectories, int C, std::mt19937_64* generator) {
  const size_t k = std::uniform_int_distribution<size_t>(0, trajectories.size() - 1)(*generator);
  const int frames = static_cast<int>(trajectories[k].position.size());
  GRAIN_CHECK(frames > C + 1);
  return {k, std::uniform_int_distribution<int>(C, frames - 2)(*generator)};
}

}  // namespace

double OneStepLoss(const LearnedSimulator& model, const std::vector<Trajectory>& trajectories, int samples,
                   bool rigid_loss, uint64_t seed) {
  std::mt19937_64 generator(seed);
  double total = 0;
  for (int s = 0; s < samples; ++s) {
    const auto [k, t] = RandomFrame(trajectories, model.features.C, &generator);
    total += SampleLoss(model, trajectories[k], t, 0.0, rigid_loss, &generator, nullptr);
  }
  return total / samples;
}

TrainResult Train(LearnedSimulator* model, const std::vector<Trajectory>& trajectories, const TrainOptions& options) {
  GRAIN_CHECK(!trajectories.empty() && options.batch >= 1 && options.steps_per_epoch >= 1);
  std::mt19937_64 generator(options.seed);
  Adam adam(model->network);
  TrainResult result;
  double epoch_total = 0;
  for (int step = 0; step < options.steps; ++step) {
    NetworkParameters<float> grad = model->network.ZerosLike();
    double loss = 0;
    for (int b = 0; b < options.batch; ++b) {
      const auto [k, t] = RandomFrame(trajectories, model->features.C, &generator);
      loss += SampleLoss(*model, trajectories[k], t, options.noise_std, options.rigid_loss, &generator, &grad);
    }
    loss /= options.batch;
    if (!std::isfinite(loss)) {
      result.status = "failed";
      result.reason = "the training loss became " + std::to_string(loss) + " at step " + std::to_string(step);
      return result;
    }
    // The mean over the minibatch.
    grad.Scale(1.0f / static_cast<float>(options.batch));  // the mean over the minibatch
    const int epoch = step / options.steps_per_epoch;
    adam.Step(grad, LearningRate(options.learning_rate, options.constant_epochs, options.decay, epoch), &model->network);
    epoch_total += loss;
    if ((step + 1) % options.steps_per_epoch == 0) {
      result.epoch_loss.push_back(epoch_total / options.steps_per_epoch);
      epoch_total = 0;
    }
  }
  return result;
}

}  // namespace grain
