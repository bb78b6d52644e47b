// The value-iteration policy off its box: lost-job charges, the non-idling rule at the edge,
// the fallback outside, and what they do to stability and cost on lu_kumar.

#include <gtest/gtest.h>

#include <cmath>

#include "planning/wasted_capacity.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

TEST(LostJobCharges, AreTheHoldingCostBehindTheCapAndAlongTheRoute) {
  // Single server, mu = (0.9, 0.6), c = (2, 1), cap 10: a lost job waits behind 10 others
  // served at full speed, (M + 1) / mu_k steps at c_k per step, and then leaves.
  auto two = truncate(*builtin_models().create(
                          "two_queue", {{"mu", "0.9,0.6"}, {"cost", "2,1"}, {"reward", "linear"}}),
                      10);
  const std::vector<double> c2 = lost_job_charges(*two, 10);
  ASSERT_EQ(c2.size(), 2u);
  EXPECT_NEAR(c2[0], 2 * 11 / 0.9, 1e-12);
  EXPECT_NEAR(c2[1], 1 * 11 / 0.6, 1e-12);
  // Lu-Kumar: class 1 (rate 0.9) then 2 (0.5), 3 (0.9), 4 (0.5), unit costs; a lost class-1
  // job also pays one full-speed service at each later class.
  auto lk = truncate(*builtin_models().create("lu_kumar", {{"reward", "linear"}}), 20);
  const std::vector<double> c4 = lost_job_charges(*lk, 20);
  ASSERT_EQ(c4.size(), 4u);
  EXPECT_NEAR(c4[0], 21 / 0.9 + 1 / 0.5 + 1 / 0.9 + 1 / 0.5, 1e-12);
  EXPECT_NEAR(c4[2], 21 / 0.9 + 1 / 0.5, 1e-12);
  EXPECT_NEAR(c4[3], 21 / 0.5, 1e-12);
  // A bounded reward is no holding cost: refused, naming the setting.
  auto bounded = truncate(*builtin_models().create("two_queue"), 10);
  try {
    lost_job_charges(*bounded, 10);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("lost_jobs"), std::string::npos) << e.what();
  }
}

using test_support::wasted_capacity;

std::vector<double> box_state(std::size_t i, std::size_t dim, std::int64_t cap) {
  std::vector<double> x(dim);
  for (std::size_t k = dim; k-- > 0;) {
    x[k] = static_cast<double>(i % static_cast<std::size_t>(cap + 1));
    i /= static_cast<std::size_t>(cap + 1);
  }
  return x;
}

TEST(ValueIterationPolicy, NonIdlingReplacesOnlyIdlingActionsAndByTheBestQ) {
  const std::int64_t cap = 6;
  std::shared_ptr<const Model> box =
      truncate(*builtin_models().create("lu_kumar", {{"reward", "linear"}}), cap);
  const QueueingModel& q = *box->queueing();
  ValueIterationConfig c{0.9, cap};
  auto with_q = std::make_shared<const ValueIterationSolution>(solve_discounted(*box, c));
  c.store_q = false;
  auto without_q = std::make_shared<const ValueIterationSolution>(solve_discounted(*box, c));
  ASSERT_TRUE(without_q->q.empty());
  ValueIterationPolicy off(with_q, box, NonIdling::kOff);
  ValueIterationPolicy every(with_q, box, NonIdling::kEverywhere);
  ValueIterationPolicy every_recomputed(without_q, box, NonIdling::kEverywhere);
  ValueIterationPolicy edge(with_q, box, NonIdling::kEdge);
  Rng r1(1, 0), r2(2, 0);
  std::size_t replaced = 0;
  for (std::size_t i = 0; i < with_q->num_states(); ++i) {
    const std::vector<double> x = box_state(i, 4, cap);
    const std::size_t raw = off.decide(x, r1, r2).action;
    ASSERT_EQ(raw, with_q->policy[i]);
    const std::size_t a = every.decide(x, r1, r2).action;
    // Q recomputed from V and the transitions picks the same replacement.
    ASSERT_EQ(every_recomputed.decide(x, r1, r2).action, a) << i;
    ASSERT_EQ(wasted_capacity(q, x, a), 0u) << "state " << i;
    if (a != raw) {
      ++replaced;
      EXPECT_GT(wasted_capacity(q, x, raw), 0u);
      // The best non-idling action by Q*.
      for (std::size_t b = 0; b < with_q->actions; ++b) {
        if (wasted_capacity(q, x, b) == 0) {
          EXPECT_LE(with_q->q[i * with_q->actions + b], with_q->q[i * with_q->actions + a] + 1e-9);
        }
      }
    }
    const bool on_edge = std::any_of(x.begin(), x.end(), [&](double v) { return v >= cap; });
    const std::size_t e = edge.decide(x, r1, r2).action;
    EXPECT_EQ(e, on_edge ? a : raw) << i;
  }
  // Blocking makes the truncated optimum idle somewhere, or the rule would be untested.
  EXPECT_GT(replaced, 0u);
}

