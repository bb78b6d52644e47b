// The vanilla oracle against exact solutions of two_queue (gamma = 0.9): value iteration on a
// box capped at M = 40, far enough from the test states that the cap does not matter there.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/planner_policy.hpp"
#include "stablerl/planning/sparse_sampling.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

constexpr double kGamma = 0.9;
constexpr int kSeeds = 10;
const std::vector<std::vector<double>> kStates{{0, 0}, {2, 1}, {5, 3}, {1, 6}};

struct ErrorStats {
  double mean_abs = 0;            // mean over states and actions of |mean_seeds(Qhat) - Qref|
  double max_excess = -INFINITY;  // max over (s, a) of |mean error| - (bound + t SE)
  double min_error = INFINITY;    // min over (s, a) of (mean error + t SE): below 0 means the
                                  // estimate is significantly below the reference
};

ErrorStats oracle_error(const Model& m, const ValueIterationSolution& ref, std::int64_t c,
                        std::int64_t h, double bound, int variant) {
  SparseSamplingConfig cfg{c, h, kGamma, false};
  cfg.parallel = (variant & 1) != 0;
  cfg.counts = (variant & 2) != 0;
  cfg.one_uniform = (variant & 4) != 0;
  SparseSamplingOracle oracle(m, cfg);
  ErrorStats st;
  int cells = 0;
  for (std::size_t i = 0; i < kStates.size(); ++i) {
    const auto& s = kStates[i];
    std::vector<double> sum(2, 0), sum_sq(2, 0);
    for (int seed = 0; seed < kSeeds; ++seed) {
      Rng rng(seed, i, static_cast<std::uint64_t>(c * 100 + h), Task::kPlanning);
      const auto& est = oracle.estimate(s, rng);
      for (std::size_t a = 0; a < 2; ++a) {
        double e = est.q[a] - ref.q_value(s, a);
        sum[a] += e;
        sum_sq[a] += e * e;
      }
    }
    // t for 9 degrees of freedom, 1% family-wise over the 8 (state, action) cells.
    const double t = testing::t_multiplier(kSeeds, 2 * kStates.size());
    for (std::size_t a = 0; a < 2; ++a) {
      double mean = sum[a] / kSeeds;
      double var = std::max(0.0, (sum_sq[a] - kSeeds * mean * mean) / (kSeeds - 1));
      double se = std::sqrt(var / kSeeds);
      st.mean_abs += std::fabs(mean);
      st.max_excess = std::max(st.max_excess, std::fabs(mean) - (bound + t * se));
      st.min_error = std::min(st.min_error, mean + t * se);
      ++cells;
    }
  }
  st.mean_abs /= cells;
  return st;
}

// Bit 0 of the parameter: the parallel root (subtrees as tasks on keyed streams) instead of the
// sequential walk; bit 1: outcome counts instead of model samples; bit 2: one uniform per
// sample. Each must meet the same truth.
class OracleVsValueIteration : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override {
    model_ = builtin_models().create("two_queue");
    auto box = truncate(*model_, 40);
    exact_ = solve_discounted(*box, {kGamma, 40});
  }
  std::unique_ptr<Model> model_;
  ValueIterationSolution exact_;
};

TEST_P(OracleVsValueIteration, NeverBelowTheExactHStepValuesAndCloserToQStarWithCAndH) {
  // The oracle estimates the H-step values Q^H; the max over noisy estimates only biases it
  // upward (Jensen), so its mean never falls significantly below Q^H, at any (C, H). An oracle
  // that returned 0 (or dropped a level) would: the H-step values here are 0.2 to 6, far
  // above t standard errors.
  auto box = truncate(*model_, 40);
  double previous = INFINITY;
  for (auto [c, h] : std::vector<std::pair<int, int>>{{2, 2}, {4, 4}, {8, 6}}) {
    ValueIterationSolution finite = solve_discounted(*box, {kGamma, 40, 0, 1, h});
    for (const auto& s : kStates) ASSERT_GT(finite.q_value(s, 0), 0.2);
    ErrorStats st = oracle_error(*model_, finite, c, h, 0.0, GetParam());
    EXPECT_GE(st.min_error, 0.0) << "C=" << c << " H=" << h;
    // Against Q* itself the error is the truncation gamma^H E V(s_H) plus noise: it shrinks.
    ErrorStats star = oracle_error(*model_, exact_, c, h, 0.0, GetParam());
    EXPECT_LT(star.mean_abs, previous) << "C=" << c << " H=" << h;
    previous = star.mean_abs;
  }
}

