#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "exact_dp.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/random_walk.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/sparse_sampling.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

TEST(SparseSampling, DepthOneIsTheMeanOfTheSampledRewards) {
  RandomWalk m({0.6, 0.8, 3});  // random rewards: the oracle must draw and average them
  const std::int64_t c = 7;
  SparseSamplingOracle oracle(m, {c, 1, 0.9, false});
  std::vector<double> s{3};
  Rng rng(42);
  const OracleEstimate& est = oracle.estimate(s, rng);
  // Replay the same stream: action 0's C samples, then action 1's.
  Rng replay(42);
  std::vector<double> next(c), rewards(c);
  for (std::size_t a = 0; a < 2; ++a) {
    m.sample(s, a, c, replay, next, rewards);
    double mean = 0;
    for (double r : rewards) mean += r;
    EXPECT_DOUBLE_EQ(est.q[a], mean / c);
  }
  EXPECT_EQ(est.samples, 2u * c);
  EXPECT_EQ(est.nodes, 1u);
}

TEST(SparseSampling, DeterministicModelEqualsExactDynamicProgramming) {
  RandomWalk m({1.0, 0.0, 0});  // p = 1: every action has one next state
  for (std::int64_t h : {1, 2, 5, 8}) {
    SparseSamplingOracle oracle(m, {3, h, 0.8, false});
    for (double x : {0.0, 2.0, 6.0}) {
      std::vector<double> s{x};
      Rng rng(1);
      auto q = oracle.estimate(s, rng).q;
      auto exact = testing::exact_q(m, s, static_cast<int>(h), 0.8);
      for (std::size_t a = 0; a < 2; ++a) EXPECT_NEAR(q[a], exact[a], 1e-12) << h << " " << x;
    }
  }
}

TEST(SparseSampling, SampleCountsMatchTheTreeSize) {
  auto m = builtin_models().create("two_queue");
  std::vector<double> s{2, 1};
  for (auto [c, h] : std::vector<std::pair<int, int>>{{1, 1}, {2, 3}, {3, 4}, {4, 5}}) {
    for (bool leaves : {false, true}) {
      SparseSamplingOracle oracle(*m, {c, h, 0.9, leaves});
      Rng rng(3);
      const auto& est = oracle.estimate(s, rng);
      double expected = 0, level = 1, nodes = 0;
      for (int k = 1; k <= h; ++k) {
        nodes += level;  // nodes expanded at depth k - 1
        level *= 2.0 * c;
        if (k < h || leaves) expected += level;
      }
      EXPECT_EQ(static_cast<double>(est.samples), expected) << c << "," << h << "," << leaves;
      EXPECT_EQ(static_cast<double>(est.samples), oracle.samples_per_call());
      EXPECT_EQ(static_cast<double>(est.nodes), nodes);
    }
  }
}

TEST(SparseSampling, SkippingTheLeafLevelGivesTheSameEstimateInDistribution) {
  // With a deterministic reward the skipped level contributes exactly R(s, a): at H = 1 the
  // two variants agree exactly, whatever was drawn.
  auto m = builtin_models().create("two_queue");
  std::vector<double> s{3, 0};
  SparseSamplingOracle skip(*m, {5, 1, 0.9, false}), draw(*m, {5, 1, 0.9, true});
  Rng r1(8), r2(8);
  EXPECT_EQ(skip.estimate(s, r1).q, draw.estimate(s, r2).q);
}

// Two-sample Kolmogorov-Smirnov distance between the empirical laws of a and b.
double ks_distance(std::vector<double> a, std::vector<double> b) {
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  double d = 0;
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const double x = std::min(a[i], b[j]);
    while (i < a.size() && a[i] == x) ++i;
    while (j < b.size() && b[j] == x) ++j;
    d = std::max(d, std::fabs(static_cast<double>(i) / static_cast<double>(a.size()) -
                              static_cast<double>(j) / static_cast<double>(b.size())));
  }
  return d;
}

