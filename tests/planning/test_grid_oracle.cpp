#include <fmt/format.h>
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <array>
#include <atomic>
#include <cmath>
#include <functional>
#include <set>

#include "models/forwarding_model.hpp"
#include "planning/multinomial.hpp"
#include "planning/outcome_counts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/sparse_sampling.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

// A scripted model: from s under action a the i-th of C samples is s + step[a][i % 2], whatever
// the random stream, so that the oracle's values can be written down by hand.
class Scripted final : public Model {
 public:
  using Steps = std::array<std::array<double, 2>, 2>;
  explicit Scripted(Steps step = {{{0.0, 1.0}, {-1.0, 1.0}}}) : step_(step) {}
  std::string name() const override { return "scripted"; }
  ParamMap params() const override { return {}; }
  std::size_t dim() const override { return 1; }
  std::size_t num_actions() const override { return 2; }
  std::string action_name(std::size_t a) const override { return a ? "b" : "a"; }
  RewardBounds reward_bounds() const override { return {0, 2}; }
  void sample(State s, std::size_t a, std::size_t n, Rng&, std::span<double> next,
              std::span<double> rewards) const override {
    for (std::size_t i = 0; i < n; ++i) {
      next[i] = s[0] + step_[a][i % 2];
      rewards[i] = reward(s, a);
    }
    ++calls;
  }
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override {
    return 1.0 / (1.0 + s[0] * s[0]) + 0.1 * a;
  }
  const Steps& steps() const { return step_; }
  mutable std::atomic<int> calls = 0;  // atomic: the parallel oracle samples on two threads

 private:
  Steps step_;
};

TEST(GridOracle, HandBuiltExampleFollowsTheBackupEquation) {
  Scripted m;
  const double g = 0.8;
  GridOracle oracle(m, {2, 4, g, 1.0, false, false});
  std::vector<double> root{1.5};
  Rng rng(1);
  const OracleEstimate& est = oracle.estimate(root, rng);

  auto R = [&](double x, int a) { return 1.0 / (1.0 + x * x) + 0.1 * a; };
  auto snap = [](double x) { return std::floor(x + 0.5); };  // eps = 1, ties up
  // eq. mco.1 by recursion over the (unshared) tree: level 3 = H - 1 has V = max_a R.
  std::function<double(double, int)> V = [&](double x, int h) -> double {
    if (h == 3) return std::max(R(x, 0), R(x, 1));
    double best = -1e9;
    const double steps[2][2] = {{0.0, 1.0}, {-1.0, 1.0}};
    for (int a = 0; a < 2; ++a) {
      double q =
          R(x, a) + g * 0.5 * (V(snap(x + steps[a][0]), h + 1) + V(snap(x + steps[a][1]), h + 1));
      best = std::max(best, q);
    }
    return best;
  };
  // Root 1.5: action a gives 1.5 -> 2 and 2.5 -> 3 (ties up); action b gives 0.5 -> 1, 2.5 -> 3.
  double q0 = R(1.5, 0) + g * 0.5 * (V(2, 1) + V(3, 1));
  double q1 = R(1.5, 1) + g * 0.5 * (V(1, 1) + V(3, 1));
  EXPECT_NEAR(est.q[0], q0, 1e-14);
  EXPECT_NEAR(est.q[1], q1, 1e-14);
  // Levels: 1 = {1, 2, 3}; 2 = {0..4}; 3 = {-1..5}. Nodes of levels 1 and 2 are expanded
  // (level 3 = H - 1 only needs R), each grid state once: {0..4} are 5 states, 2 x 2 samples.
  EXPECT_EQ(est.nodes_per_level, (std::vector<std::uint64_t>{1, 3, 5, 7}));
  EXPECT_EQ(est.distinct_states, 7u);  // {-1, ..., 5}
  EXPECT_EQ(est.samples, 4u + 5u * 4u);
  EXPECT_EQ(m.calls, 2 + 5 * 2);
}

