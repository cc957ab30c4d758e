#pragma once
// exp for the log-sum-exp of the Sinkhorn kernel, written so that the compiler vectorises
// it inside `#pragma omp simd` loops (libm's exp is a call it cannot vectorise).
#include <bit>
#include <cmath>
#include <cstdint>

namespace grain {

// exp(x) for x <= 0 with relative error below 4e-16 (tested against std::exp). Inputs below
// -700 return exp(-700) ~ 1e-304 instead of a denormal or zero: every caller adds the
// results to a sum that holds at least 1, where such terms do not count.
inline double ExpNonPositive(double x) {
  x = x < -700.0 ? -700.0 : x;
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2High = 6.93147180369123816490e-01;  // ln 2 split for exact n ln 2
  constexpr double kLn2Low = 1.90821492927058770002e-10;
  constexpr double kShift = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to integer
  // x = n ln2 + r, |r| <= ln2 / 2; exp(x) = 2^n exp(r).
  const double shifted = std::fma(x, kLog2e, kShift);
  const double n = shifted - kShift;
  const double r = std::fma(-n, kLn2Low, std::fma(-n, kLn2High, x));
  // Taylor series of exp(r) to degree 12: truncation below 2e-16 relative on |r| <= ln2/2.
  double p = 1.0 / 479001600.0;
  p = std::fma(p, r, 1.0 / 39916800.0);
  p = std::fma(p, r, 1.0 / 3628800.0);
  p = std::fma(p, r, 1.0 / 362880.0);
  p = std::fma(p, r, 1.0 / 40320.0);
  p = std::fma(p, r, 1.0 / 5040.0);
  p = std::fma(p, r, 1.0 / 720.0);
  p = std::fma(p, r, 1.0 / 120.0);
  p = std::fma(p, r, 1.0 / 24.0);
  p = std::fma(p, r, 1.0 / 6.0);
  p = std::fma(p, r, 0.5);
  p = std::fma(p, r, 1.0);
  p = std::fma(p, r, 1.0);
  const int64_t exponent = std::bit_cast<int64_t>(shifted) - std::bit_cast<int64_t>(kShift);
  return p * std::bit_cast<double>((exponent + 1023) << 52);
}

}  // namespace grain
