#include "formats/summaries.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class SummariesTest : public testing::TempDirTest {
 protected:
  // Writes `summary` as the executor does, into a fresh folder, and returns the folder.
  std::string Store(const StageSummary& summary) {
    const fs::path folder = Path(std::to_string(stored_++));
    fs::create_directories(folder);
    std::ofstream(folder / "summary.json") << SummaryJson(summary) << "\n";
    return folder.string();
  }
  // Read back and written again: the same text.
  void ExpectRoundTrip(const StageSummary& summary) {
    const std::string folder = Store(summary);
    const std::optional<StageSummary> read = ReadStageSummary(folder);
    ASSERT_TRUE(read.has_value());
    EXPECT_EQ(read->index(), summary.index());
    EXPECT_EQ(SummaryJson(*read), SummaryJson(summary));
  }
  template <class F>
  static std::string ErrorOf(F read) {
    try {
      read();
    } catch (const UserError& e) {
      return e.what();
    }
    return "";
  }
  int stored_ = 0;
};

TrajectoryRecord Scored(int index) {
  TrajectoryRecord t;
  t.index = index;
  t.steps = 3;
  t.mean_sinkhorn = 0.0053;
  t.final_sinkhorn = 0.01;
  t.final_w2 = 0.25;
  t.mse_at = std::vector<std::pair<int, double>>{{1, 1e-6}, {5, 2.5e-5}};
  t.leaked = 7;
  t.truth_leaked = 0;
  t.sinkhorn = {0.001, kNull, 0.01};
  t.mse = {1e-6, 2e-6, 3e-6};
  return t;
}

TEST_F(SummariesTest, AScoredSplitsMeansAreOverItsFinishedRolloutsAndNullWhenNoneFinished) {
  TrajectoryRecord a = Scored(0), b = Scored(1), failed;
  b.mean_sinkhorn = 0.0153;
  b.final_w2 = 0.75;
  failed.index = 2;
  failed.status = JobStatus::kFailed;
  failed.reason = "the rollout became non-finite";
  const SplitScores s = ScoreSplit({a, b, failed});
  EXPECT_EQ(s.trajectories, 3);
  EXPECT_EQ(s.ok, 2);
  EXPECT_DOUBLE_EQ(*s.mean_sinkhorn, 0.0103);
  EXPECT_DOUBLE_EQ(*s.final_w2, 0.5);
  EXPECT_FALSE(s.has_containment);  // no rollout had a cup's cavity
  const SplitScores none = ScoreSplit({failed});
  EXPECT_EQ(none.ok, 0);
  EXPECT_FALSE(none.mean_sinkhorn.has_value());
  // Containment: the most sand any finished rollout leaked, and the means of the shares.
  TrajectoryRecord::Containment c;
  c.mean_cavity_outside = 0.5;
  c.resting_samples = 10;
  c.resting_bias_z_g = -0.1;
  c.cavity_outside = {0.25, 0.75};
  a.containment = c;
  c.mean_cavity_outside = kNull;  // no cavity sand in any frame: not averaged
  b.containment = c;
  b.leaked = 9;
  const SplitScores contained = ScoreSplit({a, b});
  EXPECT_TRUE(contained.has_containment);
  EXPECT_EQ(contained.most_leaked, 9);
  EXPECT_DOUBLE_EQ(*contained.mean_cavity_outside, 0.5);
  EXPECT_DOUBLE_EQ(*contained.resting_bias_z_g, -0.1);
  EXPECT_FALSE(contained.resting_stiffness.has_value());  // no sand touched the wall
}