// Levels nest (each within the next) from level 2 with a step of 0, from level 3 with steps
// {-1, 1, 2}, and never with steps of odd parity or with a drift: the oracle walks only the new
// states' children once the levels nest, and the levels, distinct states, samples and values
// must still be those of the backup equation, which the test computes by brute force, for the
// sequential and the parallel oracle (the scripted samples ignore the stream).
TEST(GridOracle, LevelsFollowTheBackupWhetherOrNotTheyNest) {
  const std::vector<Scripted::Steps> tables = {{{{0.0, 1.0}, {-1.0, 1.0}}},
                                               {{{1.0, -1.0}, {2.0, 2.0}}},
                                               {{{-1.0, 1.0}, {1.0, -1.0}}},
                                               {{{2.0, 2.0}, {-1.0, -1.0}}}};
  const double g = 0.8, root = 1.5;
  const int depth = 7;
  auto snap = [](double x) { return std::floor(x + 0.5); };
  for (const Scripted::Steps& step : tables) {
    for (int variant = 0; variant < 4; ++variant) {
      const bool draw_leaves = variant % 2 == 1, parallel = variant >= 2;
      Scripted m(step);
      GridOracleConfig cfg{2, depth, g, 1.0, draw_leaves, false};
      cfg.parallel = parallel;
      GridOracle oracle(m, cfg);
      Rng rng(1);
      const OracleEstimate& est = oracle.estimate(std::vector<double>{root}, rng);
      std::vector<std::set<double>> level(depth);
      for (const auto& row : step) {
        for (double d : row) level[1].insert(snap(root + d));
      }
      for (int h = 1; h + 1 < depth; ++h) {
        for (double x : level[h]) {
          for (const auto& row : step) {
            for (double d : row) level[h + 1].insert(x + d);
          }
        }
      }
      std::set<double> all, expanded;
      std::vector<std::uint64_t> sizes{1};
      for (int h = 1; h < depth; ++h) {
        sizes.push_back(level[h].size());
        all.insert(level[h].begin(), level[h].end());
        if (h + 1 < depth || draw_leaves) expanded.insert(level[h].begin(), level[h].end());
      }
      const std::string what =
          fmt::format("steps {},{} {},{} draw_leaves {} parallel {}", step[0][0], step[0][1],
                      step[1][0], step[1][1], draw_leaves, parallel);
      EXPECT_EQ(est.nodes_per_level, sizes) << what;
      EXPECT_EQ(est.distinct_states, all.size()) << what;
      EXPECT_EQ(est.samples, 4u * (1 + expanded.size())) << what;
      std::function<double(double, int)> V = [&](double x, int h) -> double {
        double best = -1e9;
        for (std::size_t a = 0; a < 2; ++a) {
          double q = m.reward(std::vector<double>{x}, a);
          if (h + 1 < depth) q += g * 0.5 * (V(x + step[a][0], h + 1) + V(x + step[a][1], h + 1));
          best = std::max(best, q);
        }
        return best;
      };
      for (std::size_t a = 0; a < 2; ++a) {
        const double q = m.reward(std::vector<double>{root}, a) +
                         g * 0.5 * (V(snap(root + step[a][0]), 1) + V(snap(root + step[a][1]), 1));
        EXPECT_NEAR(est.q[a], q, 1e-14) << what << " action " << a;
      }
    }
  }
}

