#include "runner/pipeline/sweep.h"

#include <chrono>

#include <gtest/gtest.h>

#include "common/error.h"

namespace grain {
namespace {

Sweep Expand(const std::string& yaml) {
  ConfigOrigin origin;
  origin.file = "study.yaml";
  return ExpandSweep(YAML::Load(yaml)["sweep"], origin);
}

std::vector<std::string> Names(const Sweep& sweep) {
  std::vector<std::string> names;
  for (const SweepPoint& p : sweep.points) names.push_back(p.name);
  return names;
}

std::string GridOf(int first, int second) {
  std::string yaml = "sweep:\n  mode: grid\n  axes:\n    train.steps: [";
  for (int i = 1; i <= first; ++i) yaml += (i > 1 ? "," : "") + std::to_string(i);
  yaml += "]\n    train.seed: [";
  for (int i = 1; i <= second; ++i) yaml += (i > 1 ? "," : "") + std::to_string(i);
  return yaml + "]\n";
}

double SecondsToExpand(const std::string& yaml, size_t expected_points) {
  const auto start = std::chrono::steady_clock::now();
  const Sweep sweep = Expand(yaml);
  EXPECT_EQ(sweep.points.size(), expected_points);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Four times the points take about four times as long (quadratic expansion took sixteen:
// 1,000 points took 9.5 s before, 0.3 s now); a grid past the limit is refused at once.
TEST(SweepTest, AGridExpandsInTimeLinearInItsPointsAndAnOversizedOneIsRefusedBeforeExpanding) {
  const double small = SecondsToExpand(GridOf(50, 20), 1001);
  const double large = SecondsToExpand(GridOf(100, 40), 4001);
  EXPECT_LT(large / small, 8.0) << small << " s for 1,000 points, " << large << " s for 4,000";
  const auto start = std::chrono::steady_clock::now();
  try {
    Expand(GridOf(1000, 1000));
    FAIL() << "a grid of 10^6 points was expanded";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("1000 (train.steps) x 1000 (train.seed) is 1e+06 points; at most 100,000"),
              std::string::npos)
        << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 5.0);
}

TEST(SweepTest, OneAtATimeVariesEachAxisAroundTheBaseWithoutRepeatingIt) {
  const Sweep sweep = Expand(R"(
sweep:
  base: {model: {K: 10, C: 5}}
  axes:
    train.loss: [granular, granular_rigid]
    model.control_inputs: [true, false]
    model.K: [1, 2, 4, 5, 6, 8, 10]
    model: {C: [1, 2, 3, 4, 5]}
)");
  // The paper's ablation: 1 base + 1 loss + 1 control + 6 K + 4 C.
  EXPECT_EQ(Names(sweep), (std::vector<std::string>{"base", "loss=granular_rigid", "control_inputs=false", "K=1", "K=2",
                                                    "K=4", "K=5", "K=6", "K=8", "C=1", "C=2", "C=3", "C=4"}));
  EXPECT_EQ(sweep.axis_keys, (std::vector<std::string>{"train.loss", "model.control_inputs", "model.K", "model.C"}));
  for (const SweepPoint& point : sweep.points) {
    if (point.name == "K=4") {
      EXPECT_EQ(point.config.model.K, 4);
      EXPECT_EQ(point.config.model.C, 5);  // the others at the base
      EXPECT_EQ(point.config.train.loss, Loss::kGranular);
      EXPECT_EQ(point.axes, std::vector<std::string>{"model.K"});
    }
    if (point.name == "loss=granular_rigid") EXPECT_TRUE(point.config.train.RigidLoss());
  }
}

TEST(SweepTest, GridTakesTheProductOfTheAxes) {
  const Sweep sweep = Expand(R"(
sweep:
  mode: grid
  base: {model: {K: 2}}
  axes:
    model.K: [1, 2, 3]
    train.loss: [granular, granular_rigid]
)");
  // 3 x 2 combinations; K=2,loss=granular is the base.
  ASSERT_EQ(sweep.points.size(), 6u);
  EXPECT_EQ(Names(sweep),
            (std::vector<std::string>{"base", "K=1,loss=granular", "K=3,loss=granular", "K=1,loss=granular_rigid",
                                      "K=2,loss=granular_rigid", "K=3,loss=granular_rigid"}));
}

TEST(SweepTest, NoSweepIsOnePointOfDefaults) {
  const Sweep sweep = Expand("name: x");
  ASSERT_EQ(sweep.points.size(), 1u);
  EXPECT_EQ(sweep.points[0].config.model.K, 10);
}

void ExpectError(const std::string& yaml, const std::string& part) {
  try {
    Expand(yaml);
    FAIL() << "accepted: " << yaml;
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(SweepTest, AnUnknownAxisKeyOrModeOrValueIsAnErrorThatNamesIt) {
  ExpectError("sweep: {axes: {model.Kx: [1]}}", "unknown key 'model.Kx'");
  ExpectError("sweep: {axes: {model.Kx: [1]}}", "did you mean");  // the valid keys follow
  ExpectError("sweep: {mode: random}", "one_at_a_time or grid");
  ExpectError("sweep: {axes: {model.K: [0]}}", "model.K");
  ExpectError("sweep: {axes: {train.loss: [l2]}}", "granular or granular_rigid");
  ExpectError("sweep: {axes: {model.K: 4}}", "expects a non-empty list");
  ExpectError("sweep: {bases: {}}", "unknown key 'sweep.bases'");
  // Values of the wrong shape are errors of the file, not crashes.
  ExpectError("sweep: {mode: [grid]}", "malformed sweep");
  ExpectError("sweep: {base: {model: {K: 2}}, axes: {model.K.x: [1]}}", "malformed sweep");
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// sweep.replicates N: each point followed by N - 1 copies whose only difference is
// train.seed + r (the first is the point itself, config and name unchanged), named after the
// seed and recorded as replicates of the point; a bad count names the key.
TEST(SweepTest, ReplicatesAreThePointsWithTheFollowingTrainingSeeds) {
  const Sweep one = Expand("sweep:\n  base: {train: {seed: 5}}\n  axes: {model.K: [1]}\n");
  const Sweep three = Expand("sweep:\n  replicates: 3\n  base: {train: {seed: 5}}\n  axes: {model.K: [1]}\n");
  EXPECT_EQ(Names(three),
            (std::vector<std::string>{"base", "base,seed=6", "base,seed=7", "K=1", "K=1,seed=6", "K=1,seed=7"}));
  EXPECT_EQ(three.replicates, 3);
  for (size_t p = 0; p < three.points.size(); ++p) {
    const SweepPoint& point = three.points[p];
    const SweepPoint& original = one.points[p / 3];
    EXPECT_EQ(point.replicate, static_cast<int>(p % 3));
    EXPECT_EQ(point.replicate_of, original.name);
    EXPECT_EQ(point.axes, original.axes);
    ModelPoint expected = original.config;
    expected.train.seed = 5 + p % 3;
    EXPECT_EQ(ConfigToYaml(point.config), ConfigToYaml(expected)) << point.name;
  }
  for (const char* bad : {"0", "-1", "2.5", "many", "1001"}) {
    try {
      Expand(std::string("sweep:\n  replicates: ") + bad + "\n");
      ADD_FAILURE() << bad;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find("sweep.replicates"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace grain
