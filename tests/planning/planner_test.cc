#include "planning/planner.h"

#include <atomic>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/parallel.h"
#include "scene/trajectory.h"

namespace grain {
namespace {

// A smooth stand-in for the sand: particle i sits 0.5 m from the next along x and is moved
// by the pose at frame 5 i (translation along y, rotation scaled along z), so the final
// cloud records the whole trajectory. Counts poses outside the bounds it is given.
class SyntheticDynamics : public Dynamics {
 public:
  SyntheticDynamics(int horizon, double max_rotation, double max_translation)
      : horizon_(horizon), max_rotation_(max_rotation), max_translation_(max_translation) {}
  Positionsd FinalSand(const std::vector<CupPose>& poses) const override {
    const int n = horizon_ / 5 + 1;
    Positionsd sand(n, 3);
    for (int i = 0; i < n; ++i) {
      const CupPose& u = poses[5 * i];
      sand.row(i) << 0.5 * i, u.translation, 0.03 * u.rotation;
    }
    for (const CupPose& u : poses) {
      if (std::abs(u.rotation) > max_rotation_ + 1e-12 || std::abs(u.translation) > max_translation_ + 1e-12) {
        ++outside_;
      }
    }
    ++calls_;
    return sand;
  }
  Positionsd InitialSand() const override { return FinalSand(std::vector<CupPose>(horizon_ + 1)); }
  std::string Name() const override { return "synthetic"; }
  // The gradient planners': the sand is linear in the poses it records.
  bool HasGradient() const override { return true; }
  Positionsd FinalSandAndGradient(const std::vector<CupPose>& poses,
                                  const std::function<Positionsd(const Positionsd&)>& d_loss,
                                  std::vector<CupPose>* d_poses) const override {
    const Positionsd sand = FinalSand(poses);
    const Positionsd d = d_loss(sand);
    d_poses->assign(poses.size(), CupPose{});
    for (Eigen::Index i = 0; i < sand.rows(); ++i) {
      (*d_poses)[5 * i].translation += d(i, 1);
      (*d_poses)[5 * i].rotation += 0.03 * d(i, 2);
    }
    return sand;
  }
  mutable std::atomic<int> outside_{0}, calls_{0};

