#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/env.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

SimulationConfig config(int threads, std::uint64_t seed = 1) {
  SimulationConfig c;
  c.steps = 300;
  c.reps = 5;
  c.seed = seed;
  c.threads = threads;
  return c;
}

TEST(Simulate, SameSeedSameTrajectoryWhateverTheThreads) {
  auto m = builtin_models().create("two_queue");
  for (const char* spec :
       {"sparse-sampling(C=2,H=3,tau=0.05)", "random", "longest-queue",
        "rollout(C=3,rollout_steps=20)",
        "planner(rounds=1,population=5,train_steps=200,restarts=1,validation_steps=0)"}) {
    auto p = builtin_policies().create(*m, spec);
    SimulationResult one = simulate(*m, *p, config(1));
    SimulationResult two = simulate(*m, *p, config(2));
    SimulationResult other = simulate(*m, *p, config(2, 2));
    ASSERT_EQ(one.reps.size(), 5u);
    for (std::size_t r = 0; r < 5; ++r) {
      EXPECT_EQ(one.reps[r].states, two.reps[r].states) << spec;
      EXPECT_EQ(one.reps[r].actions, two.reps[r].actions) << spec;
      EXPECT_EQ(one.reps[r].samples, two.reps[r].samples) << spec;
    }
    EXPECT_NE(one.reps[0].states, other.reps[0].states) << spec;
    EXPECT_NE(one.reps[0].states, one.reps[1].states) << "replications must be independent";
  }
}

TEST(Simulate, SummariesAgreeWithTheRecordedTrajectory) {
  auto m = builtin_models().create("two_queue", {{"init", "6,2"}});
  auto p = builtin_policies().create(*m, "cmu");
  SimulationConfig c = config(2);
  c.levels = {0, 3};
  SimulationResult res = simulate(*m, *p, c);
  for (const auto& r : res.reps) {
    ASSERT_EQ(r.t.size(), c.steps);
    double sum = 0, mx = 0, reward = 0;
    int above0 = 0, above3 = 0;
    for (std::size_t i = 0; i < r.t.size(); ++i) {
      double l1 = r.states[2 * i] + r.states[2 * i + 1];
      sum += l1;
      mx = std::max(mx, l1);
      above0 += l1 > 0;
      above3 += l1 > 3;
      reward += r.rewards[i];
      EXPECT_DOUBLE_EQ(r.rewards[i], 1.0 / (1.0 + l1));
    }
    EXPECT_EQ(r.states[0], 6.0);
    EXPECT_DOUBLE_EQ(r.time_avg_l1, sum / c.steps);
    EXPECT_DOUBLE_EQ(r.max_l1, mx);
    EXPECT_DOUBLE_EQ(r.mean_reward, reward / c.steps);
    EXPECT_DOUBLE_EQ(r.frac_above[0], static_cast<double>(above0) / c.steps);
    EXPECT_DOUBLE_EQ(r.frac_above[1], static_cast<double>(above3) / c.steps);
    EXPECT_EQ(r.total_samples, 0.0);
  }
}

TEST(Simulate, DownsamplingKeepsEveryNthStep) {
  auto m = builtin_models().create("two_queue");
  auto p = builtin_policies().create(*m, "random");
  SimulationConfig c = config(1);
  c.every = 7;
  SimulationResult res = simulate(*m, *p, c);
  ASSERT_EQ(res.reps[0].t.size(), 43u);  // t = 0, 7, ..., 294
  EXPECT_EQ(res.reps[0].t[1], 7u);
  SimulationResult full = simulate(*m, *p, config(1));
  EXPECT_EQ(res.reps[0].time_avg_l1, full.reps[0].time_avg_l1);
  c.every = 0;
  EXPECT_TRUE(simulate(*m, *p, c).reps[0].t.empty());
}