TEST(GridOracle, SnappingTiesNegativeCoordinatesAndDimensions) {
  std::int64_t k[4];
  auto snap1 = [&](double x, double eps) {
    std::vector<double> s{x};
    snap_to_grid(s, eps, k);
    return k[0];
  };
  EXPECT_EQ(snap1(0.5, 1), 1);   // ties round up
  EXPECT_EQ(snap1(-0.5, 1), 0);  // up means toward +infinity
  EXPECT_EQ(snap1(-1.5, 1), -1);
  EXPECT_EQ(snap1(-2.3, 1), -2);
  EXPECT_EQ(snap1(-2.7, 1), -3);
  EXPECT_EQ(snap1(7.0, 1), 7);  // integers are fixed points at eps = 1
  EXPECT_EQ(snap1(0.37, 0.25), 1);
  EXPECT_EQ(snap1(-0.37, 0.25), -1);
  for (std::size_t d = 1; d <= 4; ++d) {
    std::vector<double> s(d);
    for (std::size_t i = 0; i < d; ++i) s[i] = -3.2 + 2.1 * static_cast<double>(i);
    snap_to_grid(s, 0.5, k);
    for (std::size_t i = 0; i < d; ++i) {
      // The nearest grid point: within eps / 2 in every coordinate.
      EXPECT_LE(std::fabs(static_cast<double>(k[i]) * 0.5 - s[i]), 0.25 + 1e-12);
    }
  }
  EXPECT_THROW(snap1(std::nan(""), 1), Error);
  EXPECT_THROW(snap1(1e300, 1e-300), Error);
}

TEST(GridOracle, BadParametersNameTheirField) {
  auto m = builtin_models().create("two_queue");
  auto field_of = [&](GridOracleConfig c) {
    try {
      GridOracle o(*m, c);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("no error");
  };
  EXPECT_EQ(field_of({50, 30, 0.9, 0.0}), "eps");
  EXPECT_EQ(field_of({50, 30, 0.9, -1.0}), "eps");
  EXPECT_EQ(field_of({50, 30, 0.9, std::nan("")}), "eps");
  EXPECT_EQ(field_of({0, 30, 0.9, 1.0}), "C");
  EXPECT_EQ(field_of({50, 0, 0.9, 1.0}), "H");
  EXPECT_EQ(field_of({50, 30, 1.0, 1.0}), "gamma");
}

TEST(GridOracle, WithoutCollisionsItDrawsExactlyTheVanillaCount) {
  // Continuous work arrivals and a grid far finer than their spread: no two samples share a
  // grid point (probability 0 up to rounding), so nothing is reused.
  auto m = builtin_models().create("workload", {{"init", "2.5,1.25"}});
  std::vector<double> s{2.5, 1.25};
  for (auto [c, h] : std::vector<std::pair<int, int>>{{3, 4}, {2, 6}}) {
    GridOracle grid(*m, {c, h, 0.9, 1e-9, false, false});
    SparseSamplingOracle vanilla(*m, {c, h, 0.9, false});
    Rng r1(4), r2(4);
    const auto& g = grid.estimate(s, r1);
    EXPECT_EQ(g.samples, vanilla.estimate(s, r2).samples);
    EXPECT_EQ(static_cast<double>(g.samples), vanilla.samples_per_call());
    EXPECT_LE(static_cast<double>(g.samples), grid.samples_per_call());
  }
}

TEST(GridOracle, SampleCountGrowsPolynomiallyInTheHorizon) {
  // On two_queue (d = 2) the states within H steps number O(H^2), so with reuse the samples
  // per call grow like H^2; the vanilla oracle's grow by the factor |A| C per level.
  auto m = builtin_models().create("two_queue");
  std::vector<double> s{3, 2};
  const std::vector<int> horizons{5, 10, 20, 30, 40};
  std::vector<double> x, y;
  for (int h : horizons) {
    GridOracle grid(*m, {20, h, 0.9, 1.0, false, false});
    Rng rng(7);
    const auto& est = grid.estimate(s, rng);
    EXPECT_LE(static_cast<double>(est.samples), grid.samples_per_call());
    x.push_back(std::log(h));
    y.push_back(std::log(static_cast<double>(est.samples)));
  }
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    mx += x[i] / x.size();
    my += y[i] / y.size();
  }
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  const double slope = sxy / sxx;
  EXPECT_LE(slope, 3.0) << "d + 1 = 3";
  EXPECT_GE(slope, 1.0) << "the reachable set does grow with H";
  for (int h : {3, 4, 5}) {
    SparseSamplingOracle a(*m, {20, h, 0.9, false}), b(*m, {20, h + 1, 0.9, false});
    EXPECT_DOUBLE_EQ(b.samples_per_call() - a.samples_per_call(), std::pow(40.0, h));
  }
}

