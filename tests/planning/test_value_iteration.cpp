#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

TEST(ValueIteration, OneQueueCappedAtOneMatchesTheClosedForm) {
  // K = 1, cap 1, service-first: from 0, an arrival (lambda) moves to 1; from 1, the job
  // completes (mu) and an arrival (lambda) may refill it, so P(1 -> 0) = mu (1 - lambda).
  // Rewards 1 and 1/2. V = (I - gamma P)^-1 r solved by hand for the 2 x 2 chain.
  const double l = 0.3, mu = 0.8, g = 0.9;
  SingleServer m({{l}, {mu}, {}, RewardKind::kBounded, SlotOrder::kServiceFirst, {}, 1});
  ValueIterationSolution sol = solve_discounted(m, {g, 1, 1e-13});
  const double p01 = l, p10 = mu * (1 - l);
  // [1 - g(1-p01), -g p01; -g p10, 1 - g(1-p10)] V = [1, 1/2]
  const double a = 1 - g * (1 - p01), b = -g * p01, c = -g * p10, d = 1 - g * (1 - p10);
  const double det = a * d - b * c;
  EXPECT_NEAR(sol.v[0], (d * 1.0 - b * 0.5) / det, 1e-11);
  EXPECT_NEAR(sol.v[1], (a * 0.5 - c * 1.0) / det, 1e-11);
}

TEST(ValueIteration, BellmanFixedPointSymmetryAndBounds) {
  auto m = builtin_models().create("two_queue");
  auto box = truncate(*m, 30);
  ValueIterationSolution sol = solve_discounted(*box, {0.9, 30});
  // The tolerance is relative to max |V| (here at most 1 / (1 - gamma) = 10).
  EXPECT_LT(sol.error_bound, 1e-10 * *std::max_element(sol.v.begin(), sol.v.end()));
  EXPECT_GT(sol.error_bound, 0.0);
  Transitions tr;
  for (double x : {0.0, 3.0, 10.0}) {
    for (double y : {0.0, 1.0, 7.0}) {
      std::vector<double> s{x, y}, swapped{y, x};
      // Symmetric rates: V(x, y) = V(y, x).
      EXPECT_NEAR(sol.value(s), sol.value(swapped), 1e-9);
      EXPECT_GE(sol.value(s), 0.0);
      EXPECT_LE(sol.value(s), 10.0);
      // Bellman residual at each action.
      for (std::size_t a = 0; a < 2; ++a) {
        box->transitions(s, a, tr);
        double q = tr.reward;
        for (std::size_t j = 0; j < tr.size(); ++j) {
          q += 0.9 * tr.prob[j] * sol.value(State(tr.states.data() + 2 * j, 2));
        }
        EXPECT_NEAR(q, sol.q_value(s, a), 1e-9);
      }
      // Serving an empty queue while the other has work is never better.
      if (x == 0 && y > 0) {
        EXPECT_EQ(sol.policy[sol.index(s)], 1u);
      }
    }
  }
}

// P(the total number of jobs reaches `cap` by slot t), t = 0..T-1, for two_queue under any
// work-conserving policy: with equal service rates the total is then the one-dimensional chain
// n' = n - S + A, S ~ Bernoulli(0.9) when n > 0, A ~ Binomial(2, 0.3) (service first).
std::vector<double> total_hits_cap(int start, int cap, int horizon) {
  std::vector<double> p(static_cast<std::size_t>(cap) + 1, 0.0), next(p.size());
  p[static_cast<std::size_t>(start)] = 1;
  std::vector<double> hit;
  const double arrivals[3] = {0.49, 0.42, 0.09};
  for (int t = 0; t < horizon; ++t) {
    hit.push_back(p[static_cast<std::size_t>(cap)]);
    std::fill(next.begin(), next.end(), 0.0);
    next[static_cast<std::size_t>(cap)] = p[static_cast<std::size_t>(cap)];  // absorbing
    for (int n = 0; n < cap; ++n) {
      const double mass = p[static_cast<std::size_t>(n)];
      if (mass == 0) continue;
      for (int served = 0; served <= (n > 0 ? 1 : 0); ++served) {
        const double ps = n > 0 ? (served ? 0.9 : 0.1) : 1.0;
        for (int a = 0; a <= 2; ++a) {
          const int m = std::min(n - served + a, cap);
          next[static_cast<std::size_t>(m)] += mass * ps * arrivals[a];
        }
      }
    }
    p.swap(next);
  }
  return hit;
}

