#include "planning/problem.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "metrics/sinkhorn.h"
#include "tests/test_util.h"

namespace grain {
namespace {

// An analytic stand-in for the sand: a fixed cloud carried along y by the last pose's
// translation and along z by its rotation (tenths of a metre per radian).
class CarriedCloud : public Dynamics {
 public:
  explicit CarriedCloud(Positionsd cloud) : cloud_(std::move(cloud)) {}
  Positionsd FinalSand(const std::vector<CupPose>& poses) const override {
    Positionsd out = cloud_;
    out.col(1).array() += poses.back().translation;
    out.col(2).array() += 0.1 * poses.back().rotation;
    return out;
  }
  Positionsd InitialSand() const override { return cloud_; }
  std::string Name() const override { return "carried"; }

 private:
  Positionsd cloud_;
};

PlanningConfig Config() {
  PlanningConfig config;
  config.horizon = 60;  // knots every 10 frames
  return config;
}

TEST(PlanningProblemTest, TheDecisionVectorIsTheViaPointsScaledByPiAndElevenCentimetres) {
  const CarriedCloud dynamics(testing::RandomCloud(20, 1));
  const PlanningProblem problem(Config(), dynamics.InitialSand(), &dynamics);
  ASSERT_EQ(problem.dimension(), 12);
  Eigen::VectorXd z(12);
  z << 0.1, 0.2, 0.3, 0.2, 0.1, 0.0, 0.05, 0.1, 0.15, 0.1, 0.05, 0.0;
  const std::vector<CupPose> via = problem.ViaPoints(z);
  ASSERT_EQ(via.size(), 6u);
  EXPECT_DOUBLE_EQ(via[2].rotation, 0.3 * M_PI);
  EXPECT_DOUBLE_EQ(via[2].translation, 0.15 * 0.11);
  EXPECT_LT((problem.FromViaPoints(via) - z).norm(), 1e-15);
  // The dense trajectory starts at the rest pose and passes through every knot.
  const std::vector<CupPose> dense = problem.Dense(z);
  ASSERT_EQ(dense.size(), 61u);
  EXPECT_EQ(dense[0].rotation, 0.0);
  EXPECT_EQ(dense[0].translation, 0.0);
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(dense[10 * (k + 1)].rotation, via[k].rotation, 1e-12) << k;
    EXPECT_NEAR(dense[10 * (k + 1)].translation, via[k].translation, 1e-12) << k;
  }
}

TEST(PlanningProblemTest, RepairingTheRateLimitsLeavesAFeasiblePlanAloneAndMakesAnyOtherFeasible) {
  const CarriedCloud dynamics(testing::RandomCloud(20, 1));
  const PlanningProblem problem(Config(), dynamics.InitialSand(), &dynamics);
  const std::array<double, 2> limits = problem.ScaledRateLimits();
  EXPECT_DOUBLE_EQ(limits[0], 2.1973 / M_PI);
  EXPECT_DOUBLE_EQ(limits[1], 0.02 / 0.11);
  std::mt19937_64 generator(5);
  std::uniform_real_distribution<double> wide(-3, 3);
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::VectorXd z(12);
    for (int i = 0; i < 12; ++i) z(i) = wide(generator);
    const Eigen::VectorXd repaired = problem.RepairRateLimits(z);
    EXPECT_TRUE(problem.MeetsRateLimits(repaired)) << trial;
    EXPECT_TRUE((repaired.array() >= problem.Lower().array()).all() &&
                (repaired.array() <= problem.Upper().array()).all());
    EXPECT_EQ(problem.RepairRateLimits(repaired), repaired) << "not idempotent at trial " << trial;
    // The violation is the sum of squared excesses, by hand.
    double violation = 0;
    for (int channel = 0; channel < 2; ++channel) {
      double previous = 0;
      for (int k = 0; k < 6; ++k) {
        const double excess = std::abs(z(6 * channel + k) - previous) - limits[channel];
        if (excess > 1e-12) violation += excess * excess;
        previous = z(6 * channel + k);
      }
    }
    EXPECT_NEAR(problem.RateViolation(z), violation, 1e-12);
  }
}

TEST(PlanningProblemTest, JIsAlphaTimesTheSinkhornToTheTargetPlusBetaTimesTheSquaredSecondDifferences) {
  const Positionsd cloud = testing::RandomCloud(30, 2);
  const CarriedCloud dynamics(cloud);
  Positionsd target = cloud;
  target.col(1).array() += 0.01;  // reached by a final translation of 1 cm
  PlanningConfig config = Config();
  const PlanningProblem problem(config, target, &dynamics);
  Eigen::VectorXd z(12);
  z << 0.1, 0.3, 0.5, 0.6, 0.5, 0.4, 0.02, 0.04, 0.06, 0.07, 0.08, 0.09;
  Positionsd sand;
  const PlanCost cost = problem.Evaluate(z, &sand);
  ASSERT_TRUE(cost.ok);
  const std::vector<CupPose> dense = problem.Dense(z);
  double smoothness = 0;
  for (size_t t = 2; t < dense.size(); ++t) {
    smoothness += std::pow(dense[t].rotation - 2 * dense[t - 1].rotation + dense[t - 2].rotation, 2) +
                  std::pow(dense[t].translation - 2 * dense[t - 1].translation + dense[t - 2].translation, 2);
  }
  const double sinkhorn = SinkhornDivergence(target, dynamics.FinalSand(dense), config.sinkhorn).value;
  EXPECT_NEAR(cost.smoothness, smoothness, 1e-15);
  EXPECT_NEAR(cost.sinkhorn, sinkhorn, 1e-15);
  EXPECT_NEAR(cost.J, config.alpha * sinkhorn + config.beta * smoothness, 1e-12);
  EXPECT_EQ(sand, dynamics.FinalSand(dense));
  // A plan whose last pose carries the cloud onto the target scores (nearly) no S_eps.
  Eigen::VectorXd onto = Eigen::VectorXd::Zero(12);
  onto.tail(1)(0) = 0.01 / 0.11;
  EXPECT_LT(problem.Evaluate(problem.RepairRateLimits(onto)).sinkhorn, 1e-9);
}

}  // namespace
}  // namespace grain
