#pragma once
// The fixed sections of a study file: scene, simulator and dataset, read strictly by
// runner/config.h. The file's sweep and planning sections are read beside them
// (runner/study_file.h).
#include <cstdint>
#include <string>

#include "common/fields.h"
#include "models/mpm/mpm_config.h"
#include "scene/scene_config.h"

namespace grain {

// Which trajectories are simulated for the dataset (paper Sec. IV-B, Appendix).
struct DatasetConfig {
  int per_family = 5;  // training trajectories of each of the four pouring families
  int noise_only = 1;  // training trajectories with only small noise on the pose
  int no_cup = 1;      // training trajectories of sand falling with no cup
  int valid = 4;       // validation trajectories, the four families in turn
  int test = 4;        // test trajectories, likewise
  int targets = 4;     // planning test cases: trajectories kept out of training
  uint64_t seed = 1;   // every trajectory's seed derives from this one

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("per_family", self.per_family, "training trajectories per pouring family", Bounds::AtLeast(0));
    v.Field("noise_only", self.noise_only, "training trajectories with small noise only", Bounds::AtLeast(0));
    v.Field("no_cup", self.no_cup, "training trajectories with no cup", Bounds::AtLeast(0));
    v.Field("valid", self.valid, "validation trajectories", Bounds::AtLeast(0));
    v.Field("test", self.test, "test trajectories", Bounds::AtLeast(0));
    v.Field("targets", self.targets, "planning test cases", Bounds::AtLeast(0));
    v.Field("seed", self.seed, "seed of the trajectories", Bounds::AtLeast(0));
  }
};

struct StudyConfig {
  std::string name = "study";  // the study's folder under <out>/studies/
  SceneConfig scene;
  MpmConfig simulator;
  DatasetConfig dataset;

  bool IsValid(std::string* why) const;
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("name", self.name, "name of the study's folder under <out>/studies");
    v.Section("scene", self.scene, "the pouring world");
    v.Section("simulator", self.simulator, "the MLS-MPM ground truth");
    v.Section("dataset", self.dataset, "the trajectories of each split");
  }
};

}  // namespace grain
