#pragma once
// exp for the log-sum-exp of the Sinkhorn kernel, written so that the compiler vectorises
// it inside `#pragma omp simd` loops (libm's exp is a call it cannot vectorise).
#include <bit>
#include <cmath>
#include <cstdint>

namespace grain {

// exp(x) for x <= 0 with relative error below 6e-16 (tested against std::exp). Inputs below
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
  // exp(r) by its degree-10 Chebyshev interpolant on [-ln2/2, ln2/2] (coefficients
  // computed at 40 digits and rounded; error below 5e-16 relative with the rounding of
  // this evaluation).
  double p = 2.7626357241447223e-07;
  p = std::fma(p, r, 2.764018079620985e-06);
  p = std::fma(p, r, 2.4801504346997686e-05);
  p = std::fma(p, r, 0.00019841170270440067);
  p = std::fma(p, r, 0.0013888888932488599);
  p = std::fma(p, r, 0.008333333385667782);
  p = std::fma(p, r, 0.04166666666657314);
  p = std::fma(p, r, 0.16666666666554406);
  p = std::fma(p, r, 0.5000000000000006);
  p = std::fma(p, r, 1.0000000000000067);
  p = std::fma(p, r, 1.0);
  const int64_t exponent = std::bit_cast<int64_t>(shifted) - std::bit_cast<int64_t>(kShift);
  return p * std::bit_cast<double>((exponent + 1023) << 52);
}

}  // namespace grain