TEST_P(OracleVsValueIteration, MatchesTheExactFiniteHorizonValuesAndSharpensWithC) {
  // Against the exact H-step values the only errors left are sampling noise and the upward
  // bias of max over noisy estimates, both of which shrink as C grows.
  const std::int64_t h = 4;
  auto box = truncate(*model_, 40);
  ValueIterationSolution finite = solve_discounted(*box, {kGamma, 40, 0, 1, h});
  ErrorStats coarse = oracle_error(*model_, finite, 2, h, 0.0, GetParam());
  ErrorStats fine = oracle_error(*model_, finite, 16, h, 0.0, GetParam());
  EXPECT_LT(fine.mean_abs, coarse.mean_abs);
  EXPECT_LT(fine.mean_abs, 0.05);  // H-step values are about 3; 16 samples per node
  // At H = 2 the leaf level's Q is R(x), the same for every action, so V^1 has no max bias
  // and the oracle is unbiased: within t standard errors of the exact 2-step values.
  ValueIterationSolution two = solve_discounted(*box, {kGamma, 40, 0, 1, 2});
  EXPECT_LE(oracle_error(*model_, two, 3, 2, 0.0, GetParam()).max_excess, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Vanilla, OracleVsValueIteration, ::testing::Values(0, 1, 2, 3, 4, 5),
                         [](const auto& info) {
                           return std::string(info.param & 1 ? "Parallel" : "Sequential") +
                                  (info.param & 2 ? "Counts" : "") +
                                  (info.param & 4 ? "OneUniform" : "");
                         });

TEST(GreedyPlanner, AgreesWithValueIterationWhereTheGapIsClear) {
  // Linear reward with c = (1, 2), mu = (0.9, 0.6): c mu = (0.9, 1.2), so the c-mu rule (optimal
  // for discounted holding costs) serves queue 2 whenever it is nonempty.
  auto m = builtin_models().create("two_queue",
                                   {{"reward", "linear"}, {"cost", "1,2"}, {"mu", "0.9,0.6"}});
  auto box = truncate(*m, 40);
  ValueIterationSolution exact = solve_discounted(*box, {kGamma, 40});
  // H = 2 keeps each call at 2 |A| C = 8000 samples; the H = 2 gap at interior states is
  // gamma (c2 mu2 - c1 mu1) = 0.27 against a noise of about 0.03 at C = 2000.
  const std::int64_t c = 2000, h = 2;
  PlannerPolicy greedy(
      std::make_unique<SparseSamplingOracle>(*m, SparseSamplingConfig{c, h, kGamma, false}), 0.0);
  int clear = 0;
  for (const std::vector<double>& s :
       std::vector<std::vector<double>>{{3, 3}, {5, 2}, {2, 5}, {6, 6}, {4, 0}, {0, 4}}) {
    std::size_t best = exact.policy[exact.index(s)];
    EXPECT_EQ(best, s[1] > 0 ? 1u : 0u) << "value iteration is the c-mu rule";
    // "Clear": the planner's own estimate of the Q gap, over seeds, is above 4 standard
    // deviations of itself, so that a disagreement would be a bias, not noise.
    SparseSamplingOracle oracle(*m, {c, h, kGamma, false});
    std::vector<double> gaps;
    for (int seed = 0; seed < kSeeds; ++seed) {
      Rng plan(seed, 0, 0, Task::kPlanning);
      auto q = oracle.estimate(s, plan).q;
      gaps.push_back(q[best] - q[1 - best]);
    }
    double mean = 0, var = 0;
    for (double g : gaps) mean += g / kSeeds;
    for (double g : gaps) var += (g - mean) * (g - mean) / (kSeeds - 1);
    if (mean <= 4 * std::sqrt(var)) continue;
    ++clear;
    for (int seed = 0; seed < kSeeds; ++seed) {
      Rng plan(seed, 1, 0, Task::kPlanning), act(seed, 1, 0, Task::kAction);
      EXPECT_EQ(greedy.decide(s, plan, act).action, best) << s[0] << "," << s[1];
    }
  }
  EXPECT_EQ(clear, 6) << "every test state should have a clear gap at this C";
}

}  // namespace
}  // namespace stablerl