 private:
  int horizon_;
  double max_rotation_, max_translation_;
};

PlanningConfig SmallConfig() {
  PlanningConfig config;
  config.horizon = 60;
  config.beta = 0;  // the known via-points are then the exact minimum
  config.sinkhorn.blur = 0.005;
  return config;
}

Eigen::VectorXd KnownVia(const PlanningProblem& problem) {
  Eigen::VectorXd z(12);
  z << 0.2, 0.45, 0.6, 0.5, 0.3, 0.1, 0.05, 0.15, 0.2, 0.1, -0.05, -0.1;
  EXPECT_TRUE(problem.MeetsRateLimits(z));
  return z;
}

TEST(PlannerTest, ViaPointFitRecoversKnownViaPoints) {
  const PlanningConfig config = SmallConfig();
  SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
  const PlanningProblem problem(config, dynamics.InitialSand(), &dynamics);
  const Eigen::VectorXd known = KnownVia(problem);
  const Eigen::VectorXd away = Eigen::VectorXd::Constant(12, 0.05);  // far from the answer
  const Eigen::VectorXd fitted = FitViaPoints(problem, problem.Dense(known), &away);
  EXPECT_LT((fitted - known).cwiseAbs().maxCoeff(), 1e-9) << fitted.transpose();
}

TEST(PlannerTest, ViaPointFitOfASinusoidalTrajectoryIsALeastSquaresMinimum) {
  PlanningConfig config = SmallConfig();
  config.horizon = 300;
  SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
  const PlanningProblem problem(config, dynamics.InitialSand(), &dynamics);
  const CupTrajectory sinusoid = MakeTrajectory(TrajectoryFamily::kSinusoidal, 301, 4, PoseLimits{});
  const Eigen::VectorXd fitted = FitViaPoints(problem, sinusoid.poses);
  const auto residual = [&](const Eigen::VectorXd& z) {
    const std::vector<CupPose> poses = problem.Dense(z);
    double total = 0;
    for (size_t t = 0; t < poses.size(); ++t) {
      total += std::pow((poses[t].rotation - sinusoid.poses[t].rotation) / config.rotation_scale, 2) +
               std::pow((poses[t].translation - sinusoid.poses[t].translation) / config.translation_scale, 2);
    }
    return total;
  };
  const double best = residual(fitted);
  for (int i = 0; i < 12; ++i) {
    for (double h : {-1e-4, 1e-4}) {
      Eigen::VectorXd z = fitted;
      z(i) += h;
      EXPECT_GE(residual(z), best) << "coordinate " << i;
    }
  }
}

void ExpectRecovers(const std::string& method, long long budget, double tolerance) {
  const PlanningConfig config = SmallConfig();
  SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
  SyntheticDynamics truth(config.horizon, config.max_rotation, config.max_translation);
  const PlanningProblem made(config, truth.InitialSand(), &truth);
  const Eigen::VectorXd known = KnownVia(made);
  const PlanningProblem problem(config, truth.FinalSand(made.Dense(known)), &dynamics);
  PlannerConfig planner;
  planner.method = method;
  planner.budget = budget;
  planner.iterations = 1000;
  planner.sigma0 = 0.3;
  const PlanResult result = Plan(problem, Eigen::VectorXd::Zero(12), planner);
  ASSERT_TRUE(result.feasible) << method;
  EXPECT_LE(result.rollouts, budget) << method;
  EXPECT_LT((result.z - known).cwiseAbs().maxCoeff(), tolerance) << method << ": " << result.z.transpose();
  EXPECT_EQ(dynamics.outside_.load(), 0) << method;
}

TEST(PlannerTest, CmaesRecoversKnownViaPointsOnASmoothSyntheticDynamics) { ExpectRecovers("cmaes", 6000, 1e-3); }
// The gradient planners, on a tenth of CMA-ES's budget or less in rollout-equivalents.
TEST(PlannerTest, LbfgsRecoversKnownViaPointsFromTheGradient) { ExpectRecovers("lbfgs", 400, 1e-3); }
TEST(PlannerTest, AdamRecoversKnownViaPointsFromTheGradient) { ExpectRecovers("adam", 600, 2e-3); }
TEST(PlannerTest, CmaesThenLbfgsRecoversKnownViaPoints) { ExpectRecovers("cmaes+lbfgs", 600, 1e-3); }
TEST(PlannerTest, CeresOnTransportResidualsRecoversKnownViaPoints) { ExpectRecovers("ceres", 400, 1e-3); }
TEST(PlannerTest, NloptBobyqaRecoversKnownViaPoints) { ExpectRecovers("nlopt:LN_BOBYQA", 3000, 1e-3); }
TEST(PlannerTest, NloptCobylaWithRateConstraintsRecoversKnownViaPoints) {
  ExpectRecovers("nlopt:LN_COBYLA", 4000, 1e-3);
}

TEST(PlannerTest, EveryEvaluatedAndReturnedPlanIsWithinBoundsAndTheReturnedMeetsTheRateLimits) {
  std::mt19937_64 generator(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int returned = 0;
  for (int trial = 0; trial < 1000; ++trial) {
    PlanningConfig config = SmallConfig();
    config.beta = 0.001;
    config.max_rotation = 0.2 + 2.8 * unit(generator);
    config.max_translation = 0.01 + 0.1 * unit(generator);
    config.max_rotation_step = 0.05 + unit(generator);
    config.max_translation_step = 0.002 + 0.02 * unit(generator);
    config.rate_limits = trial % 3 == 0   ? RateLimitMode::kPenalty
                         : trial % 3 == 1 ? RateLimitMode::kResample
                                          : RateLimitMode::kRepair;
    SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
    Positionsd target = dynamics.InitialSand();
    target.col(1).array() += 0.05;
    const PlanningProblem problem(config, target, &dynamics);
    PlannerConfig planner;
    planner.population = 6;
    planner.iterations = 3;
    planner.sigma0 = 0.5 + 2 * unit(generator);
    planner.seed = trial;
    planner.budget = 19;
    // Any start, even far outside the box.
    const Eigen::VectorXd z0 = Eigen::VectorXd::NullaryExpr(12, [&] { return 6 * unit(generator) - 3; });
    const PlanResult result = Plan(problem, z0, planner);
    ASSERT_EQ(dynamics.outside_.load(), 0) << "trial " << trial;
    returned += result.feasible;
    if (!result.feasible) continue;  // no feasible point among the rollouts: nothing returned
    ASSERT_TRUE((result.z.array() >= problem.Lower().array()).all() &&
                (result.z.array() <= problem.Upper().array()).all());
    ASSERT_TRUE(problem.MeetsRateLimits(result.z)) << "trial " << trial;
    ASSERT_LE(result.rollouts, 19);
  }
  std::printf("%d of 1000 problems returned a plan\n", returned);
  EXPECT_EQ(returned, 1000);  // the feasible start at least
}

TEST(PlannerTest, EveryPlannerStaysWithinItsRolloutBudgetAndItsBestSoFarNeverRises) {
  PlanningConfig config = SmallConfig();
  config.via_points = 12;  // 24 variables
  config.horizon = 60;
  SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
  Positionsd target = dynamics.InitialSand();
  target.col(1).array() += 0.03;
  const PlanningProblem problem(config, target, &dynamics);
  for (const std::string method : {"cmaes", "ceres", "nlopt:LN_BOBYQA", "nlopt:LN_COBYLA"}) {
    for (long long budget : {27LL, 61LL}) {
      PlannerConfig planner;
      planner.method = method;
      planner.population = 8;
      planner.iterations = 1000;  // the budget must stop it
      planner.budget = budget;
      dynamics.calls_ = 0;
      const PlanResult result = Plan(problem, Eigen::VectorXd::Zero(24), planner);
      EXPECT_LE(result.rollouts, budget) << method << " " << budget;
      EXPECT_LE(dynamics.calls_.load(), budget) << method << " " << budget;  // counted where they happen
      // And the budget is used: all but less than a population (CMA-ES), or a Jacobian (Ceres).
      EXPECT_GE(result.rollouts, method == "ceres" ? 26 : budget - 8) << method << " " << budget;
      ASSERT_FALSE(result.history.empty()) << method;
      for (size_t i = 1; i < result.history.size(); ++i) {
        EXPECT_LE(result.history[i].best_so_far, result.history[i - 1].best_so_far) << method;
      }
      EXPECT_LE(result.cost.J, result.history.front().best_so_far) << method;
    }
  }
}

TEST(PlannerTest, EveryGradientPlannerStaysWithinItsBudgetInRolloutEquivalentsAndUsesIt) {
  PlanningConfig config = SmallConfig();
  SyntheticDynamics dynamics(config.horizon, config.max_rotation, config.max_translation);
  Positionsd target = dynamics.InitialSand();
  target.col(1).array() += 0.03;
  const PlanningProblem problem(config, target, &dynamics);
  for (const std::string method : {"lbfgs", "adam", "cmaes+lbfgs"}) {
    for (long long budget : {40LL, 101LL}) {
      PlannerConfig planner;
      planner.method = method;
      planner.population = 8;
      planner.iterations = 1000;
      planner.tolerance = 0;  // the budget must stop it
      planner.budget = budget;
      dynamics.calls_ = 0;
      const PlanResult result = Plan(problem, Eigen::VectorXd::Zero(12), planner);
      const double spent = result.rollouts + planner.gradient_cost * result.gradients;
      EXPECT_EQ(result.rollout_equivalents, spent) << method;
      EXPECT_LE(spent, budget) << method << " " << budget;
      EXPECT_LE(dynamics.calls_.load(), result.rollouts + result.gradients) << method;  // each gradient one rollout
      EXPECT_GT(result.gradients, 0) << method;
      ASSERT_FALSE(result.history.empty()) << method;
      for (size_t i = 1; i < result.history.size(); ++i) {
        EXPECT_LE(result.history[i].best_so_far, result.history[i - 1].best_so_far) << method;
        EXPECT_GE(result.history[i].equivalents, result.history[i - 1].equivalents) << method;
      }
      EXPECT_TRUE(result.feasible) << method;
    }
  }
}

TEST(PlannerTest, AGradientPlannerOnADynamicsWithoutGradientsIsANamedError) {
  const PlanningConfig config = SmallConfig();
  class NoGradient : public SyntheticDynamics {
   public:
    using SyntheticDynamics::SyntheticDynamics;
    bool HasGradient() const override { return false; }
  } dynamics(config.horizon, config.max_rotation, config.max_translation);
  const PlanningProblem problem(config, dynamics.InitialSand(), &dynamics);
  PlannerConfig planner;
  planner.method = "lbfgs";
  try {
    Plan(problem, Eigen::VectorXd::Zero(12), planner);
    FAIL() << "planned by gradients without them";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("synthetic dynamics has none"), std::string::npos) << e.what();
  }
}

TEST(PlannerTest, ANonFiniteGradientIsAFailedEvaluationAndAdamPlansOnFromTheBest) {
  const PlanningConfig config = SmallConfig();
  // The adjoint overflows wherever the plan tilts past 0.2 (scaled): J is finite there.
  class Overflowing : public SyntheticDynamics {
   public:
    using SyntheticDynamics::SyntheticDynamics;
    Positionsd FinalSandAndGradient(const std::vector<CupPose>& poses,
                                    const std::function<Positionsd(const Positionsd&)>& d_loss,
                                    std::vector<CupPose>* d_poses) const override {
      const Positionsd sand = SyntheticDynamics::FinalSandAndGradient(poses, d_loss, d_poses);
      if (poses.back().rotation > 0.2 * 3.141592653589793) d_poses->back().rotation = std::nan("");
      return sand;
    }
  } dynamics(config.horizon, config.max_rotation, config.max_translation);
  Positionsd target = dynamics.InitialSand();
  target.col(2).array() += 0.05;  // a tilt lowers J
  const PlanningProblem problem(config, target, &dynamics);
  Eigen::VectorXd tilted = Eigen::VectorXd::Zero(12), gradient;
  tilted.head(6).setConstant(0.3);
  EXPECT_TRUE(std::isfinite(problem.Evaluate(tilted).J));
  EXPECT_FALSE(problem.EvaluateWithGradient(tilted, &gradient).ok);
  PlannerConfig planner;
  planner.method = "adam";
  planner.step = 0.2;
  planner.budget = 80;
  const PlanResult result = Plan(problem, Eigen::VectorXd::Zero(12), planner);
  ASSERT_TRUE(result.feasible);
  EXPECT_TRUE(result.z.allFinite());
  EXPECT_LT(result.cost.J, problem.Evaluate(Eigen::VectorXd::Zero(12)).J);
}

TEST(PlannerTest, AGradientPlannersBudgetBelowTheStartOneGradientAndTheEndIsRejected) {
  PlannerConfig planner;
  planner.method = "lbfgs";
  planner.budget = 5;  // 1 + 3.7 + 1 > 5
  std::string why;
  EXPECT_FALSE(planner.IsValid(&why));
  EXPECT_NE(why.find("one gradient"), std::string::npos) << why;
  planner.budget = 6;
  EXPECT_TRUE(planner.IsValid(&why)) << why;
  planner.seed = 2;  // a multi-start rolls out its own start too
  EXPECT_FALSE(planner.IsValid(&why));
  planner.method = "cmaes+lbfgs";
  planner.population = 8;
  planner.budget = 22;  // CMA-ES 11 >= 9, L-BFGS 11 >= 4.7
  EXPECT_TRUE(planner.IsValid(&why)) << why;
  planner.cmaes_share = 0.9;  // L-BFGS 3 < 4.7
  EXPECT_FALSE(planner.IsValid(&why));
}

TEST(PlannerTest, ABudgetBelowOnePopulationIsRejected) {
  PlannerConfig planner;
  planner.population = 20;
  planner.budget = 10;
  std::string why;
  EXPECT_FALSE(planner.IsValid(&why));
  EXPECT_NE(why.find("budget 10 is less than the start and one CMA-ES population (21"), std::string::npos) << why;
}

TEST(PlannerTest, AnNloptNameItDoesNotHaveListsTheValidOnes) {
  PlannerConfig planner;
  planner.method = "nlopt:LN_NOPE";
  std::string why;
  EXPECT_FALSE(planner.IsValid(&why));
  EXPECT_NE(why.find("valid: "), std::string::npos) << why;
  EXPECT_NE(why.find("LN_BOBYQA"), std::string::npos) << why;
  EXPECT_EQ(why.find("LD_"), std::string::npos) << why;  // derivative-based ones are not offered
  planner.method = "nlopt:GN_ISRES";
  EXPECT_TRUE(planner.IsValid(&why));
  planner.budget = 0;
  EXPECT_FALSE(planner.IsValid(&why));
  EXPECT_NE(why.find("budget"), std::string::npos) << why;
}

}  // namespace
}  // namespace grain
