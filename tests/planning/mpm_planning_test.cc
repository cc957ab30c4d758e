// Planning with the MPM itself as the dynamics (the oracle planner), on the smoke study's
// scene (configs/smoke.yaml: dx 1/64 m, 20 settling frames, the cup's particles 12.4 mm
// apart) over a horizon of 60 frames. Needs the planning and MPM libraries only.
#include <gtest/gtest.h>

#include "models/mpm/simulator.h"
#include "planning/dynamics.h"
#include "planning/planner.h"
#include "scene/trajectory.h"

namespace grain {
namespace {

TEST(MpmPlanningTest, CmaesThroughTheSimulatorLowersTheSinkhornToAPouredTargetTenfold) {
  MpmConfig simulator;
  simulator.dx = 0.015625;
  simulator.settle_frames = 20;
  simulator.frames = 60;
  MpmScene scene;
  scene.scene.cup.particle_spacing = 0.0124;
  const std::unique_ptr<Dynamics> mpm = MakeMpmDynamics(simulator, scene);
  PlanningConfig config;  // the paper's problem: 6 via-points, its bounds and rate limits
  config.horizon = 60;
  // The target: where the sand lands when the cup tips over the container's far side.
  Eigen::VectorXd known(12);
  known << 0.3, 0.6, 0.75, 0.75, 0.75, 0.75, 0.15, 0.3, 0.45, 0.45, 0.45, 0.45;
  const PlanningProblem made(config, mpm->InitialSand(), mpm.get());
  ASSERT_TRUE(made.MeetsRateLimits(known));
  const Positionsd target = mpm->FinalSand(made.Dense(known));
  const PlanningProblem problem(config, target, mpm.get());
  // The paper's start: a sinusoidal trajectory fitted by via-points.
  const CupTrajectory sinusoid =
      MakeTrajectory(TrajectoryFamily::kSinusoidal, config.horizon + 1, 3, scene.scene.limits);
  const Eigen::VectorXd z0 = problem.RepairRateLimits(FitViaPoints(problem, sinusoid.poses));
  const PlanCost initial = problem.Evaluate(z0);
  ASSERT_TRUE(initial.ok);
  PlannerConfig planner;
  planner.population = 10;
  planner.iterations = 20;
  planner.budget = 201;
  planner.sigma0 = 0.2;  // scaled units: about 0.6 rad and 2 cm
  const PlanResult result = Plan(problem, z0, planner);
  ASSERT_TRUE(result.feasible);
  std::printf("S_eps initial trajectory %.3g, optimal %.3g after %lld rollouts (%.1f s)\n", initial.sinkhorn,
              result.cost.sinkhorn, result.rollouts, result.seconds);
  EXPECT_LT(result.cost.sinkhorn, initial.sinkhorn / 10);
}

}  // namespace
}  // namespace grain