TEST(Simulate, StopRequestEndsEarlyAndSaysSo) {
  auto m = builtin_models().create("two_queue");
  auto p = builtin_policies().create(*m, "random");
  std::atomic<bool> stop{true};
  SimulationResult res = simulate(*m, *p, config(1), &stop);
  EXPECT_TRUE(res.interrupted);
  EXPECT_EQ(res.reps[0].steps_done, 0u);
}

TEST(Simulate, LongestQueueTimeAverageMatchesTheExactStationaryMean) {
  // With equal mu, every work-conserving rule makes the total N = q1 + q2 the chain
  // N' = N - Bernoulli(mu) 1{N > 0} + Binomial(2, lambda) (service first). Its stationary mean,
  // computed exactly below on N <= 400 (the tail beyond is negligible at load 2/3), is what
  // the simulated time-average of ||q||_1 must match within 4 standard errors across reps.
  const double lambda = 0.3, mu = 0.9;
  const int n_max = 400;
  const double arrivals[3] = {(1 - lambda) * (1 - lambda), 2 * lambda * (1 - lambda),
                              lambda * lambda};
  std::vector<double> pi(n_max + 1, 0.0), next(n_max + 1);
  pi[0] = 1;
  for (int it = 0; it < 20000; ++it) {
    std::fill(next.begin(), next.end(), 0.0);
    for (int n = 0; n <= n_max; ++n) {
      for (int d = 0; d <= (n > 0 ? 1 : 0); ++d) {
        double pd = n == 0 ? 1.0 : (d ? mu : 1 - mu);
        for (int k = 0; k < 3; ++k) next[std::min(n - d + k, n_max)] += pi[n] * pd * arrivals[k];
      }
    }
    pi.swap(next);
  }
  double exact = 0;
  for (int n = 0; n <= n_max; ++n) exact += n * pi[n];

  auto m = builtin_models().create("two_queue");
  SimulationConfig c = config(2);
  c.steps = 20000;
  c.reps = 8;
  c.every = 0;
  auto res = simulate(*m, *builtin_policies().create(*m, "longest-queue"), c);
  double mean = 0, var = 0;
  for (const auto& r : res.reps) mean += r.time_avg_l1 / c.reps;
  for (const auto& r : res.reps) var += (r.time_avg_l1 - mean) * (r.time_avg_l1 - mean);
  double se = std::sqrt(var / (c.reps - 1) / c.reps);
  // 8 replications: the Student t for 7 degrees of freedom at 0.1% two-sided, not a normal 4.
  EXPECT_NEAR(mean, exact, testing::t_multiplier(c.reps, 1, 0.001) * se)
      << "exact stationary mean " << exact;
}

TEST(Simulate, WarmupStepsLeaveTheAveragesButNotTheTrajectory) {
  auto m = builtin_models().create("two_queue", {{"reward", "linear"}, {"init", "30,20"}});
  auto p = builtin_policies().create(*m, "longest-queue");
  SimulationConfig c = config(1);
  c.warmup = 120;
  const SimulationResult warm = simulate(*m, *p, c);
  c.warmup = 0;
  const SimulationResult cold = simulate(*m, *p, c);
  for (std::size_t r = 0; r < warm.reps.size(); ++r) {
    const ReplicationResult& w = warm.reps[r];
    ASSERT_EQ(w.rewards.size(), 300u);
    EXPECT_EQ(w.states, cold.reps[r].states);  // the same run, only the averages differ
    double reward = 0, l1 = 0;
    for (std::size_t t = 120; t < 300; ++t) {
      reward += w.rewards[t];
      l1 += w.states[2 * t] + w.states[2 * t + 1];
    }
    EXPECT_NEAR(w.mean_reward, reward / 180, 1e-12);
    EXPECT_NEAR(w.time_avg_l1, l1 / 180, 1e-12);
    // From (30, 20) the first steps hold the most jobs: leaving them out lowers the average.
    EXPECT_LT(w.time_avg_l1, cold.reps[r].time_avg_l1);
  }
  c.warmup = 300;
  try {
    simulate(*m, *p, c);
    FAIL() << "a warm-up as long as the run was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("warmup"), std::string::npos) << e.what();
  }
}