TEST(ValueIteration, CapDoesNotMatterNearTheOrigin) {
  auto m = builtin_models().create("two_queue");
  ValueIterationSolution small = solve_discounted(*truncate(*m, 25), {0.9, 25});
  ValueIterationSolution large = solve_discounted(*truncate(*m, 40), {0.9, 40});
  // The optimal policy is work-conserving (checked here on the box), so the total number of
  // jobs follows the chain of total_hits_cap whatever the split. The two boxes differ only once
  // a queue, hence the total, has reached 25; a path that first does so at slot t changes the
  // value by at most gamma^t V_max, so |V_25 - V_40| <= V_max sum_t (1 - gamma) gamma^t
  // P(total hit 25 by t) (summation by parts). That bound is 9e-13 at the origin (the values
  // differ by 0 there) and 2.3e-5 at (12, 3) (they differ by 4.2e-9), where gamma^(25 - q_max)
  // V_max said 0.7 and 1.1.
  for (double x = 0; x < 25; ++x) {
    for (double y = 0; y < 25; ++y) {
      if ((x == 0) != (y == 0)) {
        const std::vector<double> s{x, y};
        EXPECT_EQ(small.policy[small.index(s)], x > 0 ? 0u : 1u) << x << "," << y;
      }
    }
  }
  for (auto s : std::vector<std::vector<double>>{{0, 0}, {2, 1}, {4, 4}, {12, 3}}) {
    const std::vector<double> hit = total_hits_cap(static_cast<int>(s[0] + s[1]), 25, 3000);
    double bound = 0;
    for (std::size_t t = 0; t < hit.size(); ++t) {
      bound += 10 * (1 - 0.9) * std::pow(0.9, static_cast<double>(t)) * hit[t];
    }
    const double diff = std::fabs(small.value(s) - large.value(s));
    // Plus what value iteration's own stopping rule leaves (its certified sup-norm bounds).
    EXPECT_LE(diff, bound + small.error_bound + large.error_bound) << s[0] << "," << s[1];
  }
}

TEST(ValueIteration, LinearRewardPolicyIsTheCMuRule) {
  auto m = builtin_models().create("two_queue",
                                   {{"reward", "linear"}, {"cost", "1,2"}, {"mu", "0.9,0.6"}});
  ValueIterationSolution sol = solve_discounted(*truncate(*m, 40), {0.9, 40});
  for (double x = 0; x <= 10; ++x) {
    for (double y = 0; y <= 10; ++y) {
      if (x == 0 && y == 0) continue;
      std::vector<double> s{x, y};
      EXPECT_EQ(sol.policy[sol.index(s)], y > 0 ? 1u : 0u) << x << "," << y;
    }
  }
}

TEST(ValueIteration, RefusesModelsAndBoxesItCannotSolve) {
  auto m = builtin_models().create("two_queue");
  // Untruncated: next states leave the box.
  EXPECT_THROW(solve_discounted(*m, {0.9, 5}), Error);
  auto walk = builtin_models().create("random_walk", {{"noise", "0.3"}});
  EXPECT_THROW(solve_discounted(*walk, {0.9, 5}), Error);
  auto big = builtin_models().create(
      "single_server", {{"lambda", "0.1,0.1,0.1,0.1,0.1,0.1"}, {"mu", "1,1,1,1,1,1"}});
  try {
    solve_discounted(*truncate(*big, 200), {0.9, 200});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "cap");
  }
  EXPECT_THROW(solve_discounted(*truncate(*m, 5), {1.0, 5}), Error);
}

}  // namespace
}  // namespace stablerl
