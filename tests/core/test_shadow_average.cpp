// The average reward with shadow-function control variates (policy-search's score): exact
// where the relative value function is in the features' span, unbiased against the exact
// average of a policy elsewhere, and of far lower variance than the plain path average.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include "stablerl/core/rng.hpp"
#include "stablerl/core/shadow_average.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

struct PathAverages {
  double shadow = 0, plain = 0;
};

// `steps` steps of `policy` from the model's initial state after `warmup`, on stream `rng`.
template <class Policy>
PathAverages simulate(const Model& m, Policy policy, std::uint64_t warmup, std::uint64_t steps,
                      Rng rng) {
  std::vector<double> s = m.initial_state(), next(m.dim());
  ShadowAverage average(m.dim(), steps);
  Transitions t;
  double reward = 0;
  for (std::uint64_t i = 0; i < warmup + steps; ++i) {
    const std::size_t a = policy(State(s));
    if (i >= warmup) {
      EXPECT_TRUE(m.transitions(s, a, t));
      average.add(s, m.reward(s, a), t);
    }
    m.sample(s, a, 1, rng, next, std::span<double>(&reward, 1));
    s.swap(next);
  }
  EXPECT_EQ(average.steps(), steps);
  return {average.estimate(), average.plain_mean()};
}

// One queue served at rate mu, Bernoulli arrivals: a birth-death chain whose relative value
// function under a linear cost is exactly a quadratic (for up and down probabilities p and r in
// the bulk and p0 at 0: h = a q^2 + b q with 2 a (p - r) = c and p0 (a + b) = the gain). The
// controlled mean of any path is then the exact average, to round-off, while the plain mean of
// the same path is off by its sampling error. The exact average comes from the chain's own
// transitions by detailed balance.
TEST(ShadowAverage, IsExactWhereTheRelativeValueIsInTheSpan) {
  const auto m = builtin_models().create(
      "single_server", {{"lambda", "0.4"}, {"mu", "0.7"}, {"cost", "2"}, {"reward", "linear"}});
  ASSERT_EQ(m->dim(), 1u);
  // pi_{q+1} / pi_q = P(q -> q + 1) / P(q + 1 -> q), from the model's explicit transitions.
  const auto prob = [&](double from, double to) {
    Transitions t;
    const double s[] = {from};
    EXPECT_TRUE(m->transitions(State(s, 1), 0, t));
    double p = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t.states[i] == to) p += t.prob[i];
    }
    return p;
  };
  double weight = 1, total = 0, cost = 0;
  for (int q = 0; q < 400; ++q) {
    total += weight;
    cost += weight * 2 * q;
    weight *= prob(q, q + 1) / prob(q + 1, q);
  }
  const double exact = -cost / total;
  double worst_plain = 0;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const PathAverages a = simulate(
        *m, [](State) { return std::size_t{0}; }, 100, 8000, Rng(seed, 0, 0));
    EXPECT_NEAR(a.shadow, exact, 1e-9 * std::fabs(exact)) << "seed " << seed;
    worst_plain = std::max(worst_plain, std::fabs(a.plain - exact));
  }
  // The plain means of these short paths are visibly off, so the agreement above is no accident.
  EXPECT_GT(worst_plain, 0.05 * std::fabs(exact));
}

// Two queues on one server under a static priority (to queue 2): the relative value is in the
// span here too (at load 0.9 the controlled means of paths of 20,000 steps were -7.1 to 1e-9,
// and the policy's average on the box {0..M}^2 -7.0967, -7.09999 and -7.1 at M = 60, 100 and
// 150: the box was what was off), so every path's controlled mean is the exact average.
TEST(ShadowAverage, IsExactForAStaticPriorityOnTwoQueues) {
  const auto m = builtin_models().create(
      "two_queue",
      {{"lambda", "0.25,0.15"}, {"mu", "0.6,0.5"}, {"cost", "1,3"}, {"reward", "linear"}});
  const auto policy = [](State s) { return s[1] > 0 ? std::size_t{1} : std::size_t{0}; };
  const auto box = truncate(*m, 80);
  AverageConfig config;
  config.cap = 80;
  const double exact = evaluate_average(*box, config, policy);
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    const PathAverages a = simulate(*m, policy, 1000, 20000, Rng(seed, 0, 0));
    EXPECT_NEAR(a.shadow, exact, 1e-6) << "seed " << seed;
  }
}