TEST(SparseSampling, SkippingTheLeafLevelKeepsTheEstimatesLawAtDepthThree) {
  // At H > 1 the skipped draws shift the random stream, so estimates differ seed by seed; their
  // law must not. 600 independent calls of each: the two-sample KS distance stays below its
  // 0.1% critical value 1.95 sqrt(2 / n) (conservative for these discrete laws), and the means
  // agree within 3.3 standard errors of their difference, for both oracles.
  auto m = builtin_models().create("two_queue");
  const std::vector<double> s{2, 1};
  const std::size_t n = 600;
  auto laws = [&](Oracle& skip, Oracle& draw) {
    std::vector<double> a, b;
    for (std::size_t i = 0; i < n; ++i) {
      Rng r1(1, i, 0, Task::kPlanning), r2(2, i, 0, Task::kPlanning);
      a.push_back(skip.estimate(s, r1).q[0]);
      b.push_back(draw.estimate(s, r2).q[0]);
    }
    return std::make_pair(a, b);
  };
  SparseSamplingOracle vskip(*m, {3, 3, 0.9, false}), vdraw(*m, {3, 3, 0.9, true});
  GridOracle gskip(*m, {3, 4, 0.9, 1.0, false, false}), gdraw(*m, {3, 4, 0.9, 1.0, true, false});
  for (auto [skip, draw] : {std::pair<Oracle*, Oracle*>{&vskip, &vdraw}, {&gskip, &gdraw}}) {
    auto [a, b] = laws(*skip, *draw);
    EXPECT_LT(ks_distance(a, b), 1.95 * std::sqrt(2.0 / n)) << skip->kind();
    double ma = 0, mb = 0, va = 0, vb = 0;
    for (std::size_t i = 0; i < n; ++i) ma += a[i] / n, mb += b[i] / n;
    for (std::size_t i = 0; i < n; ++i) va += (a[i] - ma) * (a[i] - ma) / (n - 1);
    for (std::size_t i = 0; i < n; ++i) vb += (b[i] - mb) * (b[i] - mb) / (n - 1);
    EXPECT_NEAR(ma, mb, 3.3 * std::sqrt((va + vb) / n)) << skip->kind();
    EXPECT_GT(va, 0) << "the estimates vary: the test compares laws, not constants";
  }
}

TEST(SparseSampling, SameStreamSameEstimate) {
  auto m = builtin_models().create("two_queue");
  SparseSamplingOracle a(*m, {3, 4, 0.9, false}), b(*m, {3, 4, 0.9, false});
  std::vector<double> s{4, 2};
  Rng r1(5, 1, 2, Task::kPlanning), r2(5, 1, 2, Task::kPlanning), r3(6, 1, 2, Task::kPlanning);
  auto q1 = a.estimate(s, r1).q;
  EXPECT_EQ(q1, b.estimate(s, r2).q);
  EXPECT_NE(q1, b.estimate(s, r3).q);
}

