#pragma once
// A training run's state on disk (models/gns/trainer.h, TrainState), so that a killed train
// job resumes where it was: safetensors with the weights ("network."), Adam's moments
// ("adam_first.", "adam_second."), the kept weights ("best.") and the weight average
// ("average.") as F32 tensors, and in the metadata
//   grain.format          "gns-train-state-2"
//   grain.digest          of everything else in the file (formats/safetensors.h), verified on load
//   grain.identity        what the state belongs to (the train job's config and data), checked on load
//   grain.state           the step, the generator, the sums and the curves as JSON, every
//                         double as the integer of its bits (exact; NaN and infinity too)
#include <string>

#include "models/gns/trainer.h"

namespace grain {

// Writes atomically (a killed write leaves the previous state).
void SaveTrainState(const std::string& path, const TrainState& state, const std::string& identity);

// `like`: a network of the model's shape. Throws UserError naming the file when it is not a
// training state, a damaged one (its digest), or one of another job (its identity differs
// from `identity`). Its fields are checked against the run by RequireResumable (trainer.h).
TrainState LoadTrainState(const std::string& path, const NetworkParameters<float>& like, const std::string& identity);

}  // namespace grain
