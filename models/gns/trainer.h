#pragma once
// One-step supervised training of the GNS (paper Sec. IV-B; REFERENCE.md): random
// (trajectory, frame) samples with random-walk noise, the L1 loss on normalised
// accelerations (sand only for L_g, all particles for L_g+r), Adam with a constant then
// exponentially decaying learning rate, minibatches of graphs.
#include <cstdint>
#include <string>
#include <vector>

#include "formats/dataset.h"
#include "models/gns/rollout.h"

namespace grain {

struct TrainOptions {
  int steps = 1000;             // optimiser steps
  int steps_per_epoch = 100;    // steps between learning-rate updates and loss records
  int batch = 2;                // graphs per minibatch
  double learning_rate = 1e-4;
  int constant_epochs = 500;    // epochs at the initial rate, then x decay per epoch
  double decay = 0.997;
  double noise_std = 3e-4;      // random-walk noise, std of the last velocity (frames)
  bool rigid_loss = false;      // false: L_g (sand only); true: L_g+r
  uint64_t seed = 1;
};

struct TrainResult {
  std::string status = "ok";        // "failed" when the loss became NaN
  std::string reason;
  std::vector<double> epoch_loss;   // mean training loss of each epoch
};

// The mean one-step loss over `samples` random samples (no noise), for validation.
double OneStepLoss(const LearnedSimulator& model, const std::vector<Trajectory>& trajectories, int samples,
                   bool rigid_loss, uint64_t seed);

// Trains `model` in place. Requires: trajectories longer than C + 2 frames.
TrainResult Train(LearnedSimulator* model, const std::vector<Trajectory>& trajectories, const TrainOptions& options);

}  // namespace grain
