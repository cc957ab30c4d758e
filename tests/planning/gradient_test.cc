// dJ/dz of the planning problem through the learned simulator's adjoint (issue 36), held to
// central differences of J: in double on a small scene and a short horizon (every component),
// and in float at the reproduction's scale over its whole horizon (directional derivatives).
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/memory.h"
#include "models/gns/pose_adjoint.h"
#include "planning/planner.h"

namespace grain {
namespace {

struct Scene {
  LearnedSimulator model;
  Positionsf start;
  std::vector<int> type;
  CupConfig cup;
};

// `side`^3 grains on a lattice in the cup's cavity at rest and the cup's surface particles at
// `spacing`; a GNS of random weights, its outputs scaled by `decoder`.
Scene MakeScene(int side, double spacing, int C, int latent, int K, float decoder = 1) {
  Scene s;
  s.cup.particle_spacing = spacing;
  const Cup cup(s.cup);
  const Positionsd surface = cup.SurfaceParticles(spacing);
  const int sand = side * side * side;
  s.start.resize(sand + surface.rows(), 3);
  s.type.assign(static_cast<size_t>(s.start.rows()), 1);
  const double step = 0.0078;  // m, about the reproduction's sand spacing
  int row = 0;
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      for (int k = 0; k < side; ++k) {
        const Eigen::Vector3d local((i - (side - 1) / 2.0) * step, (j - (side - 1) / 2.0) * step,
                                    cup.bottom_thickness() + 0.004 + k * step);
        s.type[row] = 0;
        s.start.row(row++) = cup.ToWorld(CupPose{}, local).transpose().cast<float>();
      }
  for (Eigen::Index i = 0; i < surface.rows(); ++i)
    s.start.row(row++) = cup.ToWorld(CupPose{}, surface.row(i).transpose()).transpose().cast<float>();
  LearnedSimulator& m = s.model;
  m.features.C = C;
  m.features.cup = s.cup;
  m.features.radius = 0.015;
  m.features.lower = Eigen::Vector3d(-0.15, -0.2, 0.0);
  m.features.upper = Eigen::Vector3d(0.25, 0.4, 0.45);
  m.features.vel_std = Eigen::Vector3d(1e-3, 2e-3, 2e-3);
  m.graph.radius = 0.015;
  m.graph.max_neighbours = 20;
  m.acc_std = Eigen::Vector3d(2e-4, 3e-4, 3e-4);
  m.clamp_to_bounds = true;
  NetworkShape shape;
  shape.node_in = m.features.NodeWidth(), shape.latent = latent, shape.hidden = latent, shape.K = K;
  std::mt19937_64 generator(5);
  m.network = MakeNetwork(shape, &generator);
  m.network.decoder.weight.back() *= decoder;
  return s;
}

// The initial sand moved off towards the container, as a target.
Positionsd TargetOf(const Dynamics& dynamics) {
  Positionsd target = dynamics.InitialSand();
  target.col(1).array() += 0.03;
  target.col(2).array() -= 0.05;
  return target;
}

// A tilt and a slide that grow over the knots, `scale` units at the last.
Eigen::VectorXd StartPlan(int q, double scale) {
  Eigen::VectorXd z(2 * q);
  for (int k = 0; k < q; ++k) z(k) = scale * (k + 1) / q, z(q + k) = scale * ((k + 1.0) / q - 0.4);
  return z;
}

TEST(PlanningGradientTest, DJdzInDoubleEqualsCentralDifferencesOnEveryComponent) {
  // The grains near enough the bottom's particles to be moved by the cup's motion.
  const Scene s = MakeScene(2, 0.0124, 2, 8, 2);
  GnsArithmetic exact;
  exact.in_double = true;
  const auto dynamics = MakeGnsDynamics(s.model, s.start, s.type, s.cup, exact);
  PlanningConfig config;
  config.horizon = 12;
  config.beta = 10;                            // the smoothness term at a weight that shows
  config.sinkhorn.marginal_tolerance = 1e-13;  // converged: the envelope gradient is S_eps's
  const PlanningProblem problem(config, TargetOf(*dynamics), dynamics.get());
  ASSERT_TRUE(problem.HasGradient());
  // Over 12 frames a plan of the reproduction's size moves the cup centimetres a frame, away
  // from the sand; this one moves it millimetres.
  const Eigen::VectorXd z = StartPlan(config.via_points, 0.02);
  Eigen::VectorXd gradient;
  const PlanCost cost = problem.EvaluateWithGradient(z, &gradient);
  ASSERT_TRUE(cost.ok);
  EXPECT_EQ(cost.J, problem.Evaluate(z).J) << "J is Evaluate's";
  const double h = 1e-6;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    Eigen::VectorXd plus = z, minus = z;
    plus(i) += h, minus(i) -= h;
    const double numeric = (problem.Evaluate(plus).J - problem.Evaluate(minus).J) / (2 * h);
    EXPECT_NEAR(gradient(i), numeric, 1e-4 * std::abs(numeric)) << "component " << i;
    EXPECT_GT(std::abs(numeric), 1e-3) << "component " << i << ": J should depend on it";
  }
}

TEST(PlanningGradientTest, TheRateLimitsPenaltyGradientEqualsCentralDifferences) {
  const Scene s = MakeScene(2, 0.03, 2, 8, 2);
  const auto dynamics = MakeGnsDynamics(s.model, s.start, s.type, s.cup);
  PlanningConfig config;
  config.horizon = 12;
  const PlanningProblem problem(config, TargetOf(*dynamics), dynamics.get());
  Eigen::VectorXd z(12);
  z << 0.1, 0.9, -0.2, -0.21, 0.5, 0.1, 0.2, 0.0, 0.3, 0.29, -0.5, 0.4;  // steps over both limits
  ASSERT_GT(problem.RateViolation(z), 0);
  const Eigen::VectorXd gradient = problem.RateViolationGradient(z);
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    Eigen::VectorXd plus = z, minus = z;
    plus(i) += 1e-7, minus(i) -= 1e-7;
    EXPECT_NEAR(gradient(i), (problem.RateViolation(plus) - problem.RateViolation(minus)) / 2e-7, 1e-6) << i;
  }
}

