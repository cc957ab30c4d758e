#include "metrics/sinkhorn.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/parallel.h"
#include "formats/npy.h"
#include "metrics/wasserstein.h"
#include "tests/test_util.h"

namespace grain {
namespace {

using testing::DataPath;
using testing::RandomCloud;

// A plain log-domain Sinkhorn at one fixed epsilon, iterated to convergence: an independent
// truth for OT_eps (no epsilon scaling, no averaging, no extrapolation).
double ConvergedEntropicOT(const Positionsd& x, const Positionsd& y, int p, double eps) {
  const Eigen::Index n = x.rows(), m = y.rows();
  Eigen::MatrixXd cost(n, m);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < m; ++j) {
      const double d = (x.row(i) - y.row(j)).norm();
      cost(i, j) = p == 1 ? std::sqrt(std::max(d * d, 1e-8)) : 0.5 * d * d;
    }
  }
  Eigen::VectorXd f = Eigen::VectorXd::Zero(n), g = Eigen::VectorXd::Zero(m);
  const double log_a = -std::log(double(n)), log_b = -std::log(double(m));
  for (int iteration = 0; iteration < 20000; ++iteration) {
    Eigen::VectorXd f_old = f;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::ArrayXd e = log_b + (g.array() - cost.row(i).transpose().array()) / eps;
      f(i) = -eps * (e.maxCoeff() + std::log((e - e.maxCoeff()).exp().sum()));
    }
    for (Eigen::Index j = 0; j < m; ++j) {
      const Eigen::ArrayXd e = log_a + (f.array() - cost.col(j).array()) / eps;
      g(j) = -eps * (e.maxCoeff() + std::log((e - e.maxCoeff()).exp().sum()));
    }
    if ((f - f_old).lpNorm<Eigen::Infinity>() < 1e-15) break;
  }
  return f.mean() + g.mean();  // at convergence OT_eps = <a,f> + <b,g>
}

double ConvergedDivergence(const Positionsd& x, const Positionsd& y, int p, double blur) {
  const double eps = std::pow(blur, p);
  return ConvergedEntropicOT(x, y, p, eps) - 0.5 * ConvergedEntropicOT(x, x, p, eps) -
         0.5 * ConvergedEntropicOT(y, y, p, eps);
}

TEST(SinkhornTest, MatchesGeomLossOnReferenceCloudsAtBlur005And001) {
  const auto reference = testing::ReadJson(DataPath("ot/reference.json"));
  const Positionsd x = ReadPositions(DataPath("ot/ot_N500_x.npy"));
  const Positionsd y = ReadPositions(DataPath("ot/ot_N500_y.npy"));
  for (const auto& [blur, key] : {std::pair{0.05, "blur_0.05"}, std::pair{0.01, "blur_0.01"}}) {
    SinkhornOptions options;
    options.blur = blur;
    const SinkhornResult result = SinkhornDivergence(x, y, options);
    const double expected = reference["sinkhorn_divergence"][key].get<double>();
    EXPECT_NEAR(result.value, expected, 1e-6 * std::abs(expected)) << key;
    RecordProperty(std::string("relative_error_") + key, FormatNumber(std::abs(result.value - expected) / expected));
    EXPECT_EQ(result.epsilons.size(),
              reference["sinkhorn_divergence"][std::string("epsilon_steps_") + key].get<size_t>());
  }
}

TEST(SinkhornTest, ScheduleMatchesGeomLossListForDiameter028) {
  // docs/reference.md, "Metrics": diameter 0.28, blur 0.05, scaling 0.5 gives 5 values, diameter^p twice.
  const std::vector<double> schedule = EpsilonSchedule(2, 0.28, 0.05, 0.5);
  ASSERT_EQ(schedule.size(), 5u);
  EXPECT_DOUBLE_EQ(schedule[0], 0.28 * 0.28);
  EXPECT_NEAR(schedule[1], 0.28 * 0.28, 1e-15);
  EXPECT_NEAR(schedule[2], 0.28 * 0.28 / 4, 1e-15);
  EXPECT_NEAR(schedule[3], 0.28 * 0.28 / 16, 1e-15);
  EXPECT_DOUBLE_EQ(schedule[4], 0.05 * 0.05);
}

TEST(SinkhornTest, DivergenceOfACloudWithItselfIsZero) {
  const Positionsd x = RandomCloud(300, 1);
  for (int p : {1, 2}) {
    SinkhornOptions options;
    options.p = p;
    EXPECT_NEAR(SinkhornDivergence(x, x, options).value, 0.0, 1e-12) << "p=" << p;
  }
}

TEST(SinkhornTest, DivergenceIsSymmetric) {
  const Positionsd x = RandomCloud(200, 2), y = RandomCloud(150, 3, {0.1, 0.2, 0.05}, {0.02, 0, 0});
  for (int p : {1, 2}) {
    SinkhornOptions options;
    options.p = p;
    const double xy = SinkhornDivergence(x, y, options).value;
    const double yx = SinkhornDivergence(y, x, options).value;
    EXPECT_NEAR(xy, yx, 1e-12 * std::abs(xy)) << "p=" << p;
    EXPECT_GT(xy, 0);
  }
}

