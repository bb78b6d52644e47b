// Tabular learners against the exact optimum of the same truncated MDP, and the paper's
// Section 1 claim about them: fine where the table covers the chain, lost outside it.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/q_learning.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

struct Gap {
  double max_error = 0;
  std::size_t states = 0;
};

// max |Q - Q*| over the box (every pair visited), Q* by value iteration on the same MDP.
Gap gap_to_optimum(const TabularSolution& t, const ValueIterationSolution& exact) {
  Gap g;
  for (std::size_t i = 0; i < exact.num_states(); ++i) {
    for (std::size_t a = 0; a < exact.actions; ++a) {
      EXPECT_GT(t.visits[i * t.actions + a], 0u) << "pair " << i << "," << a;
      g.max_error =
          std::max(g.max_error, std::fabs(t.q[i * t.actions + a] - exact.q[i * exact.actions + a]));
    }
    ++g.states;
  }
  return g;
}

TEST(TabularLearning, ConvergeToTheTruncatedOptimumWhereEveryPairIsTried) {
  // two_queue capped at 2 (9 states, 2 actions), gamma 0.5, uniform exploration: each pair is
  // updated about 2e6 / 18 = 1.1e5 times, so Q-learning's step size ends near
  // (1.1e5)^-0.9 = 3e-5 and its noise near sqrt(alpha / 2) sd(target) < 0.01 (rewards in
  // (0, 1], values in [0, 2]); the empirical transition probabilities have standard errors
  // below 0.0015. The Q* gaps between the two actions are of order 0.1.
  auto model = builtin_models().create("two_queue", {{"lambda", "0.4,0.3"}});
  auto box = truncate(*model, 2);
  TabularConfig c;
  c.cap = 2;
  c.gamma = 0.5;
  c.train_steps = 2000000;
  c.epsilon = 1;
  c.step_exponent = 0.9;
  const ValueIterationSolution exact = solve_discounted(*box, {0.5, 2, 1e-12});
  const TabularSolution q = train_q_learning(*box, c);
  const TabularSolution mb = train_model_based(*box, c);
  EXPECT_EQ(q.visited_states, 9u);
  const Gap gq = gap_to_optimum(q, exact), gm = gap_to_optimum(mb, exact);
  EXPECT_LT(gq.max_error, 0.01);
  EXPECT_LT(gm.max_error, 0.01);
  // A wrong Q* would be far off: the action gaps are larger than the tolerance.
  double largest_gap = 0;
  for (std::size_t i = 0; i < exact.num_states(); ++i) {
    largest_gap = std::max(largest_gap, std::fabs(exact.q[2 * i] - exact.q[2 * i + 1]));
  }
  EXPECT_GT(largest_gap, 0.05);
  // The same data in, the same table out.
  const TabularSolution again = train_q_learning(*box, c);
  EXPECT_EQ(again.q, q.q);
}

TEST(TabularLearning, UnvisitedStatesAndTheOutsideGetTheDefaultAction) {
  auto model = builtin_models().create("two_queue", {{"lambda", "0.3,0.3"}});
  auto p = policy_registry().create(*model, "q-learning(cap=30,train_steps=5000)");
  const auto& t = dynamic_cast<const TabularPolicy&>(*p).table();
  EXPECT_LT(t.visited_states, 31u * 31u);
  EXPECT_EQ(p->params().at("visited_states"), std::to_string(t.visited_states));
  Rng r1(1, 0), r2(2, 0);
  std::size_t unvisited_serving_empty = 0;
  for (double x = 0; x <= 30; ++x) {
    for (double y = 1; y <= 30; ++y) {
      const std::vector<double> s{x, y};
      const std::size_t i = t.index(s);
      if (t.visits[2 * i] + t.visits[2 * i + 1] > 0) continue;
      EXPECT_EQ(p->decide(s, r1, r2).action, 0u);
      unvisited_serving_empty += x == 0;
    }
  }
  // "the policy may end up serving empty queue": somewhere it does.
  EXPECT_GT(unvisited_serving_empty, 0u);
  for (const std::vector<double>& s : {std::vector<double>{31, 0}, std::vector<double>{0, 80}}) {
    EXPECT_EQ(p->decide(s, r1, r2).action, 0u);
  }
  auto other = policy_registry().create(*model, "q-learning(cap=5,default_action=1)");
  EXPECT_EQ(other->decide(std::vector<double>{0, 80}, r1, r2).action, 1u);
  EXPECT_THROW(policy_registry().create(*model, "q-learning(default_action=2)"), Error);
  EXPECT_THROW(policy_registry().create(*model, "q-learning(step_exponent=0.5)"), Error);
  EXPECT_THROW(policy_registry().create(*model, "model-based-q(train_start=[1,2,3])"), Error);
}

RunResult simulate(const std::string& policy, const std::vector<double>& init) {
  RunSpec spec;
  spec.model = "two_queue(lambda=[0.4,0.35])";
  spec.policy = policy;
  spec.simulation.steps = 100000;
  spec.simulation.reps = 4;
  spec.simulation.seed = 3;
  spec.simulation.every = 0;
  spec.simulation.initial_state = init;
  return run(spec);
}

TEST(TabularLearningSlow, StableWhereTheBoxHoldsTheChainUnstableFromOutsideIt) {
  // Load 0.83. Trained from empty for 2e6 steps, the cap-20 table covers where the chain goes
  // and q-learning is stable; started at (40, 40), outside its table, it serves queue 1 by
  // default forever and queue 2 grows at its arrival rate, 0.35, where MaxWeight is stable.
  const std::string q = "q-learning(cap=20,train_steps=2000000)";
  RunResult inside = simulate(q, {});
  ASSERT_TRUE(inside.stability);
  EXPECT_EQ(inside.stability->verdict, "stable") << inside.stability->reason;
  for (const std::string& p : {q, std::string("model-based-q(cap=20,train_steps=2000000)")}) {
    RunResult outside = simulate(p, {40, 40});
    ASSERT_TRUE(outside.stability);
    EXPECT_EQ(outside.stability->verdict, "unstable") << p << ": " << outside.stability->reason;
    EXPECT_NEAR(outside.stability->slope, 0.35, 0.01) << p;
  }
  RunResult mw = simulate("maxweight", {40, 40});
  ASSERT_TRUE(mw.stability);
  EXPECT_EQ(mw.stability->verdict, "stable") << mw.stability->reason;
}

}  // namespace
}  // namespace stablerl