TEST(SparseSampling, BadParametersNameTheirField) {
  auto m = builtin_models().create("two_queue");
  auto field_of = [&](SparseSamplingConfig c) {
    try {
      SparseSamplingOracle o(*m, c);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("no error");
  };
  EXPECT_EQ(field_of({0, 3, 0.9, false}), "C");
  EXPECT_EQ(field_of({3, 0, 0.9, false}), "H");
  EXPECT_EQ(field_of({3, 3, 1.0, false}), "gamma");
  EXPECT_EQ(field_of({3, 3, std::nan(""), false}), "gamma");
}

struct LawVariant {
  const char* name;
  bool crn, parallel, leaf, draw_leaves;
};

// The oracle with `other` set on its config against the sample path under the same settings:
// on two_queue and three networks, for each variant, the Q estimates of every action agree in
// mean (two-sample t-test with df n - 1, conservative for Welch's) and in variance (the log
// ratio of the sample variances against its standard error from each sample's fourth moment),
// with a Bonferroni correction over every cell, and every call draws as many samples and
// expands as many nodes.
void expect_the_law_of_model_samples(const std::function<void(SparseSamplingConfig&)>& other,
                                     const std::vector<LawVariant>& variants) {
  const std::vector<std::pair<std::string, std::vector<double>>> cases = {
      {"two_queue", {2, 1}},
      {"lu_kumar", {3, 1, 2, 4}},
      {"criss_cross_ih", {4, 2, 3}},
      {"n_model_harrison", {6, 3}}};
  const std::vector<std::int64_t> widths = {4, 16};
  const std::size_t seeds = 100;
  std::size_t cells = 0;
  for (const auto& c : cases) cells += builtin_models().create(c.first)->num_actions();
  const double t =
      stablerl::testing::t_multiplier(seeds, 2 * cells * variants.size() * widths.size());
  struct Moments {
    double mean = 0, var = 0, log_var_se = 0;
  };
  const auto moments = [&](const std::vector<double>& x) {
    Moments m;
    const double n = static_cast<double>(x.size());
    for (double y : x) m.mean += y / n;
    double m4 = 0;
    for (double y : x) {
      m.var += (y - m.mean) * (y - m.mean) / (n - 1);
      m4 += std::pow(y - m.mean, 4) / n;
    }
    // Var(s^2) ~ (m4 - s^4) / n, so log s^2 has standard error sqrt(m4 / s^4 - 1) / sqrt(n).
    if (m.var > 0) m.log_var_se = std::sqrt(std::max(0.0, m4 / (m.var * m.var) - 1) / n);
    return m;
  };
  std::size_t varied = 0;
  for (const auto& [name, root] : cases) {
    auto m = builtin_models().create(name);
    const std::size_t actions = m->num_actions();
    for (const LawVariant& v : variants) {
      for (const std::int64_t width : widths) {
        SparseSamplingConfig cfg;
        cfg.width = width;
        cfg.depth = v.leaf ? 2 : 3;
        cfg.crn = v.crn;
        cfg.parallel = v.parallel;
        cfg.draw_leaves = v.draw_leaves;
        if (v.leaf) {
          cfg.leaf =
              std::make_shared<RolloutLeaf>(*m, make_base_policy(*m, "maxweight"), 5, 1, cfg.gamma);
        }
        SparseSamplingOracle sampled(*m, cfg);
        other(cfg);
        SparseSamplingOracle drawn(*m, cfg);
        std::vector<std::vector<double>> qs(actions), qc(actions);
        for (std::size_t seed = 0; seed < seeds; ++seed) {
          Rng r1(seed, 1, 0, Task::kPlanning), r2(seed, 2, 0, Task::kPlanning);
          const OracleEstimate& a = sampled.estimate(root, r1);
          for (std::size_t i = 0; i < actions; ++i) qs[i].push_back(a.q[i]);
          const std::uint64_t samples = a.samples, nodes = a.nodes;
          const OracleEstimate& b = drawn.estimate(root, r2);
          for (std::size_t i = 0; i < actions; ++i) qc[i].push_back(b.q[i]);
          ASSERT_EQ(b.samples, samples) << name << " " << v.name;
          ASSERT_EQ(b.nodes, nodes) << name << " " << v.name;
        }
        for (std::size_t i = 0; i < actions; ++i) {
          const Moments ms = moments(qs[i]), mc = moments(qc[i]);
          const std::string cell = std::string(name) + " " + v.name +
                                   " C = " + std::to_string(width) + " " + m->action_name(i);
          EXPECT_LE(std::fabs(ms.mean - mc.mean),
                    t * std::sqrt((ms.var + mc.var) / static_cast<double>(seeds)) + 1e-12)
              << cell << ": samples " << ms.mean << ", other " << mc.mean;
          if (ms.var > 0 && mc.var > 0) {
            ++varied;
            EXPECT_LE(std::fabs(std::log(ms.var / mc.var)),
                      t * std::hypot(ms.log_var_se, mc.log_var_se))
                << cell << ": variance samples " << ms.var << ", other " << mc.var;
          }
        }
      }
    }
  }
  EXPECT_GT(varied, cells * variants.size()) << "the estimates vary: the test compares laws";
}

// Outcome counts draw the same multinomial as C model samples and expand every draw of an
// outcome as a child of its own: alone, with common random numbers, the parallel root, a
// rollout leaf, crn with either, and the leaf level drawn. C = 4 draws the counts one uniform
// per sample, C = 16 mostly through the tree of binomials.
TEST(SparseSampling, OutcomeCountsAgreeWithModelSamplesInDistribution) {
  expect_the_law_of_model_samples([](SparseSamplingConfig& c) { c.counts = true; },
                                  {{"counts", false, false, false, false},
                                   {"crn", true, false, false, false},
                                   {"parallel", false, true, false, false},
                                   {"rollout leaf", false, false, true, false},
                                   {"crn parallel", true, true, false, false},
                                   {"crn rollout leaf", true, false, true, false},
                                   {"drawn leaves", false, false, false, true}});
}

// One uniform per sample (Model::sample_one_uniform: two_queue's tabulated outcomes, the
// networks' transitions) draws the law of the model's own samples: alone, and with common
// random numbers on the parallel root.
TEST(SparseSampling, OneUniformPerSampleAgreesWithModelSamplesInDistribution) {
  expect_the_law_of_model_samples(
      [](SparseSamplingConfig& c) { c.one_uniform = true; },
      {{"one uniform", false, false, false, false}, {"crn parallel", true, true, false, false}});
}

TEST(SparseSampling, OutcomeCountsNeedExplicitTransitions) {
  auto m = builtin_models().create("workload");
  SparseSamplingConfig cfg;
  cfg.counts = true;
  try {
    SparseSamplingOracle oracle(*m, cfg);
    FAIL() << "a model without explicit transitions was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "counts");
    EXPECT_NE(std::string(e.what()).find("explicit transitions"), std::string::npos) << e.what();
  }
}

TEST(SparseSampling, OneUniformNeedsExplicitTransitionsAndNotCounts) {
  const auto refusal = [](const char* model, bool counts) {
    auto m = builtin_models().create(model);
    SparseSamplingConfig cfg;
    cfg.one_uniform = true;
    cfg.counts = counts;
    try {
      SparseSamplingOracle oracle(*m, cfg);
    } catch (const Error& e) {
      return e.field() + ": " + e.what();
    }
    return std::string();
  };
  EXPECT_EQ(refusal("two_queue", false), "");
  const std::string none = refusal("workload", false);
  EXPECT_NE(none.find("one_uniform: "), std::string::npos) << none;
  EXPECT_NE(none.find("no explicit transitions"), std::string::npos) << none;
  const std::string both = refusal("two_queue", true);
  EXPECT_NE(both.find("one_uniform: "), std::string::npos) << both;
  EXPECT_NE(both.find("counts=true"), std::string::npos) << both;
  // Twelve queues list 2^13 outcomes per call of the default draws: refused like counts.
  auto wide = builtin_models().create(
      "single_server", {{"lambda", "0.01,0.01,0.01,0.01,0.01,0.01,0.01,0.01,0.01,0.01,0.01,0.01"},
                        {"mu", "0.9,0.9,0.9,0.9,0.9,0.9,0.9,0.9,0.9,0.9,0.9,0.9"}});
  SparseSamplingConfig cfg;
  cfg.width = 2;
  cfg.depth = 2;
  cfg.one_uniform = true;
  SparseSamplingOracle oracle(*wide, cfg);
  Rng rng(1);
  try {
    oracle.estimate(std::vector<double>(12, 1.0), rng);
    FAIL() << "8192 outcomes per call were drawn";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "one_uniform");
    EXPECT_NE(std::string(e.what()).find("8192"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stablerl
