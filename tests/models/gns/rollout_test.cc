#include "models/gns/rollout.h"

#include <random>

#include <gtest/gtest.h>

namespace grain {
namespace {

LearnedSimulator SmallModel(uint64_t seed) {
  std::mt19937_64 generator(seed);
  LearnedSimulator model;
  model.features.C = 2;
  model.features.upper = Eigen::Vector3d(0.1, 0.2, 0.2);
  NetworkShape shape;
  shape.node_in = model.features.NodeWidth(), shape.latent = 8, shape.hidden = 8, shape.K = 2;
  model.network = MakeNetwork(shape, &generator);
  model.acc_std = Eigen::Vector3d::Constant(1e-4);
  return model;
}

// Sand in a block, a "cup" particle row moving along y.
std::vector<Positionsf> Frames(int count, std::vector<int>* type) {
  const int sand = 40, cup = 10;
  type->assign(sand + cup, 0);
  std::fill(type->begin() + sand, type->end(), 1);
  std::vector<Positionsf> frames;
  for (int t = 0; t < count; ++t) {
    Positionsf p(sand + cup, 3);
    for (int i = 0; i < sand; ++i)
      p.row(i) = Eigen::RowVector3f(0.04f + 0.004f * (i % 5), 0.1f + 0.004f * (i / 5 % 4), 0.05f + 0.004f * (i / 20));
    for (int i = 0; i < cup; ++i) p.row(sand + i) = Eigen::RowVector3f(0.05f, 0.08f + 0.001f * t, 0.04f + 0.004f * i);
    frames.push_back(p);
  }
  return frames;
}

TEST(RolloutTest, RigidParticlesFollowTheTrajectoryExactly) {
  std::vector<int> type;
  const std::vector<Positionsf> frames = Frames(12, &type);
  const std::vector<Positionsf> out = Rollout(SmallModel(1), frames, type);
  ASSERT_EQ(out.size(), frames.size());
  for (size_t t = 0; t < frames.size(); ++t) {
    EXPECT_EQ(out[t].bottomRows(10), frames[t].bottomRows(10)) << "frame " << t;
  }
  // The sand is predicted, not copied.
  EXPECT_NE(out.back().topRows(40), frames.back().topRows(40));
}

TEST(RolloutTest, ZeroPredictedAccelerationKeepsTheSandsVelocity) {
  // A decoder of zeros predicts normalised acceleration 0, i.e. acc_mean = 0: Eq. (4) then
  // moves each grain by its last displacement, p[t+1] = 2 p[t] - p[t-1].
  LearnedSimulator model = SmallModel(2);
  model.network.decoder.weight.back().setZero();
  model.network.decoder.bias.back().setZero();
  std::vector<int> type;
  std::vector<Positionsf> frames = Frames(8, &type);
  for (int t = 0; t < 8; ++t) frames[t].topRows(40).col(2).array() -= 0.001f * t;  // sand falls at 1 mm/frame
  const std::vector<Positionsf> out = Rollout(model, frames, type);
  for (size_t t = 3; t < out.size(); ++t) {
    EXPECT_LT((out[t].topRows(40) - frames[t].topRows(40)).cwiseAbs().maxCoeff(), 1e-6f) << "frame " << t;
  }
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// A model whose every predicted acceleration is g = 0.01 m/frame^2 downwards: a zero
// decoder gives acc_mean exactly.
LearnedSimulator FallingModel(bool clamp) {
  LearnedSimulator model = SmallModel(3);
  model.network.decoder.weight.back().setZero();
  model.network.decoder.bias.back().setZero();
  model.acc_mean = Eigen::Vector3d(0, 0, -0.01);
  model.clamp_to_bounds = clamp;
  return model;
}

TEST(RolloutTest, WithoutTheClampSandFallsThroughTheFloorAndTheRolloutDiverges) {
  std::vector<int> type;
  const std::vector<Positionsf> frames = Frames(40, &type);
  // Falling from z ~ 0.05 m at 0.01 m/frame^2: below the floor within 4 frames, 1 m below
  // it after ~15.
  const std::vector<Positionsf> out = Rollout(FallingModel(false), frames, type);
  EXPECT_LT(out.size(), frames.size());
}

TEST(RolloutTest, TheClampHoldsSandOnTheFloorAtRestAndWithinEveryBound) {
  std::vector<int> type;
  const std::vector<Positionsf> frames = Frames(40, &type);
  const LearnedSimulator model = FallingModel(true);
  const std::vector<Positionsf> out = Rollout(model, frames, type);
  ASSERT_EQ(out.size(), frames.size());
  for (size_t t = 0; t < out.size(); ++t) {
    for (int d = 0; d < 3; ++d) {
      EXPECT_GE(out[t].topRows(40).col(d).minCoeff(), static_cast<float>(model.features.lower(d))) << t;
      EXPECT_LE(out[t].topRows(40).col(d).maxCoeff(), static_cast<float>(model.features.upper(d))) << t;
    }
  }
  // Free fall (Eq. 4 with a = g) until the floor, then held there: exactly on it.
  const float z0 = frames[2](0, 2);
  EXPECT_NEAR(out[3](0, 2), z0 - 0.01f, 1e-6f);
  EXPECT_NEAR(out[4](0, 2), z0 - 0.03f, 1e-6f);
  EXPECT_EQ(out.back().topRows(40).col(2).maxCoeff(), 0.0f);
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

// The contact constraint against the cup's own geometry: over random steps of sand that
// starts in the cavity, beside the cup, under it or above the rim (the cup moving between
// the two poses), a particle whose step crossed the cup's solid ends on the side it came
// from (in the cavity when it came from there and stays below the rim; outside the solid
// and the cavity otherwise), 1e-6 m off the surface; a particle whose step did not cross is
// never moved, bit for bit.
TEST(RolloutTest, CupContactPutsCrossingSandBackOnItsSideAndNeverMovesOtherSand) {
  const Cup cup{CupConfig{}};
  const PosedCup before = cup.At({0.3, 0.01}), after = cup.At({0.32, 0.011});
  std::mt19937_64 generator(11);
  std::uniform_real_distribution<double> unit(0, 1), step(-0.012, 0.012);
  int crossed_from_inside = 0, crossed_from_outside = 0, untouched = 0;
  for (int k = 0; k < 20000; ++k) {
    const double r = (cup.outer_radius() + 0.01) * std::sqrt(unit(generator)), phi = 2 * M_PI * unit(generator);
    const Eigen::Vector3d a(r * std::cos(phi), r * std::sin(phi), -0.01 + (cup.height() + 0.02) * unit(generator));
    if (cup.SignedDistanceLocal(a) <= 0) continue;  // sand starts outside the solid
    const Eigen::Vector3d from = before.ToWorld(a);
    const Eigen::Vector3d to = from + Eigen::Vector3d(step(generator), step(generator), step(generator));
    Eigen::Vector3d moved = to;
    const bool projected = ProjectCupContact(cup, before, after, from, &moved);
    const Eigen::Vector3d b = after.ToLocal(to), c = after.ToLocal(moved);
    const bool was_inside = cup.InCavityLocal(a);
    // Crossed: from the cavity to below the rim outside it, or from outside into the solid or the cavity.
    const bool crossed = was_inside
                             ? (b.z() < cup.height() && !cup.InCavityLocal(b))
                             : (cup.SignedDistanceLocal(b) < 0 || (cup.InCavityLocal(b) && a.z() < cup.height()));
    if (!crossed) {
      EXPECT_FALSE(projected) << a.transpose() << " -> " << b.transpose();
      EXPECT_EQ(moved, to);
      ++untouched;
      continue;
    }
    EXPECT_TRUE(projected);
    EXPECT_GE(cup.SignedDistanceLocal(c), 0) << a.transpose() << " -> " << b.transpose() << " -> " << c.transpose();
    if (was_inside) {
      EXPECT_TRUE(cup.InCavityLocal(c)) << a.transpose() << " -> " << c.transpose();
      ++crossed_from_inside;
    } else {
      EXPECT_FALSE(cup.InCavityLocal(c)) << a.transpose() << " -> " << c.transpose();
      ++crossed_from_outside;
    }
    EXPECT_LT(cup.SignedDistanceLocal(c), 0.012);  // put back on the surface, not far from it
  }
  EXPECT_GT(crossed_from_inside, 100);
  EXPECT_GT(crossed_from_outside, 100);
  EXPECT_GT(untouched, 1000);
}

}  // namespace
}  // namespace grain