struct MeanVar {
  double mean = 0, var = 0;
};

MeanVar mean_var(const std::vector<double>& x) {
  MeanVar m;
  for (double v : x) m.mean += v / static_cast<double>(x.size());
  for (double v : x) m.var += (v - m.mean) * (v - m.mean) / static_cast<double>(x.size() - 1);
  return m;
}

// Bit 0 of the parameter: outcome counts; bit 1: the parallel oracle. Each must meet the same
// truth as the sequential per-sample path.
class GridAgainstValueIteration : public ::testing::TestWithParam<int> {};

TEST_P(GridAgainstValueIteration, OnTwoQueue) {
  auto m = builtin_models().create("two_queue");
  auto box = truncate(*m, 60);
  const int seeds = 6, h = 50;
  ValueIterationSolution exact = solve_discounted(*box, {0.9, 60});
  ValueIterationSolution finite = solve_discounted(*box, {0.9, 60, 0, 1, h});
  const double bound = std::pow(0.9, h) / (1 - 0.9);  // gamma^H V_max, R in [0, 1]
  GridOracleConfig cfg{200, h, 0.9, 1.0, false, false};
  GridOracle sampled(*m, cfg);
  cfg.counts = (GetParam() & 1) != 0;
  cfg.parallel = (GetParam() & 2) != 0;
  GridOracle grid(*m, cfg);
  int clear = 0;
  // 4 states x 2 actions, df 5, each cell tested on both sides and for the gap.
  const double t = testing::t_multiplier(seeds, 24);
  for (const std::vector<double>& s :
       std::vector<std::vector<double>>{{0, 0}, {3, 0}, {0, 5}, {6, 2}}) {
    std::vector<std::vector<double>> q(2), base(2);
    for (int seed = 0; seed < seeds; ++seed) {
      Rng rng(seed, 0, 0, Task::kPlanning), other(seed, 1, 0, Task::kPlanning);
      const auto& est = grid.estimate(s, rng);
      for (std::size_t a = 0; a < 2; ++a) q[a].push_back(est.q[a]);
      if (GetParam() == 0) continue;
      const auto& b = sampled.estimate(s, other);
      for (std::size_t a = 0; a < 2; ++a) base[a].push_back(b.q[a]);
    }
    for (std::size_t a = 0; a < 2; ++a) {
      const MeanVar e = mean_var(q[a]);
      const double se = std::sqrt(e.var / seeds);
      // The max over noisy estimates biases the oracle only upward (Jensen), so its mean never
      // falls significantly below the exact H-step values. Above them it carries that bias as
      // well as the truncation, and no closed form bounds the bias: a variant is held to the
      // per-sample path's mean instead (the same law).
      EXPECT_GE(e.mean, finite.q_value(s, a) - t * se) << s[0] << "," << s[1] << " a=" << a;
      if (GetParam() != 0) {
        const MeanVar b = mean_var(base[a]);
        EXPECT_LE(std::fabs(e.mean - b.mean), t * std::sqrt((e.var + b.var) / seeds) + 1e-12)
            << s[0] << "," << s[1] << " a=" << a << ": samples " << b.mean;
      }
    }
    // The truncated tails gamma^H E[V*(s_H)] of the two actions lie in [0, bound], so they
    // move the gap by at most `bound`: where the exact gap exceeds that plus t standard
    // deviations of the estimated gap, the greedy action must be the optimal one in every seed.
    std::size_t best = exact.policy[exact.index(s)];
    double gap = std::fabs(exact.q_value(s, 0) - exact.q_value(s, 1));
    double gap_var = 0, gap_mean = 0;
    for (int i = 0; i < seeds; ++i) gap_mean += (q[best][i] - q[1 - best][i]) / seeds;
    for (int i = 0; i < seeds; ++i) {
      double d = q[best][i] - q[1 - best][i] - gap_mean;
      gap_var += d * d / (seeds - 1);
    }
    if (gap > bound + t * std::sqrt(gap_var)) {
      ++clear;
      for (int i = 0; i < seeds; ++i) EXPECT_GT(q[best][i], q[1 - best][i]);
    }
  }
  EXPECT_GE(clear, 2) << "states with one queue empty have a clear gap";
  // Above Q^H the error is the truncation and the max's bias, which shrinks as C grows: over
  // the 8 cells the mean error against Q* at C = 200 is below that at C = 20.
  const auto mean_error = [&](std::int64_t width) {
    GridOracleConfig c = cfg;
    c.width = width;
    GridOracle oracle(*m, c);
    double total = 0;
    for (const std::vector<double>& s :
         std::vector<std::vector<double>>{{0, 0}, {3, 0}, {0, 5}, {6, 2}}) {
      for (int seed = 0; seed < seeds; ++seed) {
        Rng rng(seed, 2, 0, Task::kPlanning);
        const auto& est = oracle.estimate(s, rng);
        for (std::size_t a = 0; a < 2; ++a) total += est.q[a] - exact.q_value(s, a);
      }
    }
    return total / (8 * seeds);
  };
  const double coarse = mean_error(20), fine = mean_error(200);
  EXPECT_LT(fine, coarse) << "C = 200: " << fine << ", C = 20: " << coarse;
}

