#include "runner/pipeline/stage_table.h"

#include <algorithm>
#include <set>

#include <gtest/gtest.h>

#include "runner/pipeline/stage_graph.h"
#include "tests/test_util.h"

namespace grain {
namespace {

class StageTableTest : public testing::TempDirTest {};

std::set<Stage> AsSet(const std::vector<Stage>& stages) { return {stages.begin(), stages.end()}; }

// The table lists every stage once, at its enum's place, each after the stages it reads.
TEST_F(StageTableTest, EveryStageComesOnceInEnumOrderAfterEveryStageItReads) {
  const std::vector<StageSpec>& table = StageTable();
  ASSERT_EQ(table.size(), kStageCount);
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_EQ(static_cast<size_t>(table[i].stage), i);
    EXPECT_EQ(&SpecOf(table[i].stage), &table[i]);
    for (Stage input : table[i].inputs) EXPECT_LT(static_cast<size_t>(input), i) << ToString(table[i].stage);
  }
  EXPECT_EQ(StageList(), "simulate, dataset, baseline, train, evaluate, plan, execute, render");
}

// Building the committed studies' graphs, each builder reads exactly the stages the table
// says it reads (no more: a read of another is a GRAIN_CHECK; no fewer: checked here), and
// the graph has every stage of a study with a sweep and planning, in the table's order.
TEST_F(StageTableTest, EachBuilderReadsExactlyTheStagesTheTableNames) {
  const Store store(Path("store"));
  for (const char* config : {"smoke.yaml", "small.yaml", "repro.yaml"}) {
    const StudyFile file = LoadStudy(std::string(GRAIN_SOURCE_DIR) + "/configs/" + config, {});
    ASSERT_TRUE(file.has_sweep && file.has_planning) << config;
    std::vector<std::vector<Stage>> read;
    const StageGraph graph = BuildStageGraph(file, store, 100, &read);
    ASSERT_EQ(graph.stages.size(), kStageCount) << config;
    for (size_t i = 0; i < kStageCount; ++i) {
      const Stage stage = graph.stages[i];
      EXPECT_EQ(static_cast<size_t>(stage), i) << config;
      EXPECT_EQ(AsSet(read[i]), AsSet(SpecOf(stage).inputs)) << config << ": " << ToString(stage);
      EXPECT_FALSE(graph.Of(stage).empty()) << config << ": " << ToString(stage);
      for (const StageJob& job : graph.Of(stage)) {
        EXPECT_EQ(job.stage, stage);
        EXPECT_EQ(graph.Job(stage, job.hash), &job);
      }
    }
  }
}

// A job's memory for a scheduler: a simulate job's is its sand's, the others' the dataset's
// splits; both more than the process alone, and the dataset readers' grows with the dataset.
TEST_F(StageTableTest, AJobsMemoryFollowsItsStageAndGrowsWithTheDatasetForItsReaders) {
  StudyFile file = LoadStudy(std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml", {});
  StudyFile bigger = LoadStudy(std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml", {"dataset.per_family=8"});
  for (const StageSpec& spec : StageTable()) {
    EXPECT_GT(JobMemoryBytes(file.study, spec.stage), 256.0 * (1 << 20)) << ToString(spec.stage);
    if (spec.stage == Stage::kSimulate) {
      EXPECT_EQ(JobMemoryBytes(bigger.study, spec.stage), JobMemoryBytes(file.study, spec.stage));
    } else {
      EXPECT_GT(JobMemoryBytes(bigger.study, spec.stage), JobMemoryBytes(file.study, spec.stage))
          << ToString(spec.stage);
    }
  }
}

}  // namespace
}  // namespace grain
