#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <numeric>
#include <vector>

#include "planning/multinomial.hpp"
#include "stablerl/core/error.hpp"
#include "stats.hpp"

namespace stablerl::detail {
namespace {

// log of the Multinomial(n, p / sum(p)) probability of the counts x.
double log_pmf(const std::vector<std::uint32_t>& x, const std::vector<double>& p) {
  const double mass = std::accumulate(p.begin(), p.end(), 0.0);
  double n = 0, out = 0;
  for (std::size_t j = 0; j < x.size(); ++j) {
    n += x[j];
    out += -std::lgamma(x[j] + 1.0) + (x[j] ? x[j] * std::log(p[j] / mass) : 0.0);
  }
  return out + std::lgamma(n + 1);
}

// Pearson's statistic of `draws` count vectors against the exact multinomial law, over every
// vector of the support (they are few for small n and K), checked at the 1e-3 level.
void expect_multinomial(std::uint32_t n, const std::vector<double>& p, std::size_t draws,
                        std::uint64_t seed) {
  MultinomialCounts sampler(n);
  Rng rng(seed);
  std::map<std::vector<std::uint32_t>, double> seen;
  std::vector<std::uint32_t> hits(p.size());
  for (std::size_t i = 0; i < draws; ++i) {
    sampler.draw(p, rng, hits.data());
    ASSERT_EQ(std::accumulate(hits.begin(), hits.end(), 0u), n);
    for (std::size_t j = 0; j < p.size(); ++j) {
      if (p[j] == 0) ASSERT_EQ(hits[j], 0u) << "outcome " << j << " has no mass";
    }
    seen[hits] += 1;
  }
  // Every composition of n over the outcomes with mass.
  std::vector<std::size_t> support;
  for (std::size_t j = 0; j < p.size(); ++j) {
    if (p[j] > 0) support.push_back(j);
  }
  // Cells expected fewer than 5 times are pooled into one (Pearson's statistic is chi-square
  // only when every cell's expectation is not small).
  double chi2 = 0, total = 0, cells = 0, pooled_o = 0, pooled_e = 0;
  std::vector<std::uint32_t> x(p.size(), 0);
  std::function<void(std::size_t, std::uint32_t)> walk = [&](std::size_t i, std::uint32_t left) {
    if (i + 1 == support.size()) {
      x[support[i]] = left;
      const double prob = std::exp(log_pmf(x, p));
      const double expected = prob * static_cast<double>(draws);
      const auto it = seen.find(x);
      const double o = it == seen.end() ? 0.0 : it->second;
      total += prob;
      if (expected < 5) {
        pooled_o += o;
        pooled_e += expected;
        return;
      }
      chi2 += (o - expected) * (o - expected) / expected;
      cells += 1;
      return;
    }
    for (std::uint32_t k = 0; k <= left; ++k) {
      x[support[i]] = k;
      walk(i + 1, left - k);
    }
    x[support[i]] = 0;
  };
  walk(0, n);
  if (pooled_e > 0) {
    chi2 += (pooled_o - pooled_e) * (pooled_o - pooled_e) / pooled_e;
    cells += 1;
  }
  EXPECT_NEAR(total, 1.0, 1e-12);
  EXPECT_LT(chi2, stablerl::testing::chi_square_upper(cells - 1))
      << "n " << n << ", " << cells << " cells";
}

TEST(MultinomialCounts, DrawsTheMultinomialLaw) {
  // A zero outcome in the middle and at the end, a small mass, two outcomes (a binomial).
  expect_multinomial(4, {0.5, 0.0, 0.3, 0.2}, 200000, 1);
  expect_multinomial(6, {0.05, 0.6, 0.35, 0.0}, 200000, 2);
  expect_multinomial(9, {0.9, 0.1}, 100000, 3);
  expect_multinomial(3, {0.049, 0.021, 0.021, 0.009, 0.441, 0.189, 0.189, 0.081}, 200000, 4);
  // Probabilities that do not sum to one are normalised.
  expect_multinomial(5, {2.0, 1.0, 1.0}, 100000, 5);
  // Five outcomes of mass split 2 + 3 at the root of the tree, a zero among them.
  expect_multinomial(5, {0.1, 0.2, 0.0, 0.3, 0.15, 0.25}, 200000, 6);
}

TEST(MultinomialCounts, OneOutcomeOfMassTakesEveryDraw) {
  MultinomialCounts sampler(7);
  Rng rng(1);
  std::vector<std::uint32_t> hits(3, 99);
  sampler.draw(std::vector<double>{0.0, 0.4, 0.0}, rng, hits.data());
  EXPECT_EQ(hits, (std::vector<std::uint32_t>{0, 7, 0}));
}

// For n = 50 over eight outcomes (two_queue's) and n = 1024 (where (1 - q)^n is below 1e-300
// for the small q) the marginal means and variances are n p_j and n p_j (1 - p_j), within
// t standard errors over 40,000 draws (the variance's standard error from the fourth moment of
// a binomial, 1 - 6 p q + 3 n p q times n p q squared... bounded here by 2 (n p q)^2 / draws
// plus that term).
TEST(MultinomialCounts, MarginalsMatchTheBinomialsForManyDraws) {
  const std::vector<std::pair<std::uint32_t, std::vector<double>>> cases = {
      {50, {0.049, 0.021, 0.021, 0.009, 0.441, 0.189, 0.189, 0.081}},
      {1024, {0.0005, 0.4995, 0.25, 0.25}}};
  const std::size_t draws = 40000;
  const double t = stablerl::testing::t_multiplier(draws, 2 * 12);
  for (const auto& [n, p] : cases) {
    MultinomialCounts sampler(n);
    Rng rng(7);
    std::vector<double> sum(p.size(), 0), sq(p.size(), 0);
    std::vector<std::uint32_t> hits(p.size());
    for (std::size_t i = 0; i < draws; ++i) {
      sampler.draw(p, rng, hits.data());
      for (std::size_t j = 0; j < p.size(); ++j) {
        sum[j] += hits[j];
        sq[j] += static_cast<double>(hits[j]) * hits[j];
      }
    }
    for (std::size_t j = 0; j < p.size(); ++j) {
      const double d = static_cast<double>(draws), mean = sum[j] / d;
      const double var = (sq[j] - d * mean * mean) / (d - 1);
      const double np = n * p[j], v = np * (1 - p[j]);
      EXPECT_NEAR(mean, np, t * std::sqrt(v / d)) << "n " << n << " outcome " << j;
      // The sample variance's variance: (mu4 - v^2 (d - 3) / (d - 1)) / d, mu4 = v (1 + 3 (n - 2)
      // p q) for a binomial.
      const double q = 1 - p[j], mu4 = v * (1 + 3 * (n - 2.0) * p[j] * q);
      EXPECT_NEAR(var, v, t * std::sqrt((mu4 - v * v * (d - 3) / (d - 1)) / d))
          << "n " << n << " outcome " << j;
    }
  }
}

// More distinct distributions than the cache keeps: it starts over and the counts stay right.
TEST(MultinomialCounts, ManyDistributionsRestartTheCacheAndStayExact) {
  MultinomialCounts sampler(8);
  Rng rng(11);
  std::vector<std::uint32_t> hits(3);
  double first = 0;
  const std::size_t distributions = 3000, each = 20;
  for (std::size_t i = 0; i < distributions; ++i) {
    const double a = 0.25 + 1e-6 * static_cast<double>(i);
    const std::vector<double> p{a, 0.5 - a, 0.5};
    for (std::size_t r = 0; r < each; ++r) {
      sampler.draw(p, rng, hits.data());
      ASSERT_EQ(hits[0] + hits[1] + hits[2], 8u);
      first += hits[0];
    }
  }
  EXPECT_LE(sampler.bytes(), MultinomialCounts::kMaxBytes);
  EXPECT_GT(sampler.bytes(), 0.0);
  // Outcome 0 has mass 0.25 to 0.253: its mean count over the draws is 8 times their mean.
  const double d = static_cast<double>(distributions * each), pbar = 0.25 + 1.5e-3;
  EXPECT_NEAR(
      first / d, 8 * pbar,
      stablerl::testing::t_multiplier(distributions * each) * std::sqrt(8 * pbar * (1 - pbar) / d) +
          1e-3);
}

// Thirty distributions of eight outcomes at n = 200 need more tables together than the byte
// bound holds: the cache starts over, never holds more than the bound, and each distribution's
// counts keep their means (t standard errors over the draws).
TEST(MultinomialCounts, TheByteBoundRestartsTheCacheAndTheCountsStayExact) {
  const std::uint32_t n = 200;
  MultinomialCounts sampler(n);
  std::vector<std::vector<double>> dists;
  const std::size_t count = 30;
  for (std::size_t d = 0; d < count; ++d) {
    std::vector<double> p(8);
    for (std::size_t j = 0; j < 8; ++j) p[j] = 1.0 + static_cast<double>((j + 3 * d) % 8) + 0.1 * d;
    dists.push_back(p);
  }
  ASSERT_TRUE(sampler.worthwhile(8, 8));
  Rng rng(5);
  const std::size_t rounds = 2000;
  std::vector<std::vector<double>> sum(count, std::vector<double>(8, 0.0));
  std::vector<std::uint32_t> hits(8);
  for (std::size_t r = 0; r < rounds; ++r) {
    for (std::size_t d = 0; d < count; ++d) {
      sampler.draw(dists[d], rng, hits.data());
      for (std::size_t j = 0; j < 8; ++j) sum[d][j] += hits[j];
      ASSERT_LE(sampler.bytes(), MultinomialCounts::kMaxBytes);
    }
  }
  EXPECT_GT(sampler.resets(), 0u);
  const double t = stablerl::testing::t_multiplier(rounds, 8 * count);
  for (std::size_t d = 0; d < count; ++d) {
    const double mass = std::accumulate(dists[d].begin(), dists[d].end(), 0.0);
    for (std::size_t j = 0; j < 8; ++j) {
      const double p = dists[d][j] / mass, np = n * p;
      EXPECT_NEAR(sum[d][j] / rounds, np, t * std::sqrt(np * (1 - p) / rounds)) << d << " " << j;
    }
  }
  // Where one distribution's tables would not fit half the bound, the tree is not used.
  EXPECT_FALSE(MultinomialCounts(1024).worthwhile(40, 40));
}

TEST(MultinomialCounts, RefusesDrawCountsItCannotTabulate) {
  EXPECT_THROW(MultinomialCounts(0), stablerl::Error);
  EXPECT_THROW(MultinomialCounts(MultinomialCounts::kMaxDraws + 1), stablerl::Error);
}

}  // namespace
}  // namespace stablerl::detail