INSTANTIATE_TEST_SUITE_P(GridOracle, GridAgainstValueIteration, ::testing::Values(0, 1, 2, 3),
                         [](const auto& info) {
                           return std::string(info.param & 1 ? "Counts" : "Samples") +
                                  (info.param & 2 ? "Parallel" : "");
                         });

TEST(GridOracle, ReuseAcrossStepsSavesSamplesAndStaysReproducible) {
  auto m = builtin_models().create("two_queue");
  SimulationConfig c;
  c.steps = 200;
  c.reps = 3;
  auto fresh = builtin_policies().create(*m, "grid-sparse-sampling(C=20,H=10,tau=0.01)");
  auto reuse = builtin_policies().create(
      *m, "grid-sparse-sampling(C=20,H=10,tau=0.01,reuse_across_steps=true)");
  c.threads = 1;
  auto a = simulate(*m, *reuse, c);
  c.threads = 2;
  auto b = simulate(*m, *reuse, c);
  auto f = simulate(*m, *fresh, c);
  double reuse_samples = 0, fresh_samples = 0;
  for (std::size_t r = 0; r < 3; ++r) {
    EXPECT_EQ(a.reps[r].states, b.reps[r].states);
    reuse_samples += a.reps[r].total_samples;
    fresh_samples += f.reps[r].total_samples;
  }
  EXPECT_LT(reuse_samples, fresh_samples / 5);
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

// The cost and memory guards rest on these bounds: they must hold on every built-in model, from
// the empty state and from states along a path, and they should not be far above what a call
// really draws (the guard would refuse runs that fit).
TEST(GridOracle, TheSampleAndStateBoundsHoldOnEveryBuiltInModel) {
  for (const std::string& name : builtin_models().names()) {
    if (name == "network") continue;  // needs a spec; every built-in spec is listed on its own
    auto m = builtin_models().create(name);
    // The dg lines past 12 classes (1,024 to 16,384 joint actions) cost minutes here, and are
    // dg_reentrant_6's structure at more stations: the smaller lines stand for them.
    if (m->num_actions() > 256) continue;
    for (auto [c, h] : {std::pair<std::int64_t, std::int64_t>{4, 5}, {8, 7}}) {
      GridOracleConfig cfg;
      cfg.width = c;
      cfg.depth = h;
      GridOracle oracle(*m, cfg);
      const double samples = oracle.samples_per_call();
      const double states = GridOracle::state_bound(*m, c, h, 1.0, false);
      std::vector<double> s = m->initial_state(), next(m->dim());
      double most = 0, reward = 0;
      for (std::uint64_t t = 0; t < 12; ++t) {
        Rng plan(7, 0, t, Task::kPlanning), env(7, 0, t, Task::kEnvironment);
        const OracleEstimate& est = oracle.estimate(s, plan);
        EXPECT_LE(static_cast<double>(est.samples), samples) << name << " C=" << c << " H=" << h;
        EXPECT_LE(static_cast<double>(oracle.stored_states()), states) << name;
        most = std::max(most, static_cast<double>(est.samples));
        m->sample(s, t % m->num_actions(), 1, env, next, {&reward, 1});
        s = next;
      }
      // At the default size the bound is within 8x of what a call draws on every built-in but
      // reentrant_line (41x: its three stations make ~4000 states reachable in 3 steps, of which
      // C = 4 samples per action reach ~100); a sound bound cannot see the sampling.
      if (c == 4)
        EXPECT_LE(samples, 50 * most) << name << ": bound " << samples << ", drew " << most;
    }
  }
}

TEST(GridOracle, ARuntimeMemoryLimitStopsACallWithAnErrorNamingMemory) {
  auto m = builtin_models().create("lu_kumar");
  GridOracleConfig cfg;
  cfg.width = 10;
  cfg.depth = 10;
  GridOracle oracle(*m, cfg);
  oracle.set_memory_limit(1e5);
  Rng rng(1);
  try {
    oracle.estimate(std::vector<double>{3, 3, 3, 3}, rng);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "memory");
  }
}

