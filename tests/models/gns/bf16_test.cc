// The AMX bf16 products against brute force in double over the same bf16-rounded operands,
// and the rounding against Eigen's bfloat16 (round to nearest, ties to even).
#include "models/gns/bf16.h"

#include <cmath>
#include <cstring>
#include <random>
#include <tuple>

#include <gtest/gtest.h>

namespace grain {
namespace {

MatrixRows<float> Random(Eigen::Index rows, Eigen::Index cols, std::mt19937_64* generator) {
  std::normal_distribution<float> normal(0.0f, 1.0f);
  MatrixRows<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(*generator);
  return m;
}

MatrixRows<double> Rounded(const MatrixRows<float>& m) {
  MatrixRows<double> r(m.rows(), m.cols());
  for (Eigen::Index i = 0; i < m.size(); ++i) r.data()[i] = bf16::Round(m.data()[i]);
  return r;
}

// Largest |got - want| over the product's scale (the sum of |terms| per element).
double WorstError(const MatrixRows<float>& got, const MatrixRows<double>& want, const MatrixRows<double>& scale) {
  double worst = 0;
  for (Eigen::Index i = 0; i < got.size(); ++i) {
    worst = std::max(worst, std::abs(got.data()[i] - want.data()[i]) / std::max(scale.data()[i], 1e-30));
  }
  return worst;
}

class Bf16Test : public ::testing::Test {
 protected:
  void SetUp() override {
    // Skipped only on a CPU without the units; on one with them the kernel must be usable.
    if (!bf16::CpuHasBf16Units()) GTEST_SKIP() << "this CPU has no AMX-BF16: " << bf16::Unavailable();
    ASSERT_TRUE(bf16::Available()) << bf16::Unavailable();
  }
};

TEST(Bf16RoundTest, RoundingMatchesEigensBfloat16ToNearestTiesToEven) {
  std::mt19937_64 generator(3);
  std::uniform_int_distribution<uint32_t> bits;
  int checked = 0;
  for (int i = 0; i < 100000; ++i) {
    uint32_t b = bits(generator);
    float x;
    std::memcpy(&x, &b, sizeof x);
    if (!std::isfinite(x)) continue;
    ASSERT_EQ(bf16::Round(x), static_cast<float>(Eigen::bfloat16(x))) << x;
    ++checked;
  }
  EXPECT_GT(checked, 90000);
  // Ties: 1 + 2^-8 lies halfway between 1 and 1 + 2^-7 and goes to the even 1; 1 + 3 x 2^-8 to 1 + 2^-6.
  EXPECT_EQ(bf16::Round(1.0f + 0x1p-8f), 1.0f);
  EXPECT_EQ(bf16::Round(1.0f + 3 * 0x1p-8f), 1.0f + 0x1p-6f);
}

TEST_F(Bf16Test, ProductsEqualBruteForceOverTheRoundedOperandsForEveryShapeAndTail) {
  std::mt19937_64 generator(7);
  for (auto [m, k, n] : {std::tuple<int, int, int>{1, 1, 1},
                         {128, 128, 128},
                         {37, 45, 19},
                         {128, 384, 128},
                         {17, 3, 33},
                         {64, 25, 3},
                         {100, 32, 48}}) {
    const MatrixRows<float> a = Random(m, k, &generator), w = Random(n, k, &generator);
    bf16::PackedB w_t;
    bf16::PackBTransposed(w, &w_t);
    MatrixRows<float> y = MatrixRows<float>::Constant(m, n, 2.0f);
    bf16::MultiplyPacked(a, w_t, y, /*accumulate=*/true);
    const MatrixRows<double> ra = Rounded(a), rw = Rounded(w);
    const MatrixRows<double> want = (ra * rw.transpose()).array() + 2.0;
    const MatrixRows<double> scale = (ra.cwiseAbs() * rw.cwiseAbs().transpose()).array() + 2.0;
    EXPECT_LT(WorstError(y, want, scale), 1e-6) << m << "x" << k << "x" << n;
    // = rather than +=, and B packed from rows (dx = d w: w as [k, n]).
    const MatrixRows<float> wk = w.transpose();
    bf16::PackedA pa;
    bf16::PackedB pb;
    bf16::PackA(a, &pa);
    bf16::PackB(wk, &pb);
    MatrixRows<float> z = MatrixRows<float>::Constant(m, n, 5.0f);
    bf16::Multiply(pa, pb, z, /*accumulate=*/false);
    EXPECT_LT(WorstError(z, ra * rw.transpose(), scale), 1e-6) << m << "x" << k << "x" << n;
  }
}

TEST_F(Bf16Test, TheWeightGradientProductEqualsBruteForceOnStridedBlocks) {
  std::mt19937_64 generator(11);
  for (auto [rows, out, in] : {std::tuple<int, int, int>{128, 128, 128}, {77, 20, 50}, {1, 3, 5}, {129, 32, 32}}) {
    // d and x as column blocks of wider matrices, g a block of a wider gradient.
    const MatrixRows<float> d_wide = Random(rows, out + 7, &generator), x_wide = Random(rows, in + 5, &generator);
    MatrixRows<float> g_wide = Random(out + 2, in + 9, &generator);
    const MatrixRows<float> g_before = g_wide;
    bf16::AddTransposedProduct(d_wide.middleCols(3, out), x_wide.middleCols(2, in), g_wide.block(1, 4, out, in));
    const MatrixRows<double> rd = Rounded(d_wide.middleCols(3, out)), rx = Rounded(x_wide.middleCols(2, in));
    const MatrixRows<double> want = rd.transpose() * rx + g_before.block(1, 4, out, in).cast<double>();
    const MatrixRows<double> scale =
        rd.cwiseAbs().transpose() * rx.cwiseAbs() + g_before.block(1, 4, out, in).cwiseAbs().cast<double>();
    EXPECT_LT(WorstError(g_wide.block(1, 4, out, in), want, scale), 1e-6) << rows << "x" << out << "x" << in;
    // Outside the block nothing changed.
    MatrixRows<float> outside = g_wide - g_before;
    outside.block(1, 4, out, in).setZero();
    EXPECT_EQ(outside.cwiseAbs().maxCoeff(), 0.0f);
  }
}

}  // namespace
}  // namespace grain
