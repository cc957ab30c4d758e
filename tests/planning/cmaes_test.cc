#include "planning/cmaes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

namespace grain {
namespace {

PopulationObjective Of(const std::function<double(const Eigen::VectorXd&)>& f) {
  return [f](const std::vector<Eigen::VectorXd>& xs, std::vector<Evaluation>* out) {
    for (size_t k = 0; k < xs.size(); ++k) (*out)[k].value = f(xs[k]);
  };
}

double Sphere(const Eigen::VectorXd& x) { return x.squaredNorm(); }
double Rosenbrock(const Eigen::VectorXd& x) {
  double f = 0;
  for (Eigen::Index i = 0; i + 1 < x.size(); ++i) {
    f += 100 * std::pow(x(i + 1) - x(i) * x(i), 2) + std::pow(1 - x(i), 2);
  }
  return f;
}

// Median evaluations to reach f < 1e-8 over seeds 1..11.
double MedianEvaluations(const std::function<double(const Eigen::VectorXd&)>& f, double x0, double sigma0) {
  std::vector<double> evaluations;
  for (uint64_t seed = 1; seed <= 11; ++seed) {
    CmaesOptions options;
    options.population = 20;
    options.sigma0 = sigma0;
    options.max_iterations = 100000;
    options.target = 1e-8;
    options.tol_fun = 0;
    options.tol_x = 0;
    options.seed = seed;
    const CmaesResult result = CmaesMinimize(Of(f), Eigen::VectorXd::Constant(12, x0), options);
    EXPECT_EQ(result.stop, "target") << "seed " << seed;
    EXPECT_LT(result.value, 1e-8);
    evaluations.push_back(static_cast<double>(result.evaluations));
  }
  std::sort(evaluations.begin(), evaluations.end());
  return evaluations[5];
}

// pycma (its defaults but lambda = 20) needs a median of 2,520 evaluations on 12-D sphere
// from 3 * 1 with sigma0 1.5, and 8,460 on 12-D Rosenbrock from 0 with sigma0 0.5 (11
// seeds, measured on this machine); grain must be within 15 %.
TEST(CmaesTest, SphereIn12DNeedsAsManyEvaluationsAsPycma) {
  const double median = MedianEvaluations(Sphere, 3.0, 1.5);
  std::printf("median evaluations %.0f (pycma 2520)\n", median);
  EXPECT_NEAR(median, 2520, 0.15 * 2520) << median;
}

TEST(CmaesTest, RosenbrockIn12DNeedsAsManyEvaluationsAsPycma) {
  const double median = MedianEvaluations(Rosenbrock, 0.0, 0.5);
  std::printf("median evaluations %.0f (pycma 8460)\n", median);
  EXPECT_NEAR(median, 8460, 0.15 * 8460) << median;
}

TEST(CmaesTest, TheSameSeedGivesTheSameResult) {
  CmaesOptions options;
  options.max_iterations = 40;
  options.seed = 4;
  const CmaesResult a = CmaesMinimize(Of(Rosenbrock), Eigen::VectorXd::Zero(6), options);
  const CmaesResult b = CmaesMinimize(Of(Rosenbrock), Eigen::VectorXd::Zero(6), options);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.value, b.value);
  options.seed = 5;
  const CmaesResult c = CmaesMinimize(Of(Rosenbrock), Eigen::VectorXd::Zero(6), options);
  EXPECT_NE(a.x, c.x);
}

TEST(CmaesTest, ReflectionIsTheIdentityInsideAndFoldsOutsideIntoTheBox) {
  const Eigen::VectorXd lower = Eigen::VectorXd::Constant(1, -1), upper = Eigen::VectorXd::Constant(1, 2);
  const auto reflect = [&](double y) { return ReflectIntoBox(Eigen::VectorXd::Constant(1, y), lower, upper)(0); };
  EXPECT_EQ(reflect(0.5), 0.5);
  EXPECT_DOUBLE_EQ(reflect(2.5), 1.5);  // 0.5 past the upper face
  EXPECT_DOUBLE_EQ(reflect(-1.25), -0.75);
  EXPECT_DOUBLE_EQ(reflect(5.5), -0.5);  // past upper by 3.5: one width back, then 0.5
  for (double y = -20; y < 20; y += 0.37) {
    EXPECT_GE(reflect(y), -1);
    EXPECT_LE(reflect(y), 2);
  }
}

}  // namespace
}  // namespace grain
