#include "reports/statistics.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "common/error.h"

namespace grain::stats {
namespace {

// Rank sum of x among x and y (ties at their mid-rank) and the tie term sum(t^3 - t).
struct Ranks {
  double x_sum = 0, tie_term = 0;
};

Ranks RankSum(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<std::pair<double, bool>> all;  // value, from x
  all.reserve(x.size() + y.size());
  for (double v : x) all.emplace_back(v, true);
  for (double v : y) all.emplace_back(v, false);
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Ranks r;
  for (size_t i = 0; i < all.size();) {
    size_t j = i;
    while (j < all.size() && all[j].first == all[i].first) ++j;
    const double rank = 0.5 * static_cast<double>(i + 1 + j);  // mean of ranks i + 1 .. j
    const double t = static_cast<double>(j - i);
    r.tie_term += t * t * t - t;
    for (size_t k = i; k < j; ++k) {
      if (all[k].second) r.x_sum += rank;
    }
    i = j;
  }
  return r;
}

// The number of ways of each U in 0 .. m n when m and n values are ordered at random: the
// coefficients of the Gaussian binomial [m + n choose m](q), as prod_{i <= m} (1 - q^(n+i)) /
// (1 - q^i), in exact integers.
std::vector<__int128> UCounts(int m, int n) {
  std::vector<__int128> c(static_cast<size_t>(m) * n + m + 1, 0);  // room for the products before each division
  c[0] = 1;
  size_t degree = 0;
  for (int i = 1; i <= m; ++i) {
    const size_t a = static_cast<size_t>(n + i);
    for (size_t k = degree + 1; k-- > 0;) c[k + a] -= c[k];  // times (1 - q^a)
    degree += a;
    for (size_t k = static_cast<size_t>(i); k <= degree; ++k) c[k] += c[k - i];  // over (1 - q^i)
    degree -= static_cast<size_t>(i);
  }
  return c;
}

// Whether the counts fit in the integers UCounts uses: C(m + n, m) below 2^120.
bool ExactFits(int m, int n) {
  const double log2_total = (std::lgamma(m + n + 1.0) - std::lgamma(m + 1.0) - std::lgamma(n + 1.0)) / std::log(2.0);
  return log2_total < 120;
}

}  // namespace

double Median(std::vector<double> values) {
  GRAIN_CHECK(!values.empty());
  const size_t half = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + half, values.end());
  const double upper = values[half];
  if (values.size() % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + half));
}

UTest MannWhitneyU(const std::vector<double>& x, const std::vector<double>& y, UMethod method) {
  GRAIN_CHECK(!x.empty() && !y.empty());
  for (const std::vector<double>* s : {&x, &y}) {
    for (double v : *s) GRAIN_CHECK(std::isfinite(v));
  }
  const double n1 = static_cast<double>(x.size()), n2 = static_cast<double>(y.size());
  const Ranks ranks = RankSum(x, y);
  UTest t;
  t.u = ranks.x_sum - n1 * (n1 + 1) / 2;
  const double u = std::max(t.u, n1 * n2 - t.u);  // the larger of U1 and U2, as scipy's two-sided test
  const int m = static_cast<int>(std::min(x.size(), y.size())), n = static_cast<int>(std::max(x.size(), y.size()));
  if (method == UMethod::kAuto) {
    method = (n1 > 8 && n2 > 8) || ranks.tie_term > 0 || !ExactFits(m, n) ? UMethod::kAsymptotic : UMethod::kExact;
  }
  if (method == UMethod::kExact) {
    GRAIN_CHECK(ranks.tie_term == 0 && ExactFits(m, n));
    const std::vector<__int128> counts = UCounts(m, n);
    __int128 total = 0, upper = 0;
    for (size_t k = 0; k < counts.size(); ++k) {
      total += counts[k];
      if (static_cast<double>(k) >= u - 1e-9) upper += counts[k];
    }
    t.p = std::min(1.0, 2 * static_cast<double>(upper) / static_cast<double>(total));
    t.smallest_p = std::min(1.0, 2 / static_cast<double>(total));  // only U = m n is as extreme
    t.exact = true;
    return t;
  }
  const double mu = n1 * n2 / 2, total = n1 + n2;
  const double s = std::sqrt(n1 * n2 / 12 * ((total + 1) - ranks.tie_term / (total * (total - 1))));
  if (!(s > 0)) return t;  // every value tied: nothing tells the samples apart, p = 1
  // 2 x the normal's survival at z, at the observed U and at the most extreme one.
  const auto p_at = [&](double extreme) {
    return std::clamp(std::erfc((extreme - mu - 0.5) / s / std::sqrt(2.0)), 0.0, 1.0);
  };
  t.p = p_at(u);
  t.smallest_p = p_at(n1 * n2);
  return t;
}

Interval BootstrapRelativeChange(const std::vector<double>& base, const std::vector<double>& now, int resamples,
                                 double level, uint64_t seed) {
  GRAIN_CHECK(!base.empty() && !now.empty() && resamples >= 1 && level > 0 && level < 1);
  GRAIN_CHECK(*std::min_element(base.begin(), base.end()) > 0);
  std::mt19937_64 generator(seed);
  std::uniform_int_distribution<size_t> pick_base(0, base.size() - 1), pick_now(0, now.size() - 1);
  std::vector<double> changes(static_cast<size_t>(resamples)), a(base.size()), b(now.size());
  for (double& change : changes) {
    for (double& v : a) v = base[pick_base(generator)];
    for (double& v : b) v = now[pick_now(generator)];
    change = Median(b) / Median(a) - 1;
  }
  std::sort(changes.begin(), changes.end());
  // numpy's default (linear) quantile.
  const auto quantile = [&changes](double q) {
    const double position = q * static_cast<double>(changes.size() - 1);
    const size_t below = static_cast<size_t>(std::floor(position));
    const size_t above = std::min(below + 1, changes.size() - 1);
    return changes[below] + (position - static_cast<double>(below)) * (changes[above] - changes[below]);
  };
  return {quantile((1 - level) / 2), quantile((1 + level) / 2)};
}

}  // namespace grain::stats
