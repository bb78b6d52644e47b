#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>

#include "models/value_sums_check.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"
#include "transition_moments.hpp"

namespace stablerl {
namespace {

// Frequencies of n independent Bernoulli(p) events lie within 4.5 binomial standard errors of p
// except with probability below 1e-5.
void expect_binomial(int hits, int n, double p, const std::string& what) {
  double se = std::sqrt(p * (1 - p) / n);
  EXPECT_NEAR(static_cast<double>(hits) / n, p, 4.5 * se + 1e-12) << what;
}

TEST(SingleServer, ServiceFirstFrequenciesMatchLambdaAndMu) {
  SingleServer m({{0.3, 0.6}, {0.9, 0.5}, {}, RewardKind::kBounded, SlotOrder::kServiceFirst});
  const int n = 100000;
  std::vector<double> s{4, 2}, next(2 * n), rewards(n);
  Rng rng(11);
  m.sample(s, 0, n, rng, next, rewards);  // serve queue 1
  int departures = 0, arrivals2 = 0;
  for (int i = 0; i < n; ++i) {
    double d1 = next[2 * i] - s[0], d2 = next[2 * i + 1] - s[1];
    ASSERT_TRUE(d2 == 0 || d2 == 1);
    arrivals2 += d2 == 1;
    // Queue 1 changes by arrival - departure; count its departures via the joint outcome.
    ASSERT_TRUE(d1 >= -1 && d1 <= 1);
    EXPECT_DOUBLE_EQ(rewards[i], 1.0 / 7.0);
    departures += d1 == -1;
  }
  // P(d1 = -1) = mu_1 (1 - lambda_1).
  expect_binomial(departures, n, 0.9 * 0.7, "departure without arrival, queue 1");
  expect_binomial(arrivals2, n, 0.6, "arrivals to queue 2");
}

TEST(SingleServer, ServingAnEmptyQueueDoesNothingUnlessArrivalsComeFirst) {
  SingleServerParams p{{0.5, 0.5}, {1.0, 1.0}, {}, RewardKind::kBounded, SlotOrder::kServiceFirst};
  SingleServer sf(p);
  p.slot_order = SlotOrder::kArrivalsFirst;
  SingleServer af(p);
  std::vector<double> s{0, 3};
  Transitions t;
  sf.transitions(s, 0, t);
  // Service-first: queue 1 is empty at the start of the slot; an arrival stays.
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_GE(t.states[2 * i], 0.0);
  double p_q1_one = 0;
  for (std::size_t i = 0; i < t.size(); ++i) p_q1_one += t.states[2 * i] == 1 ? t.prob[i] : 0;
  EXPECT_DOUBLE_EQ(p_q1_one, 0.5);
  // Arrivals-first with mu = 1: an arriving job is served in its own slot.
  af.transitions(s, 0, t);
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_EQ(t.states[2 * i], 0.0);
}

TEST(SingleServer, CapLosesArrivalsToAFullQueue) {
  SingleServerParams p{{1.0}, {0.5}, {}, RewardKind::kBounded, SlotOrder::kServiceFirst, {}, 3};
  SingleServer m(p);
  std::vector<double> s{3};
  Transitions t;
  m.transitions(s, 0, t);
  // Service-first at the cap: completion (1/2) -> 2 + arrival = 3; no completion -> 3 + lost.
  for (std::size_t i = 0; i < t.size(); ++i) EXPECT_EQ(t.states[i], 3.0);
  double total = 0;
  for (double p : t.prob) total += p;
  EXPECT_DOUBLE_EQ(total, 1.0);
  EXPECT_TRUE(m.valid_state(std::vector<double>{3}));
  EXPECT_FALSE(m.valid_state(std::vector<double>{4}));
}

TEST(SingleServer, RewardsLoadAndNames) {
  SingleServerParams p{{0.3, 0.3}, {0.9, 0.6}, {1, 2}, RewardKind::kLinear};
  SingleServer m(p);
  std::vector<double> s{2, 3};
  EXPECT_DOUBLE_EQ(m.reward(s, 0), -8.0);
  EXPECT_DOUBLE_EQ(m.load(), 0.3 / 0.9 + 0.3 / 0.6);
  EXPECT_EQ(m.action_name(1), "serve2");
  EXPECT_FALSE(m.reward_bounds().bounded());
  EXPECT_DOUBLE_EQ(m.lyapunov(s).value(), std::sqrt(13.0));
}

std::string field_of(const ParamMap& overrides, const std::string& model = "two_queue") {
  try {
    builtin_models().create(model, overrides);
  } catch (const Error& e) {
    return e.field();
  }
  return "no error";
}

TEST(SingleServer, BadParametersNameTheirField) {
  EXPECT_EQ(field_of({{"lambda", "0,0.3"}}), "lambda[1]");
  EXPECT_EQ(field_of({{"lambda", "0.3,1.5"}}), "lambda[2]");
  EXPECT_EQ(field_of({{"mu", "0.9,nan"}}), "mu");
  EXPECT_EQ(field_of({{"mu", "0.9,1.01"}}), "mu[2]");
  EXPECT_EQ(field_of({{"lambda", "0.3,0.3,0.3"}}), "lambda");  // two_queue needs exactly 2
  EXPECT_EQ(field_of({{"lambda", "0.3,0.3"}, {"mu", "0.9"}}, "single_server"), "mu");
  EXPECT_EQ(field_of({{"reward", "quadratic"}}), "reward");
  EXPECT_EQ(field_of({{"slot_order", "random"}}), "slot_order");
  EXPECT_EQ(field_of({{"init", "1.5,0"}}), "init[1]");
  EXPECT_EQ(field_of({{"cost", "1,-1"}}), "cost[2]");
  EXPECT_EQ(field_of({{"colour", "red"}}), "model two_queue parameter");
  EXPECT_EQ(field_of({}, "three_queue"), "model");
}

// The slot as the general loop of SingleServer::sample computes it, one uniform for the service
// and then one per queue: the fixed-size fast paths must give these states bit for bit and leave
// the generator where this leaves it.
void reference_sample(const SingleServerParams& p, State s, std::size_t a, std::size_t n, Rng& rng,
                      std::vector<double>& next) {
  const std::size_t k_n = s.size();
  const double cap = p.buffer > 0 ? static_cast<double>(p.buffer) : INFINITY;
  const bool service_first = p.slot_order == SlotOrder::kServiceFirst;
  next.assign(n * k_n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    double* out = next.data() + i * k_n;
    std::copy(s.begin(), s.end(), out);
    const double completes = static_cast<double>(rng.bernoulli_below(bernoulli_threshold(p.mu[a])));
    if (service_first) out[a] -= completes * static_cast<double>(out[a] > 0);
    for (std::size_t k = 0; k < k_n; ++k) {
      out[k] += static_cast<double>(rng.bernoulli_below(bernoulli_threshold(p.lambda[k]))) *
                static_cast<double>(out[k] < cap);
    }
    if (!service_first) out[a] -= completes * static_cast<double>(out[a] > 0);
  }
}

// `queues` queues of differing rates, the first with mu = 1 (fewer outcomes than the tables
// of that many queues hold).
SingleServerParams varied_queues(std::size_t queues, SlotOrder order, std::int64_t buffer) {
  SingleServerParams p;
  p.lambda.clear();
  p.mu.clear();
  for (std::size_t k = 0; k < queues; ++k) {
    p.lambda.push_back(0.15 + 0.1 * static_cast<double>(k % 3));
    p.mu.push_back(k == 0 ? 1.0 : 0.5 + 0.1 * static_cast<double>(k % 4));
  }
  p.slot_order = order;
  p.buffer = buffer;
  return p;
}

// Calls f(model, params, s, a, trial) for 1 to 6 queues (varied_queues), both slot orders, no
// buffer and a buffer of 2, 20 random states each and every action.
template <class F>
void for_each_server_state(F&& f) {
  for (std::size_t queues = 1; queues <= 6; ++queues) {
    for (SlotOrder order : {SlotOrder::kServiceFirst, SlotOrder::kArrivalsFirst}) {
      for (std::int64_t buffer : {std::int64_t{0}, std::int64_t{2}}) {
        const SingleServerParams p = varied_queues(queues, order, buffer);
        SingleServer m(p);
        Rng states(queues * 10 + static_cast<std::size_t>(buffer));
        for (int trial = 0; trial < 20; ++trial) {
          std::vector<double> s(queues);
          for (double& x : s) x = static_cast<double>(states.below(buffer > 0 ? 3 : 5));
          for (std::size_t a = 0; a < queues; ++a) f(m, p, s, a, trial);
        }
      }
    }
  }
}

TEST(SingleServer, SamplesAreBitIdenticalToTheGeneralSlotForEveryQueueCount) {
  for_each_server_state([](const SingleServer& m, const SingleServerParams& p,
                           const std::vector<double>& s, std::size_t a, int trial) {
    const std::size_t queues = s.size();
    const std::size_t n = 1 + static_cast<std::size_t>(trial) % 9;
    Rng fast(trial + 1), slow(trial + 1);
    std::vector<double> next(n * queues), rewards(n), expected;
    m.sample(s, a, n, fast, next, rewards);
    reference_sample(p, s, a, n, slow, expected);
    ASSERT_EQ(std::memcmp(next.data(), expected.data(), next.size() * sizeof(double)), 0)
        << queues << " queues, a = " << a << ", trial " << trial;
    for (double r : rewards) ASSERT_EQ(r, m.reward(s, a));
    ASSERT_EQ(fast.next_u64(), slow.next_u64()) << "the same uniforms consumed";
  });
}

// The tabulated one-uniform draws (a guide table, padded sums) are the default's inverse CDF
// over transitions(), bit for bit and uniform for uniform: queue counts 1 to 6 (beyond four the
// default itself), both slot orders, with and without a buffer, a queue with mu = 1 (fewer
// outcomes than the tables hold), batches that are not multiples of the four-output blocks.
TEST(SingleServer, OneUniformSamplesAreTheDefaultInverseCdfBitForBit) {
  std::size_t differs = 0;
  for_each_server_state([&](const SingleServer& m, const SingleServerParams&,
                            const std::vector<double>& s, std::size_t a, int trial) {
    const std::size_t queues = s.size();
    const std::size_t n = 1 + static_cast<std::size_t>(trial) * 7 % 23;
    Rng fast(trial + 1), slow(trial + 1);
    Transitions scratch_fast, scratch_default;
    std::vector<double> next(n * queues), expected(n * queues), rewards(n), r2(n);
    m.sample_one_uniform(s, a, n, fast, next, rewards, scratch_fast);
    m.Model::sample_one_uniform(s, a, n, slow, expected, r2, scratch_default);
    ASSERT_EQ(std::memcmp(next.data(), expected.data(), next.size() * sizeof(double)), 0)
        << queues << " queues, a = " << a << ", trial " << trial;
    for (double r : rewards) ASSERT_EQ(r, m.reward(s, a));
    ASSERT_EQ(fast.next_u64(), slow.next_u64()) << "one uniform per sample";
    for (std::size_t i = 0; i < n * queues; ++i) differs += next[i] != s[i % queues];
  });
  EXPECT_GT(differs, 1000u) << "the draws move the queues";
}

// The oracle's level above its leaves: the sums read off each draw's outcome are those of the
// drawn states' values, bit for bit, from the same uniforms, for the model's own draws and one
// uniform per sample, both rewards, every queue count (beyond three or four the default), both
// slot orders, with and without a buffer, batch sizes that are not multiples of the blocks, with
// the values formed at the call and read back from a memo.
TEST(SingleServer, ValueSumsAreThoseOfTheDrawnStatesBitForBit) {
  std::set<double> values;
  for_each_server_state([&](const SingleServer&, const SingleServerParams& p,
                            const std::vector<double>& s, std::size_t a, int trial) {
    for (RewardKind kind : {RewardKind::kLinear, RewardKind::kBounded}) {
      SingleServerParams q = p;
      q.reward = kind;
      const SingleServer m(q);
      const std::size_t n = 1 + static_cast<std::size_t>(trial) * 5 % 19;
      ValueMemo memo;  // one per model
      for (int pass = 0; pass < 6; ++pass) {
        // Without a memo, then with one filled at its first call of each kind and read after.
        const bool one = pass % 2 == 1;
        SCOPED_TRACE(std::to_string(s.size()) + " queues, trial " + std::to_string(trial));
        SampleSums got;
        ASSERT_NO_FATAL_FAILURE(test_support::expect_value_sums_as_drawn(
            m, m, s, a, n, one, Rng(trial + 7 + pass), pass < 2 ? nullptr : &memo, &got));
        values.insert(got.value / static_cast<double>(n) - m.reward(s, a));
      }
    }
  });
  EXPECT_GT(values.size(), 100u) << "the next states' values vary with the draws";
}

TEST(SingleServer, BatchedMaxRewardsAreMaxRewardBitForBit) {
  for (RewardKind kind : {RewardKind::kBounded, RewardKind::kLinear}) {
    for (std::size_t queues = 1; queues <= 6; ++queues) {
      SingleServerParams p;
      p.lambda.assign(queues, 0.1);
      p.mu.assign(queues, 0.9);
      for (std::size_t k = 0; k < queues; ++k) p.cost.push_back(0.7 + 0.3 * static_cast<double>(k));
      p.reward = kind;
      SingleServer m(p);
      const std::size_t n = 13;
      std::vector<double> states(n * queues), out(n);
      Rng rng(queues);
      for (double& x : states) x = static_cast<double>(rng.below(40));
      m.max_rewards(states, n, out);
      for (std::size_t i = 0; i < n; ++i) {
        const double one = m.max_reward(State(states.data() + i * queues, queues));
        ASSERT_EQ(std::memcmp(&out[i], &one, sizeof one), 0) << queues << " queues, state " << i;
        // The base class's loop, which every other model uses.
        std::vector<double> via_base(n);
        m.Model::max_rewards(states, n, via_base);
        ASSERT_EQ(std::memcmp(&via_base[i], &one, sizeof one), 0);
      }
    }
  }
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

// With 4 queues each action's outcomes are tabulated once, with 11 (2^12 outcomes per action,
// past the table's bound) they are enumerated per call: both give mass 1, E[s'_k] = s_k +
// lambda_k [s_k < M] - mu_a [k = a] (the served queue holds a job and has room), and a full
// queue loses lambda_k per slot, for either slot order.
TEST(SingleServer, TabulatedAndEnumeratedOutcomesFollowTheClosedForms) {
  for (std::size_t queues : {4u, 11u}) {
    for (SlotOrder order : {SlotOrder::kServiceFirst, SlotOrder::kArrivalsFirst}) {
      SingleServerParams p;
      p.lambda.clear();
      p.mu.clear();
      for (std::size_t k = 0; k < queues; ++k) {
        p.lambda.push_back(0.02 + 0.01 * static_cast<double>(k));
        p.mu.push_back(0.3 + 0.05 * static_cast<double>(k));
      }
      p.slot_order = order;
      p.buffer = 4;
      SingleServer m(p);
      SCOPED_TRACE(std::to_string(queues) + " queues");
      std::vector<double> s(queues);
      for (std::size_t k = 0; k < queues; ++k) s[k] = static_cast<double>(1 + k % 4);
      Transitions t;
      const std::size_t a = 1;  // queue 2 holds 2 jobs
      ASSERT_TRUE(m.transitions(s, a, t));
      EXPECT_EQ(t.size(), std::size_t{2} << queues);
      const auto [mass, mean] = stablerl::testing::transition_moments(t, queues);
      EXPECT_NEAR(mass, 1.0, 1e-12);
      for (std::size_t k = 0; k < queues; ++k) {
        const bool full = s[k] >= 4;
        const double expected = s[k] + (full ? 0.0 : p.lambda[k]) - (k == a ? p.mu[a] : 0.0);
        EXPECT_NEAR(mean[k], expected, 1e-12) << queues << " queues, queue " << k;
        EXPECT_NEAR(t.lost[k], full ? p.lambda[k] : 0.0, 1e-12) << queues << " queues, " << k;
      }
    }
  }
}

// Without a buffer transitions() takes a branch-free path over its tables; a buffer far above
// every queue turns nothing away, so the general path must give the same outcomes bit for bit,
// for each queue count, slot order, action and an empty or busy served queue.
TEST(SingleServer, TransitionsWithoutABufferAreThoseOfABufferNeverReached) {
  for (std::size_t queues = 1; queues <= 4; ++queues) {
    for (SlotOrder order : {SlotOrder::kServiceFirst, SlotOrder::kArrivalsFirst}) {
      SingleServerParams p;
      p.lambda.clear();
      p.mu.clear();
      for (std::size_t k = 0; k < queues; ++k) {
        p.lambda.push_back(0.05 + 0.03 * static_cast<double>(k));
        p.mu.push_back(0.4 + 0.1 * static_cast<double>(k));
      }
      p.slot_order = order;
      SingleServer open(p);
      p.buffer = 1000;
      SingleServer capped(p);
      for (std::vector<double> s :
           {std::vector<double>(queues, 0.0), std::vector<double>(queues, 3.0)}) {
        s[0] = 0;  // queue 1 empty: serving it completes nothing
        for (std::size_t a = 0; a < queues; ++a) {
          Transitions x, y;
          ASSERT_TRUE(open.transitions(s, a, x));
          ASSERT_TRUE(capped.transitions(s, a, y));
          EXPECT_EQ(x.prob, y.prob) << queues << " queues, action " << a;
          EXPECT_EQ(x.states, y.states) << queues << " queues, action " << a;
          EXPECT_EQ(x.reward, y.reward);
          for (double l : x.lost) EXPECT_EQ(l, 0.0);
        }
      }
    }
  }
}

}  // namespace
}  // namespace stablerl