TEST(SinkhornTest, ConvergesToFixedEpsilonSinkhornWithFineScaling) {
  // With scaling close to 1 the annealed iterations reach the fixed point of plain Sinkhorn
  // (one pass per epsilon converges fast once epsilon is not small against the cost).
  const Positionsd x = RandomCloud(40, 4), y = RandomCloud(30, 5, {0.1, 0.2, 0.05}, {0.03, 0.01, 0});
  for (int p : {1, 2}) {
    SinkhornOptions options;
    options.p = p;
    options.blur = 0.2;
    options.scaling = 0.995;
    const double value = SinkhornDivergence(x, y, options).value;
    const double truth = ConvergedDivergence(x, y, p, options.blur);
    EXPECT_NEAR(value, truth, 1e-6 * std::abs(truth)) << "p=" << p;
  }
}

TEST(SinkhornTest, MarginalToleranceConvergesToFixedEpsilonSinkhornAtSmallBlur) {
  const Positionsd x = RandomCloud(40, 4), y = RandomCloud(30, 5, {0.1, 0.2, 0.05}, {0.03, 0.01, 0});
  SinkhornOptions options;
  options.marginal_tolerance = 1e-13;
  const SinkhornResult result = SinkhornDivergence(x, y, options);
  EXPECT_TRUE(result.converged);
  EXPECT_GT(result.final_iterations, 0);
  const double truth = ConvergedDivergence(x, y, 2, options.blur);
  EXPECT_NEAR(result.value, truth, 1e-9 * std::abs(truth));
}

TEST(SinkhornTest, ConvergedTransportCostMatchesPotSinkhorn2OnReferenceClouds) {
  // POT's sinkhorn2(a, b, M = |x-y|^2, reg) is <pi, M> of the converged entropic plan; the
  // same plan is grain's with cost |x-y|^2 / 2 at epsilon = reg / 2, without debiasing.
  const auto reference = testing::ReadJson(DataPath("ot/reference.json"))["pot_sinkhorn2"];
  const Positionsd x = ReadPositions(DataPath("ot/ot_N500_x.npy"));
  const Positionsd y = ReadPositions(DataPath("ot/ot_N500_y.npy"));
  SinkhornOptions options;
  options.debias = false;
  options.blur = std::sqrt(0.0025 / 2);
  options.marginal_tolerance = 1e-9;  // POT's stopThr
  const SinkhornResult result = SinkhornDivergence(x, y, options);
  ASSERT_TRUE(result.converged);
  const double expected = reference["value"].get<double>();
  EXPECT_NEAR(2 * result.transport_cost, expected, 1e-6 * expected);
}

TEST(SinkhornTest, DebiasOffGivesEntropicOTCost) {
  const Positionsd x = RandomCloud(40, 6), y = RandomCloud(35, 7, {0.1, 0.2, 0.05}, {0.01, 0.02, 0});
  SinkhornOptions options;
  options.debias = false;
  options.blur = 0.2;
  options.scaling = 0.995;
  const SinkhornResult result = SinkhornDivergence(x, y, options);
  EXPECT_TRUE(result.f_aa.size() == 0 && result.g_bb.size() == 0);
  const double truth = ConvergedEntropicOT(x, y, 2, options.blur * options.blur);
  EXPECT_NEAR(result.value, truth, 1e-6 * std::abs(truth));
}

TEST(SinkhornTest, TendsToHalfSquaredW2AsBlurTendsToZero) {
  // Spread clouds (unit box) so that a small blur resolves the matching.
  const Positionsd x = RandomCloud(6, 8, {1, 1, 1}), y = RandomCloud(6, 9, {1, 1, 1});
  const double half_w2_squared = 0.5 * ExactW2(x, y).w2_squared;
  double previous_error = INFINITY;
  for (double blur : {0.1, 0.03, 0.01}) {
    SinkhornOptions options;
    options.blur = blur;
    options.scaling = 0.9;
    const double error = std::abs(SinkhornDivergence(x, y, options).value - half_w2_squared);
    EXPECT_LT(error, previous_error) << "blur " << blur;
    previous_error = error;
  }
  EXPECT_LT(previous_error, 1e-3 * half_w2_squared);
}

