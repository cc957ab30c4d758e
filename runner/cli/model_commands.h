#pragma once
// One learned-model stage by hand, for debugging (issue 4): `grain train`, `grain rollout`
// and `grain evaluate` on a dataset folder and a checkpoint, outside the store.
#include <string>
#include <vector>

namespace grain {

struct ModelCommandRequest {
  std::string dataset;            // a dataset folder (train.h5, valid.h5, test.h5, metadata.json)
  std::string checkpoint;         // rollout, evaluate: a model.safetensors
  std::string config;             // a model point YAML (model:, train:); rollout/evaluate: checked
                                  // against the checkpoint when given
  std::vector<std::string> sets;  // --set overrides of `config`
  std::string study;              // a study YAML: its scene (cup), and with `point` its sweep
  std::string point;              // the name of a sweep point of `study` ("base", "K=4")
  std::string split = "test";     // rollout: which split
  int index = 0;                  // rollout: which trajectory of it
  std::string out;                // train, evaluate: a folder; rollout: an .h5 file
  int log_every = 100;            // train: a progress line on stderr every this many steps
  std::string resume;             // train: a folder a killed train left (its resume/state.safetensors), or
                                  // the state file: training goes on from it
};

// Each returns the exit code (0, or 1 when the model's training or rollout failed
// numerically) and throws UserError for bad input.
int RunTrainCommand(const ModelCommandRequest& request);
int RunRolloutCommand(const ModelCommandRequest& request);
int RunEvaluateCommand(const ModelCommandRequest& request);

}  // namespace grain
