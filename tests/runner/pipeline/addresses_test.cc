// Issue 38: a job's address stands for its result, so an address moves only when its author
// means it to. The smoke study's addresses are held here, and every study committed under
// results/ must find each of its jobs in its committed store. A change of how an option is
// hashed (its declaration's Hash policy, common/fields.h) fails one of these.
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "formats/store.h"
#include "runner/pipeline/model_stages.h"
#include "runner/pipeline/stage_graph.h"
#include "runner/pipeline/study_file.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class AddressesTest : public testing::TempDirTest {};

// configs/smoke.yaml's jobs, stage by stage in graph order: the addresses of
// results/smoke/store (committed in 93657c7 and found by every commit since).
const std::map<std::string, std::vector<std::string>>& SmokeAddresses() {
  static const std::map<std::string, std::vector<std::string>> addresses = {
      {"simulate",
       {"21038f56b522b43c", "a8047cf2b594e692", "d6a8dc2b9eab5ae5", "971308a923a54e2b", "9bbe04a483ee2eba",
        "89fdc96b4f2900ec", "901362a15b58ae85", "575d75f05a04aa81", "5a7fc5031a47ea5c"}},
      {"dataset", {"e45ada18b16d9628"}},
      {"baseline", {"48a2e37671fd224c"}},
      {"train", {"2767e8280b257aa8", "21f648e7f757b34c", "73f844478cac96d7"}},
      {"evaluate", {"399bd243f5c8c82a", "e10c162586f35d07", "7d1aa3e05a0a6e91"}},
      {"plan", {"7dff1a8c16620a1b"}},
      {"execute", {"03ce927210789807"}},
      {"render", {"a4c9c2b3fe40e036", "7bd81b874adaf052", "39bc786731b0cee4", "cf6218130e5359e1"}},
  };
  return addresses;
}

TEST_F(AddressesTest, TheSmokeStudysJobsHaveTheAddressesHeldHere) {
  const StudyFile file = LoadStudy(std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml", {});
  const StageGraph graph = BuildStageGraph(file, Store(Path("store")), 100);
  std::map<std::string, std::vector<std::string>> built;
  for (Stage stage : graph.stages) {
    for (const StageJob& job : graph.Of(stage)) built[ToString(stage)].push_back(job.hash);
  }
  EXPECT_EQ(built, SmokeAddresses());
}

// The policies as declared (models/gns/model_config.h): what cannot change a model never
// moves its address; an option enters it where it acts, and only where its own field's
// policy says (a rule is no longer a key name matched at any depth: model.rest_speed and
// train.rest_speed each enter by their own condition).
TEST(HashPolicyTest, AModelsAddressMovesWithWhatChangesItAndWithNothingElse) {
  const ModelPoint base;
  const auto moves = [&base](const std::function<void(ModelPoint*)>& change) {
    ModelPoint changed = base;
    change(&changed);
    return TrainedConfigText(changed) != TrainedConfigText(base);
  };
  EXPECT_FALSE(moves([](ModelPoint* p) { p->train.checkpoint_every = 50; }));
  EXPECT_FALSE(moves([](ModelPoint* p) { p->model.rollout_precision = RolloutPrecision::kBf16; }));
  EXPECT_FALSE(moves([](ModelPoint* p) { p->model.cup_contact = CupContact::kProject; }));
  EXPECT_FALSE(moves([](ModelPoint* p) { p->model.cup_range = 0.03; }));   // read by nothing while off
  EXPECT_FALSE(moves([](ModelPoint* p) { p->train.rest_speed = 3e-4; }));  // no rest or onset weight
  EXPECT_TRUE(moves([](ModelPoint* p) { p->model.K = 4; }));
  EXPECT_TRUE(moves([](ModelPoint* p) { p->model.precision = Precision::kBf16; }));
  EXPECT_TRUE(moves([](ModelPoint* p) {
    p->model.cup_features = CupFeatures::kDistance;
    p->model.cup_range = 0.03;
  }));
  // Two trainings with other rest speeds for their rest weight, the model's rest statistics
  // off: one address each (the hand-kept list had dropped train.rest_speed with
  // model.rest_speed's rule, as both were named "rest_speed").
  ModelPoint weighted = base;
  weighted.train.rest_weight = 4;
  ModelPoint slower = weighted;
  slower.train.rest_speed = 3e-4;
  EXPECT_NE(TrainedConfigText(weighted), TrainedConfigText(slower));
  ModelPoint resting = base;
  resting.model.rest_statistics = true;
  ModelPoint resting_slower = resting;
  resting_slower.model.rest_speed = 3e-4;
  EXPECT_NE(TrainedConfigText(resting), TrainedConfigText(resting_slower));
}

// Every study committed under results/ (OUT/studies/NAME/study.yaml beside OUT/store): its
// graph, built from the committed study file alone, finds every job in the committed store.
TEST_F(AddressesTest, EveryCommittedStudyFindsEachOfItsJobsInItsCommittedStore) {
  int studies = 0;
  for (const auto& entry : fs::recursive_directory_iterator(std::string(GRAIN_SOURCE_DIR) + "/results")) {
    if (entry.path().filename() != "study.yaml" || entry.path().parent_path().parent_path().filename() != "studies") {
      continue;
    }
    const fs::path out = entry.path().parent_path().parent_path().parent_path();
    if (!fs::is_directory(out / "store")) continue;
    ++studies;
    const Store store((out / "store").string());
    const StageGraph graph = BuildStageGraph(LoadStudy(entry.path().string(), {}), store, 100);
    int jobs = 0, missing = 0;
    std::string first_missing;
    for (Stage stage : graph.stages) {
      for (const StageJob& job : graph.Of(stage)) {
        ++jobs;
        if (JobComplete(store, job)) continue;
        if (missing++ == 0) first_missing = ToString(stage) + " " + job.label + " " + job.hash;
      }
    }
    EXPECT_EQ(missing, 0) << entry.path() << ": " << missing << " of " << jobs << " jobs not found, e.g. "
                          << first_missing;
  }
  EXPECT_GE(studies, 20) << "the committed studies were not found under results/";
}

}  // namespace
}  // namespace grain