// The reproduction's scale: 125 grains, its cup's 160-odd particles, C = 5, K = 10, latent 32,
// the whole 300-frame horizon; the gradient in float, as the planner takes it. J is only
// piecewise smooth in z: an edge of the radius graph appears with the features of a
// displacement of length R, not 0, so J jumps wherever one appears or goes, and at this
// scale those jumps dominate J's central differences at any step (measured: -7.1 at h = 1e-3,
// 16 at h = 1e-5 along a direction where the smooth part is -0.010). The differences are
// taken as the adjoint takes the derivative: every step's graph held at z's, in double.
TEST(PlanningGradientTest, DJdzInFloatAtTheReproductionsScaleMatchesDirectionalCentralDifferencesOfTheSmoothPart) {
  RetainFreedMemory();  // as grain's main does: a rollout's matrices reused, not faulted in again
  const Scene s = MakeScene(5, 0.0124, 5, 32, 10);
  const auto dynamics = MakeGnsDynamics(s.model, s.start, s.type, s.cup);
  PlanningConfig config;  // the paper's: Q = 6, H = 300
  const PlanningProblem problem(config, TargetOf(*dynamics), dynamics.get());
  const Eigen::VectorXd z = StartPlan(config.via_points, 0.5);
  Eigen::VectorXd gradient;
  ASSERT_TRUE(problem.EvaluateWithGradient(z, &gradient).ok);
  // z's graphs, and J in double over them.
  std::vector<Graph> graphs;
  PoseRolloutOptions record;
  record.graphs = &graphs;
  const CupPlacement placement(s.start, s.type, s.cup);
  ASSERT_GT(RolloutAlongPoses<float>(s.model, s.model.network, placement, problem.Dense(z), {}, nullptr, record).rows(),
            0);
  ASSERT_EQ(graphs.size(), 300u - 5u);
  GnsArithmetic held;
  held.in_double = true;
  held.graphs = &graphs;
  const auto exact = MakeGnsDynamics(s.model, s.start, s.type, s.cup, held);
  const PlanningProblem smooth(config, problem.target(), exact.get());
  std::mt19937_64 generator(9);
  std::normal_distribution<double> normal(0, 1);
  const double h = 1e-4;
  double largest = 0;
  for (int d = 0; d < 10; ++d) {
    Eigen::VectorXd direction(z.size());
    for (Eigen::Index i = 0; i < z.size(); ++i) direction(i) = normal(generator);
    direction.normalize();
    const double numeric = (smooth.Evaluate(z + h * direction).J - smooth.Evaluate(z - h * direction).J) / (2 * h);
    EXPECT_NEAR(gradient.dot(direction), numeric, 1e-2 * std::abs(numeric)) << "direction " << d;
    largest = std::max(largest, std::abs(numeric));
  }
  EXPECT_GT(largest, 1e-3) << "J should depend on the plan";
}

}  // namespace
}  // namespace grain
