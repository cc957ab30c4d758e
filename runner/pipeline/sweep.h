#pragma once
// The ablation sweep of a study (issue 4; paper Sec. IV-D, Fig. 5):
//
//   sweep:
//     mode: one_at_a_time        # or grid
//     base:                      # a model and its training, as ModelPoint
//       model: {K: 10, C: 5}
//       train: {loss: granular}
//     axes:                      # key path under base -> values
//       model.K: [1, 2, 4]
//       train: {loss: [granular, granular_rigid]}   # nested keys are paths too
//
//     replicates: 3             # each point trained with train.seed, seed + 1, seed + 2
//
// one_at_a_time: the base, then each axis's values with the other keys at the base;
// grid: every combination. A point equal to the base (or to an earlier point) is not
// repeated. Any key of base can be an axis; an unknown one is a UserError with the valid keys.
// With replicates N > 1 (issue 22), every point is followed by N - 1 copies trained with
// train.seed + r, named "<point>,seed=<seed + r>": the first replicate is the point itself (its
// hash unchanged), and a replicate is exactly the point with that seed.
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "common/fields.h"
#include "models/gns/model_config.h"
#include "runner/pipeline/config.h"

namespace grain {

struct ModelPoint {
  ModelConfig model;
  TrainConfig train;

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("model", self.model, "the GNS");
    v.Section("train", self.train, "its training");
  }
};

struct SweepPoint {
  std::string name;  // "base", "K=4", "K=4,loss=granular_rigid", "base,seed=2"
  ModelPoint config;
  std::vector<std::string> axes;  // the axes this point varies (empty for the base)
  std::string replicate_of;       // the point's name without the replicate's seed
  int replicate = 0;              // r: trained with the point's train.seed + r
};

// one_at_a_time: the base, then each axis value alone over it; grid: every combination.
enum class SweepMode { kOneAtATime, kGrid };
template <>
struct EnumNames<SweepMode> {
  static constexpr std::pair<SweepMode, const char*> kNames[] = {{SweepMode::kOneAtATime, "one_at_a_time"},
                                                                 {SweepMode::kGrid, "grid"}};
};

struct Sweep {
  SweepMode mode = SweepMode::kOneAtATime;
  std::vector<std::string> axis_keys;
  int replicates = 1;              // training seeds per point
  std::vector<SweepPoint> points;  // the base first, each point followed by its replicates
};

// The most points a grid sweep may have (each is a model to train, evaluate and render).
inline constexpr double kMaxSweepPoints = 100000;

// Expands the `sweep` node of a study (absent or null: one point, the defaults), in time
// linear in the points.
// Throws UserError naming the file, key and what is valid.
Sweep ExpandSweep(const YAML::Node& sweep, const ConfigOrigin& origin);

}  // namespace grain