TEST(ValueIterationPolicy, OutsideTheBoxTheFallbackPolicyActs) {
  auto model = builtin_models().create("lu_kumar", {{"reward", "linear"}});
  auto vi = policy_registry().create(*model, "value-iteration(cap=5)");
  auto mw = policy_registry().create(*model, "maxweight");
  auto nearest = policy_registry().create(*model, "value-iteration(cap=5,outside=nearest)");
  EXPECT_EQ(vi->params().at("outside"), "maxweight");
  EXPECT_EQ(vi->params().at("lost_jobs"), "charge");
  Rng r1(1, 0), r2(2, 0);
  std::size_t differs = 0;
  for (double big : {6.0, 9.0, 40.0}) {
    for (std::size_t k = 0; k < 4; ++k) {
      for (double other : {0.0, 1.0, 3.0}) {
        std::vector<double> x(4, other);
        x[k] = big;
        EXPECT_EQ(vi->decide(x, r1, r2).action, mw->decide(x, r1, r2).action);
        differs += vi->decide(x, r1, r2).action != nearest->decide(x, r1, r2).action;
      }
    }
  }
  // Inside the box the optimum acts, not MaxWeight.
  std::size_t inside_differs = 0;
  for (std::size_t i = 0; i < 6 * 6 * 6 * 6; ++i) {
    const std::vector<double> x = box_state(i, 4, 5);
    inside_differs += vi->decide(x, r1, r2).action != mw->decide(x, r1, r2).action;
  }
  EXPECT_GT(inside_differs, 0u);
  // And outside, MaxWeight is not what the nearest box state would have done.
  EXPECT_GT(differs, 0u);
  EXPECT_THROW(policy_registry().create(*model, "value-iteration(cap=5,outside=value-iteration)"),
               Error);
  EXPECT_THROW(policy_registry().create(*model, "value-iteration(cap=5,lost_jobs=sometimes)"),
               Error);
}

RunResult simulate_lu_kumar(const std::string& model, const std::string& policy) {
  RunSpec spec;
  spec.model = model;
  spec.policy = policy;
  spec.simulation.steps = 200000;
  spec.simulation.reps = 4;
  spec.simulation.seed = 26;
  spec.simulation.every = 0;
  return run(spec);
}

TEST(ValueIterationPolicySlow, LuKumarIsStableOffTheBox) {
  // The truncated optimum with free blocking and the nearest box state outside grows at about
  // the arrival rate (nothing leaves: a corner action is the unstable Lu-Kumar priority); with
  // the charge, the edge rule and MaxWeight outside, the same solve is stable.
  const std::string m = "lu_kumar(reward=linear)";
  RunResult fixed = simulate_lu_kumar(m, "value-iteration(cap=20,gamma=0.9)");
  ASSERT_TRUE(fixed.stability);
  EXPECT_EQ(fixed.stability->verdict, "stable") << fixed.stability->reason;
  RunResult old = simulate_lu_kumar(
      m, "value-iteration(cap=20,gamma=0.9,lost_jobs=block,non_idling=off,outside=nearest)");
  ASSERT_TRUE(old.stability);
  EXPECT_EQ(old.stability->verdict, "unstable") << old.stability->reason;
}

TEST(ValueIterationPolicySlow, CostsLessThanMaxWeightWhereTheBoxHoldsTheMass) {
  // At load 0.8 the cap-20 box holds nearly all the stationary mass. Difference of the two
  // time-average costs against a t bound with the fewer replications' degrees of freedom
  // (Welch's, conservatively).
  const std::string m = "lu_kumar(reward=linear,load=0.8)";
  RunResult vi = simulate_lu_kumar(m, "value-iteration(cap=20,gamma=0.99)");
  RunResult mw = simulate_lu_kumar(m, "maxweight");
  const MeanSe a = vi.aggregate.time_avg_l1, b = mw.aggregate.time_avg_l1;
  const double se = std::sqrt(a.se * a.se + b.se * b.se);
  EXPECT_LT(a.mean + student_t975(3) * se, b.mean) << "value-iteration " << a.mean << " +- " << a.se
                                                   << ", maxweight " << b.mean << " +- " << b.se;
  ASSERT_TRUE(vi.stability);
  EXPECT_EQ(vi.stability->verdict, "stable") << vi.stability->reason;
}

}  // namespace
}  // namespace stablerl