TEST_F(SummariesTest, EveryStagesSummaryReadsBackToTheSameTextWithItsNullsAndAbsentKeys) {
  EvaluateSummary e;
  e.checkpoint = "/store/train/aa/model.safetensors";
  e.name = "base";
  e.precision = "fp32";
  e.cup_contact = "none";
  TrajectoryRecord contained = Scored(1);
  TrajectoryRecord::Containment c;
  c.cavity_outside = {0.1, kNull};
  c.contact_samples = 4;
  c.resting_stiffness = 12.5;
  contained.containment = c;
  contained.sand = 125;
  contained.gns_seconds_per_step = 0.002;
  contained.mpm_seconds_per_frame = 0.2;
  contained.speedup = 100;
  TrajectoryRecord unpaired = Scored(2);
  unpaired.mse_at.reset();
  // Non-finite values are written as null and read back as NaN wherever a number goes.
  TrajectoryRecord non_finite = contained;
  non_finite.index = 3;
  non_finite.mse_at = std::vector<std::pair<int, double>>{{1, kNull}};
  non_finite.containment->resting_stiffness = kNull;
  non_finite.containment->resting_drift = kNull;
  SplitScores test = ScoreSplit({Scored(0), contained, unpaired, non_finite});
  test.has_speedup = true;
  e.splits = {{"valid", ScoreSplit({})}, {"test", test}};
  e.provenance.commit = "abc";
  e.provenance.seed = 18446744073709551615ull;  // the largest seed
  e.provenance.dependencies = {{"eigen", "3.4.0"}};
  ExpectRoundTrip(e);
  e.in_study = true;
  e.axes = {"model.K"};
  e.train = "/store/train/aa";
  ExpectRoundTrip(e);
  EvaluateSummary untrained;
  untrained.header = {"evaluate", JobStatus::kFailed, "training failed: diverged"};
  untrained.evaluated = false;
  untrained.name = "K=1";
  ExpectRoundTrip(untrained);

  TrainSummary t;
  t.name = "base";
  t.epoch_loss = {0.5, kNull};
  t.validation = {{5, 0.4, 0.01, 0.02, 1e-5}, {10, kNull, kNull, kNull, kNull}};
  ExpectRoundTrip(t);
  t.precision = "bf16";
  t.bf16_kernel = "avx512_bf16";  // written only in bf16
  ExpectRoundTrip(t);

  BaselineSummary b;
  b.start_frame = 5;
  b.coarse_dx = 1.0 / 32;
  b.baselines = {{"at_rest", {{{"test", ScoreSplit({Scored(0)})}}, std::nullopt, kNull}},
                 {"mpm_coarse", {{{"test", ScoreSplit({})}}, 125, kNull}}};
  ExpectRoundTrip(b);

  PlanSummary p;
  p.target_case = "3";
  p.seed = 4;
  p.planner = "cmaes";
  p.sinkhorn_initial_state = 0.04;
  p.sinkhorn_optimal = 0.001;  // the initial trajectory's rollout failed: null
  p.z = {0.1, 0.2};
  p.dense = {{0.0, 0.1}, {0.5, 0.2}};
  p.history = {{0, 1.0, 2.0, std::nullopt, 0.3, 1.0, 8, 0.5}, {1, 0.5, 1.0, 0.5, kNull, kNull, 16, 1.0}};
  ExpectRoundTrip(p);
  p.target_case = "\"targets/a \\\"b\\\".npy\"";  // a target file, as JSON text
  p.precision = "bf16";
  p.bf16_kernel = "amx";
  p.cup_contact = "none";
  ExpectRoundTrip(p);
  p.planner = "lbfgs";  // a gradient planner's counts (issue 36)
  p.gradients = 10;
  p.rollout_equivalents = 40.5;
  p.history[1].gradients = 3;
  p.history[1].equivalents = 12.1;
  ExpectRoundTrip(p);
  PlanSummary unplanned;
  unplanned.header = {"plan", JobStatus::kFailed, "the dynamics' training failed: x"};
  unplanned.planned = false;
  ExpectRoundTrip(unplanned);

  ExecuteSummary x;
  x.plan = "/store/plan/dd";
  x.sinkhorn_executed_optimal = 0.002;
  ExpectRoundTrip(x);
  x.executed = false;
  x.header = {"execute", JobStatus::kFailed, "planning failed: no rollout succeeded"};
  ExpectRoundTrip(x);

  RenderSummary r;
  r.images = std::vector<std::pair<std::string, std::string>>{{"overlay_top", "t.png"}, {"overlay_front", "f.png"}};
  r.video_error = "no encoder";
  r.frame = 299;
  r.seconds = 1.5;
  r.provenance = Provenance{};
  r.subject = "model base";
  r.captions = std::vector<std::pair<std::string, std::string>>{{"overlay_top", "Top."}};
  ExpectRoundTrip(r);
  RenderSummary failed;
  failed.header = {"render", JobStatus::kFailed, "the test split is empty"};
  failed.subject = "model base";
  ExpectRoundTrip(failed);

  SimulateSummary s;
  s.split = "train";
  s.family = "cosine_hold";
  s.seed = 42;
  s.frames_recorded = 300;
  ExpectRoundTrip(s);
  DatasetSummary d;
  d.trajectories = {{"train", 6}, {"valid", 1}, {"test", 1}, {"targets", 0}};
  d.dropped = {{"train/3", "the simulation diverged"}};
  ExpectRoundTrip(d);
}

