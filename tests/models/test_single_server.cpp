#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"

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

}  // namespace
}  // namespace stablerl