// MaxWeight weighted by c mu on the same two queues: its relative value bends along the
// switching line, outside the span, so the control variates only reduce the variance. Over 12
// streams of 40,000 steps the controlled means agree with the policy's exact average on the
// box {0..80}^2 within t standard errors, and their spread is a fraction of the plain means'.
TEST(ShadowAverage, IsUnbiasedAndFarLessNoisyWhereItIsNotExact) {
  const auto m = builtin_models().create(
      "two_queue",
      {{"lambda", "0.25,0.15"}, {"mu", "0.6,0.5"}, {"cost", "1,3"}, {"reward", "linear"}});
  const auto policy = [](State s) {
    return 0.6 * s[0] > 1.5 * s[1] ? std::size_t{0} : std::size_t{1};
  };
  const auto box = truncate(*m, 80);
  AverageConfig config;
  config.cap = 80;
  const double exact = evaluate_average(*box, config, policy);
  const std::size_t n = 12;
  std::vector<double> shadow, plain;
  for (std::uint64_t seed = 1; seed <= n; ++seed) {
    const PathAverages a = simulate(*m, policy, 4000, 40000, Rng(seed, 0, 0));
    shadow.push_back(a.shadow);
    plain.push_back(a.plain);
  }
  const auto mean_sd = [](const std::vector<double>& x) {
    double mu = 0, ss = 0;
    for (double v : x) mu += v;
    mu /= static_cast<double>(x.size());
    for (double v : x) ss += (v - mu) * (v - mu);
    return std::pair{mu, std::sqrt(ss / static_cast<double>(x.size() - 1))};
  };
  const auto [shadow_mean, shadow_sd] = mean_sd(shadow);
  const auto [plain_mean, plain_sd] = mean_sd(plain);
  const double t = testing::t_multiplier(n, 2);
  EXPECT_NEAR(shadow_mean, exact, t * shadow_sd / std::sqrt(static_cast<double>(n)));
  EXPECT_NEAR(plain_mean, exact, t * plain_sd / std::sqrt(static_cast<double>(n)));
  EXPECT_GT(shadow_sd, 0) << "exact here too: the case no longer tests the unbiasedness";
  EXPECT_LT(shadow_sd, plain_sd / 3) << "shadow sd " << shadow_sd << ", plain sd " << plain_sd;
}

// Too short a path for the fit (at most twice as many fitted steps as features) gives the
// plain mean.
TEST(ShadowAverage, FallsBackToThePlainMeanWithoutAFit) {
  const auto m = builtin_models().create("two_queue", {{"reward", "linear"}});
  const PathAverages a = simulate(
      *m, [](State) { return std::size_t{0}; }, 0, 50, Rng(1, 0, 0));
  EXPECT_EQ(a.shadow, a.plain);
}

// A queue that never empties along the path has a constant drift, so its Z_1 never varies: in
// floating point its centred variance is rounding noise (about 4e-16 against a second moment of
// 0.09), which, scaled up, gave that direction weights from -6542 to -350 and estimates from
// -419 to +3.6 (a positive average reward on a chain with only costs) over four seeds. With the
// direction left out, the estimate no longer depends on that noise: the four seeds agree.
TEST(ShadowAverage, LeavesOutADirectionThatNeverVaried) {
  const auto m = builtin_models().create(
      "single_server",
      {{"lambda", "0.3"}, {"mu", "0.6"}, {"cost", "2"}, {"reward", "linear"}, {"init", "3000"}});
  std::vector<double> estimates;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const PathAverages a = simulate(
        *m, [](State) { return std::size_t{0}; }, 0, 8000, Rng(seed, 0, 0));
    EXPECT_LT(a.plain, -1000);  // far from empty all along
    EXPECT_LE(a.shadow, 0);
    estimates.push_back(a.shadow);
  }
  for (double e : estimates) EXPECT_NEAR(e, estimates[0], 1e-3 * std::fabs(estimates[0]));
}