TEST_F(SummariesTest, ReadersTakeOlderSummariesAndNameAMistypedKeyOrAnotherStage) {
  const fs::path train = directory_ / "train";
  fs::create_directories(train);
  std::ofstream(train / "summary.json") << R"({"stage": "train", "status": "failed", "reason": "loss NaN",
    "name": "K=1", "axes": ["model.K"], "epoch_loss": [0.5, null],
    "validation": [{"epoch": 5, "one_step_loss": 0.4}, {"epoch": 10, "one_step_loss": null}]})";
  const std::optional<TrainSummary> t = ReadTrainSummary(train.string());
  ASSERT_TRUE(t.has_value());
  EXPECT_FALSE(t->header.ok());
  EXPECT_EQ(t->axes, std::vector<std::string>{"model.K"});
  ASSERT_EQ(t->epoch_loss.size(), 2u);
  EXPECT_EQ(t->epoch_loss[0], 0.5);
  EXPECT_TRUE(std::isnan(t->epoch_loss[1]));
  ASSERT_EQ(t->validation.size(), 2u);
  EXPECT_EQ(t->validation[1].epoch, 10);
  EXPECT_TRUE(std::isnan(t->validation[1].one_step_loss));
  EXPECT_TRUE(std::isnan(t->validation[0].rollout_mse));  // a key older grains did not write
  const fs::path render = directory_ / "render";
  fs::create_directories(render);
  std::ofstream(render / "summary.json") << R"({"stage": "render", "status": "ok", "reason": "", "for": "model base",
    "images": {"top": "t.png", "front": "f.png"}, "captions": {"front": "Front."}, "video": "v.mp4"})";
  const std::optional<RenderSummary> r = ReadRenderSummary(render.string());
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->subject, "model base");
  ASSERT_EQ(r->images->size(), 2u);
  EXPECT_EQ((*r->images)[0].first, "top");  // the file's order, not sorted
  EXPECT_EQ(r->Caption("front", "?"), "Front.");
  EXPECT_EQ(r->Caption("top", "?"), "?");
  EXPECT_EQ(*r->video, "v.mp4");
  EXPECT_FALSE(ReadEvaluateSummary((directory_ / "none").string()).has_value());  // not stored
  // A number where the reader expects one, named by its key path.
  const fs::path evaluate = directory_ / "evaluate";
  fs::create_directories(evaluate);
  std::ofstream(evaluate / "summary.json") << R"({"stage": "evaluate", "status": "ok", "reason": "",
    "splits": {"test": {"trajectories": 1, "ok": 1, "mean_sinkhorn": "small"}}})";
  std::string message = ErrorOf([&] { ReadEvaluateSummary(evaluate.string()); });
  EXPECT_NE(message.find("summary.json"), std::string::npos) << message;
  EXPECT_NE(message.find("'splits.test.mean_sinkhorn' must be a number"), std::string::npos) << message;
  // An MSE horizon that is not a frame count.
  std::ofstream(evaluate / "summary.json") << R"({"stage": "evaluate", "status": "ok", "reason": "",
    "splits": {"test": {"per_trajectory": [{"index": 0, "status": "ok", "mse_at": {"ten": 0.1}}]}}})";
  message = ErrorOf([&] { ReadEvaluateSummary(evaluate.string()); });
  EXPECT_NE(message.find("'splits.test.per_trajectory[0].mse_at.ten' must be a number under a key that is a horizon"),
            std::string::npos)
      << message;
  // Another stage's summary where an evaluation is expected.
  message = ErrorOf([&] { ReadEvaluateSummary(train.string()); });
  EXPECT_NE(message.find("key 'stage' is 'train' where a summary of stage 'evaluate' was expected"), std::string::npos)
      << message;
}

}  // namespace
}  // namespace grain