// With control_variates, each replication also carries the controlled mean reward: for a
// static priority on two queues, whose relative value lies in the features' span, it is the
// policy's exact average (relative value iteration on a box large enough that truncation moves
// it by less than 1e-9) while the plain means scatter around it; a model without explicit
// transitions is refused naming the setting.
TEST(Simulate, ControlVariatesGiveTheExactAverageWhereTheRelativeValueIsInTheirSpan) {
  auto m = builtin_models().create(
      "two_queue",
      {{"lambda", "0.25,0.15"}, {"mu", "0.6,0.5"}, {"cost", "1,3"}, {"reward", "linear"}});
  auto p = builtin_policies().create(*m, "priority:2,1");
  const auto box = truncate(*m, 80);
  AverageConfig exact_config;
  exact_config.cap = 80;
  const double exact = evaluate_average(
      *box, exact_config, [](State s) { return s[1] > 0 ? std::size_t{1} : std::size_t{0}; });
  SimulationConfig c = config(2);
  c.steps = 20000;
  c.warmup = 1000;
  c.reps = 4;
  c.every = 0;
  c.control_variates = true;
  const SimulationResult res = simulate(*m, *p, c);
  double plain_off = 0;
  for (const ReplicationResult& r : res.reps) {
    EXPECT_NEAR(r.mean_reward_controlled, exact, 1e-6);
    EXPECT_EQ(r.controlled_clipped_steps, 0u);  // exact only where nothing was clipped
    EXPECT_EQ(r.controlled_plain_steps, 0u);    // and nothing read plain
    plain_off = std::max(plain_off, std::fabs(r.mean_reward - exact));
  }
  EXPECT_GT(plain_off, 1e-3);  // the plain means are not exact, so the check above can fail
  c.control_variates = false;
  EXPECT_TRUE(std::isnan(simulate(*m, *p, c).reps[0].mean_reward_controlled));
  auto workload = builtin_models().create("workload");
  auto serve = builtin_policies().create(*workload, "random");
  c.control_variates = true;
  try {
    simulate(*workload, *serve, c);
    FAIL() << "control variates accepted on a model without explicit transitions";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "control_variates");
  }
}

TEST(Simulate, BadConfigurationNamesTheField) {
  auto m = builtin_models().create("two_queue");
  auto p = builtin_policies().create(*m, "random");
  auto field_of = [&](SimulationConfig c) {
    try {
      simulate(*m, *p, c);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("no error");
  };
  SimulationConfig c = config(1);
  c.steps = 0;
  EXPECT_EQ(field_of(c), "steps");
  c = config(1);
  c.reps = 0;
  EXPECT_EQ(field_of(c), "reps");
  c = config(1);
  c.initial_state = {1.5, 0};
  EXPECT_EQ(field_of(c), "init");
  c = config(1);
  c.levels = {std::nan("")};
  EXPECT_EQ(field_of(c), "levels");
  // One cap on initial states everywhere: beyond 1e15 a double no longer counts jobs by ones.
  c = config(1);
  c.initial_state = {1e300, 0};
  EXPECT_EQ(field_of(c), "init");
  c.initial_state = {1e15, 0};
  c.steps = 3;
  EXPECT_EQ(field_of(c), "no error");
  // The CLI's 0..1024 threads in every front end (oneTBB crashed from about 70,000).
  c = config(1);
  c.threads = 100000;
  EXPECT_EQ(field_of(c), "threads");
}

TEST(Env, AnInitialStateBeyondTheCapIsRefused) {
  auto m = builtin_models().create("two_queue");
  Env env(*m, 1);
  const std::vector<double> huge{1e300, 0};
  EXPECT_THROW(env.reset(std::nullopt, huge), Error);
  const std::vector<double> ok{3, 0};
  env.reset(std::nullopt, ok);
  EXPECT_EQ(env.state()[0], 3);
}

}  // namespace
}  // namespace stablerl