// Outcome counts reserve their binomial tables' bound: in the static bound (one set, and one
// per thread in parallel) and against a runtime limit, which then stops a call the per-sample
// oracle fits in.
TEST(GridOracle, OutcomeCountsCountTheirTablesAgainstTheMemory) {
  auto m = builtin_models().create("two_queue");
  const double plain = GridOracle::memory_bound(*m, 50, 10, 1.0, false, 1u << 24);
  const double counted = GridOracle::memory_bound(*m, 50, 10, 1.0, false, 1u << 24, true);
  EXPECT_DOUBLE_EQ(counted - plain, detail::MultinomialCounts::kMaxBytes +
                                        detail::OutcomeCounts::transitions_bound(m->dim()));
  EXPECT_GT(GridOracle::memory_bound(*m, 50, 10, 1.0, false, 1u << 24, true, true), counted);
  for (bool counts : {false, true}) {
    GridOracleConfig cfg;
    cfg.width = 50;
    cfg.depth = 10;
    cfg.counts = counts;
    GridOracle oracle(*m, cfg);
    oracle.set_memory_limit(detail::MultinomialCounts::kMaxBytes);
    Rng rng(1);
    if (!counts) {
      EXPECT_NO_THROW(oracle.estimate(std::vector<double>{5, 3}, rng));
      continue;
    }
    try {
      oracle.estimate(std::vector<double>{5, 3}, rng);
      FAIL() << "the tables' reservation fits no state under the limit";
    } catch (const Error& e) {
      EXPECT_EQ(e.field(), "memory");
    }
  }
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

// A model that forwards everything to another but states its own step bounds (none, or bounds
// the model breaks), so that the grid oracle's dense index is off or misses keys.
class Rebounded final : public test_support::ForwardingModel {
 public:
  Rebounded(const Model& inner, std::optional<StepBounds> bounds)
      : ForwardingModel(inner), bounds_(std::move(bounds)) {}
  double max_reward(State s) const override { return inner().max_reward(s); }
  bool integer_states() const override { return inner().integer_states(); }
  std::optional<StepBounds> step_bounds() const override { return bounds_; }

 private:
  std::optional<StepBounds> bounds_;
};

// Step bounds a quarter of m's in every coordinate: too tight, so keys fall outside the box.
StepBounds too_tight(const Model& m) {
  return {std::vector<double>(m.dim(), 0.25), std::vector<double>(m.dim(), 0.25), 1, 1};
}

// The dense index only changes how node ids are found, never which ids nodes get: estimates,
// sample counts and distinct states must equal the hash index's bit for bit, also when the
// stated bounds are too tight and keys fall outside the box.
TEST(GridOracle, TheDenseIndexGivesTheHashIndexResultsBitForBit) {
  for (const char* name : {"two_queue", "lu_kumar"}) {
    auto m = builtin_models().create(name);
    Rebounded hashed(*m, std::nullopt), broken(*m, too_tight(*m));
    for (bool leaf_level : {false, true}) {
      GridOracleConfig cfg;
      cfg.width = 6;
      cfg.depth = 7;
      cfg.draw_leaves = leaf_level;
      GridOracle dense(*m, cfg), hash(hashed, cfg), partly(broken, cfg);
      std::vector<double> s = m->initial_state();
      for (std::uint64_t t = 0; t < 6; ++t) {
        for (double& x : s) x += static_cast<double>(t % 3);
        Rng r1(3, 0, t, Task::kPlanning), r2 = r1, r3 = r1;
        const OracleEstimate a = dense.estimate(s, r1);
        ASSERT_TRUE(dense.used_dense_index()) << name;
        const OracleEstimate& b = hash.estimate(s, r2);
        ASSERT_FALSE(hash.used_dense_index()) << name;
        EXPECT_EQ(a.q, b.q) << name << " t=" << t;
        EXPECT_EQ(a.samples, b.samples);
        EXPECT_EQ(a.distinct_states, b.distinct_states);
        const OracleEstimate c = partly.estimate(s, r3);
        ASSERT_TRUE(partly.used_dense_index()) << name;
        EXPECT_EQ(c.q, b.q) << name << " t=" << t;
        EXPECT_EQ(c.samples, b.samples);
        EXPECT_EQ(c.distinct_states, b.distinct_states);
      }
    }
  }
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

// Outcome counts draw the same multinomial as C model samples, and the parallel oracle draws
// the sequential one's samples on other streams: on a slotted and two uniformized networks the
// Q estimates of each variant agree in mean with the sequential per-sample path for every
// action (two-sample t-test with df n - 1, conservative for Welch's, Bonferroni over every
// action of every model and variant), and so do the distinct states a call reaches.
TEST(GridOracle, OutcomeCountsAndTheParallelOracleAgreeWithModelSamplesInDistribution) {
  const std::vector<std::pair<std::string, std::vector<double>>> cases = {
      {"lu_kumar", {3, 1, 2, 4}}, {"criss_cross_ih", {4, 2, 3}}, {"n_model_harrison", {6, 3}}};
  struct Variant {
    const char* name;
    bool counts, parallel;
  };
  const std::vector<Variant> variants = {
      {"counts", true, false}, {"parallel", false, true}, {"parallel counts", true, true}};
  const std::size_t seeds = 120;
  // C = 4 draws the counts one uniform per sample on these networks, C = 16 mostly through the
  // tree of binomials (MultinomialCounts).
  const std::vector<std::int64_t> widths = {4, 16};
  std::size_t cells = 0;
  for (const auto& c : cases) cells += builtin_models().create(c.first)->num_actions() + 1;
  const double t = stablerl::testing::t_multiplier(seeds, cells * variants.size() * widths.size());
  for (const auto& [name, root] : cases) {
    for (const std::int64_t width : widths) {
      auto m = builtin_models().create(name);
      GridOracleConfig cfg;
      cfg.width = width;
      cfg.depth = 4;
      GridOracle sampled(*m, cfg);
      const std::size_t actions = m->num_actions();
      // Per variant (0: the sequential samples) the Q estimates per action and the distinct
      // states, over seeds.
      std::vector<std::vector<std::vector<double>>> q(variants.size() + 1,
                                                      std::vector<std::vector<double>>(actions));
      std::vector<std::vector<double>> distinct(variants.size() + 1);
      auto collect = [&](GridOracle& oracle, std::size_t v) {
        for (std::size_t seed = 0; seed < seeds; ++seed) {
          Rng rng(seed, v, 0, Task::kPlanning);
          const OracleEstimate& e = oracle.estimate(root, rng);
          for (std::size_t i = 0; i < actions; ++i) q[v][i].push_back(e.q[i]);
          distinct[v].push_back(static_cast<double>(e.distinct_states));
        }
      };
      collect(sampled, 0);
      for (std::size_t v = 0; v < variants.size(); ++v) {
        GridOracleConfig vc = cfg;
        vc.counts = variants[v].counts;
        vc.parallel = variants[v].parallel;
        GridOracle oracle(*m, vc);
        collect(oracle, v + 1);
      }
      auto expect_same = [&](const std::vector<double>& x, const std::vector<double>& y,
                             const std::string& what) {
        const MeanVar mx = mean_var(x), my = mean_var(y);
        const double se = std::sqrt((mx.var + my.var) / static_cast<double>(seeds));
        EXPECT_LE(std::fabs(mx.mean - my.mean), t * se + 1e-12)
            << name << " C = " << width << " " << what << ": samples " << mx.mean << ", variant "
            << my.mean;
      };
      for (std::size_t v = 0; v < variants.size(); ++v) {
        for (std::size_t i = 0; i < actions; ++i) {
          expect_same(q[0][i], q[v + 1][i],
                      std::string(variants[v].name) + " " + m->action_name(i));
        }
        expect_same(distinct[0], distinct[v + 1],
                    std::string(variants[v].name) + " distinct states");
      }
    }
  }
}

TEST(GridOracle, OutcomeCountsNeedExplicitTransitions) {
  auto m = builtin_models().create("workload");
  GridOracleConfig cfg;
  cfg.counts = true;
  try {
    GridOracle oracle(*m, cfg);
    FAIL() << "a model without explicit transitions was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "counts");
    EXPECT_NE(std::string(e.what()).find("explicit transitions"), std::string::npos) << e.what();
  }
}

// The same in parallel, every level split (thresholds 0) on 2 and 4 threads against one thread,
// where every level runs whole: a split level numbers its new states as one thread would,
// with the index on the dense box, off it, and partly off it (misses found by key).
TEST(GridOracle, ASplitLevelGivesTheWholeLevelsResultsOnAndOffTheDenseBox) {
  for (const char* name : {"two_queue", "lu_kumar"}) {
    auto m = builtin_models().create(name);
    Rebounded hashed(*m, std::nullopt), broken(*m, too_tight(*m));
    for (bool leaf_level : {false, true}) {  // (the wrappers have no explicit transitions)
      GridOracleConfig cfg;
      cfg.width = 12;
      cfg.depth = 7;
      cfg.draw_leaves = leaf_level;
      cfg.parallel = true;
      cfg.parallel_min_samples = 0;
      cfg.parallel_min_pairs = 0;
      for (const Model* model :
           {static_cast<const Model*>(m.get()), static_cast<const Model*>(&hashed),
            static_cast<const Model*>(&broken)}) {
        std::vector<std::vector<OracleEstimate>> runs;
        for (int threads : {1, 2, 4}) {
          GridOracle oracle(*model, cfg);
          tbb::task_arena arena(threads);
          std::vector<OracleEstimate> out;
          std::vector<double> s = m->initial_state();
          arena.execute([&] {
            for (std::uint64_t t = 0; t < 6; ++t) {
              for (double& x : s) x += static_cast<double>(t % 3);  // roots (and boxes) move
              Rng rng(5, 0, t, Task::kPlanning);
              out.push_back(oracle.estimate(s, rng));
            }
          });
          runs.push_back(out);
        }
        for (std::size_t r = 1; r < runs.size(); ++r) {
          for (std::size_t t = 0; t < runs[0].size(); ++t) {
            EXPECT_EQ(runs[r][t].q, runs[0][t].q) << name << " run " << r << " t=" << t;
            EXPECT_EQ(runs[r][t].samples, runs[0][t].samples);
            EXPECT_EQ(runs[r][t].distinct_states, runs[0][t].distinct_states);
          }
        }
      }
    }
  }
}

}  // namespace
}  // namespace stablerl
