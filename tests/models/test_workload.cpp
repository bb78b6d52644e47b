// The workload model's arrivals: W_k ~ Uniform[0, 2 m_k], checked by support, mean, variance
// and the upper end of the support, so that a wrong law (Uniform[0, m_k], say) fails.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace {

TEST(Workload, ArrivalsAreUniformOnZeroToTwiceTheirMean) {
  auto m = builtin_models().create("workload", {{"mean", "0.3,0.15"}});
  const std::size_t n = 200000;
  const std::vector<double> s{5.0, 0.5};
  std::vector<double> next(2 * n), rewards(n);
  Rng rng(11);
  m->sample(s, 0, n, rng, next, rewards);  // serve queue 1: it loses exactly 1 unit of work
  const double mean[2] = {0.3, 0.15};
  for (std::size_t k = 0; k < 2; ++k) {
    const double base = k == 0 ? 4.0 : 0.5;
    double sum = 0, sum_sq = 0, top = 0;
    std::size_t high = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double w = next[2 * i + k] - base;
      ASSERT_GE(w, 0.0);
      ASSERT_LE(w, 2 * mean[k]);
      sum += w;
      sum_sq += w * w;
      top = std::max(top, w);
      high += w > 1.9 * mean[k];
    }
    const double nn = static_cast<double>(n), avg = sum / nn, var = sum_sq / nn - avg * avg;
    // Uniform[0, 2m]: mean m, variance m^2 / 3 (so sd of the mean m / sqrt(3 n)), and a 5% mass
    // above 1.9 m; Uniform[0, m] would put the mean at m / 2 and nothing above m.
    EXPECT_NEAR(avg, mean[k], 5 * mean[k] / std::sqrt(3 * nn)) << k;
    // The sample variance of a uniform has variance (m^4)(4/45)/n; 5 of its sds.
    EXPECT_NEAR(var, mean[k] * mean[k] / 3, 5 * mean[k] * mean[k] * std::sqrt(4.0 / 45 / nn)) << k;
    EXPECT_NEAR(static_cast<double>(high) / nn, 0.05, 5 * std::sqrt(0.05 * 0.95 / nn)) << k;
    EXPECT_GT(top, 1.999 * mean[k]) << k;
  }
}

}  // namespace
}  // namespace stablerl