TEST(SinkhornTest, GradientMatchesFiniteDifferences) {
  // The gradient is GeomLoss's envelope-theorem gradient, exact for converged potentials;
  // blur 0.2 with scaling 0.995 converges them (at blur 0.05, scaling 0.5 the finite
  // differences of the annealed value differ from it by a few per cent, as in GeomLoss).
  const Positionsd x = RandomCloud(25, 10), y = RandomCloud(20, 11, {0.1, 0.2, 0.05}, {0.02, 0.03, 0});
  for (int p : {1, 2}) {
    SinkhornOptions options;
    options.p = p;
    options.blur = 0.2;
    options.scaling = 0.995;
    const SinkhornResult result = SinkhornDivergence(x, y, options, /*gradient=*/true);
    ASSERT_EQ(result.gradient.rows(), x.rows());
    const double step = 1e-6;
    double worst = 0, scale = result.gradient.cwiseAbs().maxCoeff();
    for (int i : {0, 7, 13, 24}) {
      for (int d = 0; d < 3; ++d) {
        Positionsd plus = x, minus = x;
        plus(i, d) += step;
        minus(i, d) -= step;
        const double numeric =
            (SinkhornDivergence(plus, y, options).value - SinkhornDivergence(minus, y, options).value) / (2 * step);
        worst = std::max(worst, std::abs(numeric - result.gradient(i, d)));
      }
    }
    EXPECT_LT(worst, 1e-4 * scale) << "p=" << p;
  }
}

TEST(SinkhornTest, ExplicitUniformWeightsEqualDefaultWeights) {
  const Positionsd x = RandomCloud(50, 12), y = RandomCloud(70, 13);
  const SinkhornOptions options;
  const double implicit = SinkhornDivergence(x, y, options).value;
  const double explicit_weights = SinkhornDivergence(x, Eigen::VectorXd::Constant(50, 1.0 / 50), y,
                                                     Eigen::VectorXd::Constant(70, 1.0 / 70), options)
                                      .value;
  EXPECT_NEAR(implicit, explicit_weights, 1e-14);
}

TEST(SinkhornTest, DoubledPointWithHalfWeightsEqualsItsDuplicateCloud) {
  // A point of weight 2/N is the same measure as two copies of weight 1/N each.
  const Positionsd y = RandomCloud(30, 14);
  Positionsd x = RandomCloud(29, 15);
  Positionsd x_duplicated(30, 3);
  x_duplicated << x, x.row(0);
  Eigen::VectorXd a = Eigen::VectorXd::Constant(29, 1.0 / 30);
  a(0) = 2.0 / 30;
  const Eigen::VectorXd b = Eigen::VectorXd::Constant(30, 1.0 / 30);
  SinkhornOptions options;
  const double weighted = SinkhornDivergence(x, a, y, b, options).value;
  const double duplicated = SinkhornDivergence(x_duplicated, y, options).value;
  EXPECT_NEAR(weighted, duplicated, 1e-9 * std::abs(duplicated));
}

TEST(SinkhornTest, BadInputThrowsUserError) {
  const Positionsd x = RandomCloud(10, 16), empty(0, 3);
  SinkhornOptions options;
  EXPECT_THROW(SinkhornDivergence(empty, x, options), UserError);
  options.blur = -1;
  EXPECT_THROW(SinkhornDivergence(x, x, options), UserError);
  options = SinkhornOptions{};
  EXPECT_THROW(
      SinkhornDivergence(x, Eigen::VectorXd::Constant(10, 0.1), x, Eigen::VectorXd::Constant(10, 0.2), options),
      UserError);
}

TEST(SinkhornTest, ValueAndGradientDoNotDependOnThreadCount) {
  const Positionsd x = RandomCloud(301, 40), y = RandomCloud(257, 41);
  const SinkhornOptions options;
  SetThreadCount(1);
  const SinkhornResult one = SinkhornDivergence(x, y, options, true);
  SetThreadCount(2);
  const SinkhornResult two = SinkhornDivergence(x, y, options, true);
  EXPECT_EQ(one.value, two.value);
  EXPECT_EQ(one.gradient, two.gradient);
}

TEST(SinkhornTest, TranslatingBothCloudsFarFromTheOriginLeavesTheValue) {
  const Positionsd x = RandomCloud(200, 50), y = RandomCloud(200, 51, {0.1, 0.2, 0.05}, {0.001, 0, 0});
  const SinkhornOptions options;
  const double here = SinkhornDivergence(x, y, options).value;
  const Eigen::RowVector3d far(1e5, -3e4, 2e5);
  const double there = SinkhornDivergence(x.rowwise() + far, y.rowwise() + far, options).value;
  EXPECT_NEAR(there, here, 1e-6 * here);
}

TEST(SinkhornTest, SchedulesThatCannotRunAreUserErrors) {
  const Positionsd x = RandomCloud(10, 52), y = RandomCloud(10, 53);
  SinkhornOptions options;
  options.blur = 1e-300;
  EXPECT_THROW(SinkhornDivergence(x, y, options), UserError);
  options.blur = 0.05;
  options.scaling = 0.9999999999999999;
  EXPECT_THROW(SinkhornDivergence(x, y, options), UserError);
  Positionsd huge = x;
  huge(3, 1) = 1e160;
  EXPECT_THROW(SinkhornDivergence(huge, y, SinkhornOptions{}), UserError);
}

TEST(SinkhornTest, DefaultOptionsAreValid) {
  std::string why;
  EXPECT_TRUE(SinkhornOptions{}.IsValid(&why)) << why;
}

}  // namespace
}  // namespace grain