// A birth-death path of 16,000 steps with 2,000 of them taken from 3,000 jobs instead (a forced
// excursion) inside one block, [4096, 8192) or [8192, 16384), whose fit saw at most a few dozen
// jobs. The relative value is in the span everywhere, so the residual r - beta . Z is the exact
// average wherever g is read as fitted: with the clip the estimate is the exact average over
// the other 14,000 steps and the plain cost over the excursion. Without it (clip = false, the
// two halves) it is the exact average throughout, up to rounding (the quadratic extrapolates
// exactly here, as a misfit cubic does not).
constexpr std::uint64_t far = 2000;

struct Excursion {
  double estimate = 0, expected = 0, far_mean = 0, exact = 0;
  std::size_t clipped = 0;
};

Excursion excursion_at(std::uint64_t from, bool clip) {
  const auto m = builtin_models().create(
      "single_server", {{"lambda", "0.4"}, {"mu", "0.7"}, {"cost", "2"}, {"reward", "linear"}});
  // The exact average by detailed balance: p = 0.4 x 0.3 up and r = 0.6 x 0.7 down in the
  // bulk, p0 = 0.4 up from 0, so pi_q = pi_0 (p0 / r) rho^(q - 1) with rho = p / r.
  const double p = 0.4 * 0.3, r = 0.6 * 0.7, p0 = 0.4, rho = p / r;
  const double pi0 = 1 / (1 + (p0 / r) / (1 - rho));
  const double exact = -2 * pi0 * (p0 / r) / ((1 - rho) * (1 - rho));
  const std::uint64_t steps = 16000;
  ShadowAverage average(1, steps, clip);
  Transitions t;
  std::vector<double> s = {0}, next(1);
  double reward = 0, far_rewards = 0;
  Rng rng(3, 0, 0);
  for (std::uint64_t i = 0; i < steps; ++i) {
    if (i == from) s = {3000};
    if (i == from + far) s = {0};
    EXPECT_TRUE(m->transitions(s, 0, t));
    const double cost = m->reward(s, 0);
    average.add(s, cost, t);
    if (i >= from && i < from + far) far_rewards += cost;
    m->sample(s, 0, 1, rng, next, std::span<double>(&reward, 1));
    s.swap(next);
  }
  Excursion e;
  e.estimate = average.estimate();
  e.expected = ((steps - far) * exact + far_rewards) / steps;
  e.far_mean = far_rewards / far;
  e.exact = exact;
  e.clipped = average.clipped_steps();
  return e;
}

TEST(ShadowAverage, CountsAnExcursionBeyondTwiceItsFitsRangeAtItsPlainCost) {
  for (std::uint64_t from : {12000u, 5000u}) {
    const Excursion e = excursion_at(from, true);
    EXPECT_NEAR(e.estimate, e.expected, 1e-9 * std::fabs(e.expected)) << "from " << from;
    EXPECT_EQ(e.clipped, far) << "from " << from;
    EXPECT_LT(e.far_mean, 1000 * e.exact);  // far from the exact average
    // Unclipped (policy search's estimator), the exact average throughout, up to the rounding
    // of a fit whose cubic feature reaches 3,000^3.
    const Excursion as_fitted = excursion_at(from, false);
    EXPECT_NEAR(as_fitted.estimate, e.exact, 1e-2 * std::fabs(e.exact)) << "from " << from;
    EXPECT_EQ(as_fitted.clipped, 0u);
  }
}

// A fit read far from the states it was made on can put the controlled mean anywhere. Here the
// first half's rewards carry 10 x the cubic feature's Z (less 10, so that every reward stays
// below 0, R's bound), so its fit weighs that Z by about 10, and the second half sits at 200
// jobs, where that Z is -0.3 x 3 x 200^2 per step: read there, the fit would move the mean by
// about +1.8e5, a positive average on a chain with only costs. The estimate is then the plain
// mean. (A possible average that lies outside the path's own rewards is kept: from 3,000 jobs
// the estimate is the long-run average near empty, LeavesOutADirectionThatNeverVaried.)
TEST(ShadowAverage, NeverReportsAnAverageOutsideTheRewardsItWasGiven) {
  const auto m = builtin_models().create(
      "single_server", {{"lambda", "0.4"}, {"mu", "0.7"}, {"cost", "2"}, {"reward", "linear"}});
  const std::uint64_t steps = 16000;
  // The path above (`far`) or the plain birth-death path from empty, and its largest reward.
  const auto path = [&](bool clip, bool far) {
    ShadowAverage average(1, steps, clip, m->reward_bounds());
    Transitions t;
    std::vector<double> s = {0}, next(1);
    double reward = 0, hi = -INFINITY;
    Rng rng(5, 0, 0);
    for (std::uint64_t i = 0; i < steps; ++i) {
      const bool second = far && i >= steps / 2;
      if (second) s = {200};
      EXPECT_TRUE(m->transitions(s, 0, t));
      double z3 = 0;
      for (std::size_t o = 0; o < t.size(); ++o) {
        const double x = t.states[o];
        z3 += t.prob[o] * (x * x * x - s[0] * s[0] * s[0]);
      }
      const double r = m->reward(s, 0) + (far && !second ? 10 * z3 - 10 : 0.0);
      hi = std::max(hi, r);
      average.add(s, r, t);
      m->sample(s, 0, 1, rng, next, std::span<double>(&reward, 1));
      s.swap(next);
    }
    return std::pair{average, hi};
  };
  for (const bool clip : {false, true}) {
    const auto [average, hi] = path(clip, true);
    ASSERT_LT(hi, 0) << "the path's rewards are within R's bound";
    const double e = average.estimate();
    EXPECT_LE(e, 0) << "clip " << clip;
    if (!clip) {  // the halves read the far fit as it is
      EXPECT_EQ(e, average.plain_mean());
      EXPECT_TRUE(average.reading().failed);
    }
  }
  // A path whose fit holds is read controlled, and not as failed.
  const ShadowAverage near = path(false, false).first;
  EXPECT_FALSE(near.reading().failed);
  EXPECT_NE(near.estimate(), near.plain_mean());
}

// A fit that is wild where the path goes next. The steps of a birth-death path before the
// first forward block carry 10 x the cubic feature's Z in their rewards, so every block's fit
// (each made on all the steps before it) weighs that Z heavily; the blocks earn their plain
// cost. There the control beta . Z swings with q^2 while the rewards move with q, so the
// control's batch means vary far more than the rewards' and the controlled ones more than the
// plain ones: every block is read at its plain rewards, and only the first part (weighted by
// the whole path's fit, which fits its taint) stays controlled. Every reward is shifted by -20
// so that no reading leaves R's range (the bound would catch it first). The halves keep no
// such rule.
TEST(ShadowAverage, ReadsABlockWhoseFitAddsNoisePlain) {
  const auto m = builtin_models().create(
      "single_server", {{"lambda", "0.4"}, {"mu", "0.7"}, {"cost", "2"}, {"reward", "linear"}});
  const std::uint64_t steps = 65536, tainted = steps / 8;  // t_1
  for (const bool clip : {true, false}) {
    ShadowAverage average(1, steps, clip, m->reward_bounds());
    Transitions t;
    std::vector<double> s = {0}, next(1);
    double reward = 0;
    Rng rng(7, 0, 0);
    for (std::uint64_t i = 0; i < steps; ++i) {
      EXPECT_TRUE(m->transitions(s, 0, t));
      double z3 = 0;
      for (std::size_t o = 0; o < t.size(); ++o) {
        const double x = t.states[o];
        z3 += t.prob[o] * (x * x * x - s[0] * s[0] * s[0]);
      }
      average.add(s, m->reward(s, 0) - 20 + (i < tainted ? 10 * z3 : 0.0), t);
      m->sample(s, 0, 1, rng, next, std::span<double>(&reward, 1));
      s.swap(next);
    }
    const ShadowAverage::Reading r = average.reading();
    EXPECT_FALSE(r.failed);
    EXPECT_EQ(r.plain_steps, clip ? steps - tainted : 0u) << "every block, none of the first part";
  }
}

}  // namespace
}  // namespace stablerl
