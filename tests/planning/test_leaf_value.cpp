// Leaf values V-hat against exact solutions: the exact V* as the leaf makes a depth-1 oracle an
// unbiased estimate of Q*; a rollout leaf estimates the base policy's exact discounted value
// within its stated truncation bound; the fluid leaf's closed form is the sum it stands for;
// common random numbers lower the variance of Q differences without moving their mean.

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/planner_policy.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/sparse_sampling.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

constexpr double kGamma = 0.9;

// V-hat from a table on the box (a solved V* or an evaluated V^pi).
class TableLeaf final : public LeafValue {
 public:
  explicit TableLeaf(std::shared_ptr<const ValueIterationSolution> sol) : sol_(std::move(sol)) {}
  std::string kind() const override { return "table"; }
  double value(State s, Rng&) override { return sol_->value(s); }
  ParamMap params() const override { return {{"leaf", "table"}}; }
  std::unique_ptr<LeafValue> clone() const override { return std::make_unique<TableLeaf>(sol_); }

 private:
  std::shared_ptr<const ValueIterationSolution> sol_;
};

struct Moments {
  double n = 0, sum = 0, sum_sq = 0;
  void add(double x) {
    n += 1;
    sum += x;
    sum_sq += x * x;
  }
  double mean() const { return sum / n; }
  double var() const { return std::max(0.0, (sum_sq - n * mean() * mean()) / (n - 1)); }
  double se() const { return std::sqrt(var() / n); }
};

struct Box {
  std::unique_ptr<Model> model;
  std::shared_ptr<const Model> box;
  std::shared_ptr<const ValueIterationSolution> solution;
};

Box two_queue_box(const ParamMap& params = {}) {
  Box b;
  b.model = builtin_models().create("two_queue", params);
  b.box = truncate(*b.model, 40);
  b.solution = std::make_shared<const ValueIterationSolution>(
      solve_discounted(*b.box, ValueIterationConfig{kGamma, 40}));
  return b;
}

// Q-hat - Q* at depth 1 with the given leaf, over `seeds` calls, per (state, action).
std::vector<Moments> depth_one_errors(Oracle& oracle, const ValueIterationSolution& ref,
                                      const std::vector<std::vector<double>>& states, int seeds) {
  std::vector<Moments> err(states.size() * 2);
  for (std::size_t i = 0; i < states.size(); ++i) {
    for (int seed = 0; seed < seeds; ++seed) {
      Rng rng(static_cast<std::uint64_t>(seed), i, 7, Task::kPlanning);
      const auto& est = oracle.estimate(states[i], rng);
      for (std::size_t a = 0; a < 2; ++a) err[i * 2 + a].add(est.q[a] - ref.q_value(states[i], a));
    }
  }
  return err;
}

const std::vector<std::vector<double>> kStates{{2, 1}, {5, 3}, {0, 4}};
constexpr int kSeeds = 30;

TEST(LeafValue, ExactValueAsLeafMakesDepthOneUnbiasedForQStar) {
  Box b = two_queue_box();
  const double t = testing::t_multiplier(kSeeds, 2 * kStates.size());
  auto leaf = std::make_shared<const TableLeaf>(b.solution);
  SparseSamplingConfig vc{64, 1, kGamma, false};
  vc.leaf = leaf;
  SparseSamplingOracle vanilla(*b.box, vc);
  GridOracleConfig gc;
  gc.width = 64;
  gc.depth = 1;
  gc.gamma = kGamma;
  gc.leaf = leaf;
  GridOracle grid(*b.box, gc);
  for (Oracle* o : {static_cast<Oracle*>(&vanilla), static_cast<Oracle*>(&grid)}) {
    for (const Moments& m : depth_one_errors(*o, *b.solution, kStates, kSeeds)) {
      EXPECT_LE(std::fabs(m.mean()), t * m.se() + 1e-9) << o->kind();
      EXPECT_GT(m.se(), 0) << o->kind();  // the samples are random: not a constant
    }
  }
  // The paper's zero leaf at depth 1 is R(s, a) alone: far from Q* (the test can fail).
  SparseSamplingOracle zero(*b.box, {64, 1, kGamma, false});
  for (const Moments& m : depth_one_errors(zero, *b.solution, kStates, 4)) {
    EXPECT_GT(std::fabs(m.mean()), 1.0);
  }
}

// V^pi on the box by iterating V = r + gamma P_pi V to machine precision.
std::vector<double> evaluate_discounted(const Model& box, const ValueIterationSolution& shape,
                                        Policy& pi) {
  const std::size_t n = shape.num_states(), d = box.dim();
  std::vector<std::vector<double>> states(n);
  std::vector<Transitions> tr(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> s(d);
    std::size_t rest = i;
    for (std::size_t k = d; k-- > 0;) {
      s[k] = static_cast<double>(rest % static_cast<std::size_t>(shape.cap + 1));
      rest /= static_cast<std::size_t>(shape.cap + 1);
    }
    Rng unused(0);
    const std::size_t a = pi.decide(s, unused, unused).action;
    EXPECT_TRUE(box.transitions(s, a, tr[i]));
    states[i] = s;
  }
  std::vector<double> v(n, 0.0), next(n);
  for (int it = 0; it < 400; ++it) {
    for (std::size_t i = 0; i < n; ++i) {
      double acc = 0;
      for (std::size_t j = 0; j < tr[i].size(); ++j) {
        acc += tr[i].prob[j] * v[shape.index(State(tr[i].states.data() + j * d, d))];
      }
      next[i] = tr[i].reward + kGamma * acc;
    }
    v.swap(next);
  }
  return v;
}

TEST(LeafValue, RolloutLeafEstimatesThePolicyValueWithinItsBound) {
  for (const char* reward : {"bounded", "linear"}) {
    Box b = two_queue_box({{"reward", reward}});
    auto pi = policy_registry().create(*b.box, "priority:2,1");
    const std::vector<double> exact = evaluate_discounted(*b.box, *b.solution, *pi);
    RolloutLeaf leaf(*b.box, pi->clone(), 150, 1, kGamma);
    const int n = 3000;
    const double t = testing::t_multiplier(n, 2 * kStates.size());
    for (std::size_t i = 0; i < kStates.size(); ++i) {
      Moments m;
      for (int r = 0; r < n; ++r) {
        Rng rng(static_cast<std::uint64_t>(r), i, 3, Task::kTest);
        m.add(leaf.value(kStates[i], rng));
      }
      const double bound = leaf.tail_bound(kStates[i]);
      EXPECT_GT(bound, 0);
      EXPECT_LT(bound, 1e-4 * std::max(1.0, std::fabs(exact[b.solution->index(kStates[i])])));
      EXPECT_NEAR(m.mean(), exact[b.solution->index(kStates[i])], t * m.se() + bound)
          << reward << " at state " << i;
    }
    // A rollout that stops early misses gamma^L V^pi: 5 steps fall far outside the bound.
    RolloutLeaf short_leaf(*b.box, pi->clone(), 5, 1, kGamma);
    Moments m;
    for (int r = 0; r < 200; ++r) {
      Rng rng(static_cast<std::uint64_t>(r), 9, 3, Task::kTest);
      m.add(short_leaf.value(kStates[1], rng));
    }
    EXPECT_GT(std::fabs(m.mean() - exact[b.solution->index(kStates[1])]), 10 * m.se()) << reward;
  }
}

TEST(LeafValue, FluidClosedFormIsTheSumItStandsFor) {
  for (double gamma : {0.5, 0.9, 0.99}) {
    for (double x : {0.0, 1.0, 7.0, 30.5}) {
      for (double d : {-0.7, -0.1, -0.03, 0.0, 0.2}) {
        double brute = 0, w = 1;
        for (int t = 0; t < 20000; ++t) {
          brute += w * std::max(0.0, x + d * t);
          w *= gamma;
        }
        EXPECT_NEAR(fluid_discounted_sum(x, d, gamma), brute, 1e-9 * std::max(1.0, brute))
            << gamma << " " << x << " " << d;
      }
    }
  }
}

double brute_fluid(double x, double d, double gamma) {
  double sum = 0, w = 1;
  for (int t = 0; t < 20000; ++t) {
    sum += w * std::max(0.0, x + d * t);
    w *= gamma;
  }
  return sum;
}

TEST(LeafValue, FluidLeafFollowsTheBestActionsMeanDrift) {
  // Serving class a drifts it by lambda_a - mu_a (away from 0), the other by its lambda.
  auto m = builtin_models().create(
      "single_server",
      {{"lambda", "0.2,0.1"}, {"mu", "0.5,0.45"}, {"reward", "linear"}, {"cost", "1,2"}});
  const Params p = leaf_params().resolve({{"leaf", "fluid"}}, "test");
  auto proto = make_leaf(*m, p, kGamma);
  ASSERT_TRUE(proto);
  auto leaf = proto->clone();
  EXPECT_EQ(leaf->params().at("fluid_form"), "closed");
  Rng rng(1);
  for (const std::vector<double>& s : {std::vector<double>{10, 4}, {3, 9}, {0, 2}}) {
    const double serve1 = -(brute_fluid(s[0], s[0] > 0 ? 0.2 - 0.5 : 0.2, kGamma) +
                            2 * brute_fluid(s[1], 0.1, kGamma));
    const double serve2 = -(brute_fluid(s[0], 0.2, kGamma) +
                            2 * brute_fluid(s[1], s[1] > 0 ? 0.1 - 0.45 : 0.1, kGamma));
    EXPECT_NEAR(leaf->value(s, rng), std::max(serve1, serve2), 1e-9 * std::fabs(serve1));
  }
  // The bounded reward has no closed form: the summed path, in the reward's own units.
  auto bounded = builtin_models().create(
      "single_server",
      {{"lambda", "0.2,0.1"}, {"mu", "0.5,0.45"}, {"reward", "bounded"}, {"cost", "1,2"}});
  auto summed = make_leaf(*bounded, p, kGamma)->clone();
  EXPECT_EQ(summed->params().at("fluid_form"), "summed");
  const double v = summed->value(std::vector<double>{10, 4}, rng);
  EXPECT_GT(v, 0);
  EXPECT_LT(v, 1 / (1 - kGamma));
  // Frozen: R(s) / (1 - gamma).
  auto frozen = make_leaf(*m, leaf_params().resolve({{"leaf", "frozen"}}, "test"), kGamma)->clone();
  EXPECT_DOUBLE_EQ(frozen->value(std::vector<double>{10, 4}, rng), -(10 + 2 * 4) / (1 - kGamma));
  EXPECT_EQ(make_leaf(*m, leaf_params().resolve({}, "test"), kGamma), nullptr);  // zero
}

TEST(LeafValue, RolloutPolicyMustNotPlan) {
  auto m = builtin_models().create("two_queue");
  const Params p = leaf_params().resolve(
      {{"leaf", "rollout"}, {"rollout_policy", "sparse-sampling(C=2,H=2)"}}, "test");
  try {
    make_leaf(*m, p, kGamma);
    FAIL() << "a planning base policy was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rollout_policy"), std::string::npos) << e.what();
  }
}

// Var(Q(s, 0) - Q(s, 1)) over seeds, with and without common random numbers.
struct DiffStats {
  Moments plain, crn;
};

DiffStats q_difference(const Model& m, const std::string& oracle, const ParamMap& params, State s,
                       int seeds) {
  DiffStats st;
  for (bool crn : {false, true}) {
    ParamMap given = params;
    given["crn"] = crn ? "true" : "false";
    auto o = builtin_oracles().create(m, ComponentSpec{oracle, given, ""});
    for (int seed = 0; seed < seeds; ++seed) {
      Rng rng(static_cast<std::uint64_t>(seed), 0, 11, Task::kPlanning);
      const auto& est = o->estimate(s, rng);
      (crn ? st.crn : st.plain).add(est.q[0] - est.q[1]);
    }
  }
  return st;
}

TEST(LeafValue, CommonRandomNumbersShrinkTheVarianceOfQDifferences) {
  auto two_queue = builtin_models().create(
      "two_queue",
      {{"lambda", "0.2,0.1"}, {"mu", "0.3,0.95"}, {"cost", "1,2"}, {"reward", "linear"}});
  auto network = builtin_models().create("network", {{"spec", "criss_cross_ih"}});
  const int seeds = 200;
  struct Case {
    const Model* model;
    std::string oracle;
    ParamMap params;
    std::vector<double> state;
  };
  const std::vector<Case> cases{
      {two_queue.get(), "vanilla", {{"C", "8"}, {"H", "3"}}, {5, 3}},
      {two_queue.get(), "grid", {{"C", "8"}, {"H", "6"}}, {5, 3}},
      {two_queue.get(),
       "vanilla",
       {{"C", "8"}, {"H", "1"}, {"leaf", "rollout"}, {"rollout_steps", "60"}},
       {5, 3}},
      {network.get(), "grid", {{"C", "8"}, {"H", "6"}}, {6, 4, 5}},
  };
  // F(199, 199) upper 1% point is about 1.39: a ratio below 1/1.39 is a significant drop.
  for (const Case& c : cases) {
    const DiffStats st = q_difference(*c.model, c.oracle, c.params, c.state, seeds);
    const double ratio = st.crn.var() / st.plain.var();
    EXPECT_LT(ratio, 1 / 1.39) << c.model->name() << " " << c.oracle;
    const double se = std::sqrt(st.crn.se() * st.crn.se() + st.plain.se() * st.plain.se());
    const double t = testing::t_multiplier(seeds, cases.size());
    EXPECT_LE(std::fabs(st.crn.mean() - st.plain.mean()), t * se)
        << c.model->name() << " " << c.oracle;
    std::cout << c.model->name() << " " << c.oracle << ": var(Q0 - Q1) " << st.plain.var() << " -> "
              << st.crn.var() << " with crn (x" << ratio << ")\n";
  }
}

// The decisions an oracle gets right at equal samples: the argmax of its Q against the argmax of
// the exact H-step Q^H of the box (finite-horizon value iteration), over the states near the
// empty corner where the exact gap (0.6 to 2.1 here) is small enough for noise to matter.
TEST(LeafValue, CommonRandomNumbersGetMoreDecisionsRight) {
  const ParamMap params{
      {"lambda", "0.2,0.1"}, {"mu", "0.3,0.95"}, {"cost", "1,2"}, {"reward", "linear"}};
  auto model = builtin_models().create("two_queue", params);
  auto box = truncate(*model, 40);
  const std::int64_t depth = 4;
  ValueIterationConfig vc{kGamma, 40};
  vc.horizon = depth;
  const ValueIterationSolution exact = solve_discounted(*box, vc);
  std::vector<std::vector<double>> states;
  for (double x = 0; x <= 12; ++x) {
    for (double y = 0; y <= 12; ++y) {
      const std::vector<double> s{x, y};
      const double gap = std::fabs(exact.q_value(s, 0) - exact.q_value(s, 1));
      if (gap > 1e-6 && gap < 2.5) states.push_back(s);
    }
  }
  ASSERT_GE(states.size(), 5u);
  double right[2] = {0, 0}, total = 0;
  for (bool crn : {false, true}) {
    auto o = builtin_oracles().create(
        *box,
        ComponentSpec{"vanilla",
                      {{"C", "4"}, {"H", "4"}, {"gamma", "0.9"}, {"crn", crn ? "true" : "false"}},
                      ""});
    for (std::size_t i = 0; i < states.size(); ++i) {
      const std::size_t best = exact.q_value(states[i], 1) > exact.q_value(states[i], 0);
      for (int seed = 0; seed < 100; ++seed) {
        Rng rng(static_cast<std::uint64_t>(seed), i, 13, Task::kPlanning);
        const auto& est = o->estimate(states[i], rng);
        right[crn] += (est.q[1] > est.q[0]) == (best == 1);
        if (crn) total += 1;
      }
    }
  }
  const double p0 = right[0] / total, p1 = right[1] / total;
  // Two-proportion z test at 1% (one-sided), each decision an independent Bernoulli trial.
  const double pooled = (right[0] + right[1]) / (2 * total);
  const double se = std::sqrt(2 * pooled * (1 - pooled) / total);
  std::cout << "decisions right at C = 4, H = 4 on " << states.size() << " close states: " << p0
            << " without crn, " << p1 << " with\n";
  EXPECT_GT(p1 - p0, 2.33 * se);
}

// The rollout policy's Q at a root is the base policy's exact Q^pi(s, a) = R(s, a) + gamma
// E V^pi(s'), within sampling noise and the rollouts' truncation bound; its decisions are
// therefore the policy-improvement step, whose average cost is below the base policy's.
TEST(RolloutPolicy, QEstimatesAreTheBasePolicysQ) {
  Box b = two_queue_box(
      {{"lambda", "0.2,0.1"}, {"mu", "0.3,0.95"}, {"cost", "1,2"}, {"reward", "linear"}});
  auto base = policy_registry().create(*b.box, "priority:1,2");
  const std::vector<double> v = evaluate_discounted(*b.box, *b.solution, *base);
  // The rollout policy's Q: the vanilla oracle at depth 1 with the rollout leaf.
  auto policy = policy_registry().create(
      *b.box,
      "greedy-sparse-sampling(C=16,H=1,gamma=0.9,leaf=rollout,crn=true,rollout_steps=150,"
      "rollout_policy=\"priority:1,2\")");
  auto* planner = dynamic_cast<PlannerPolicy*>(policy.get());
  ASSERT_NE(planner, nullptr);
  EXPECT_EQ(planner->params().at("rollout_policy"), "priority:1,2");
  const int seeds = 20;
  const double t = testing::t_multiplier(seeds, 2 * kStates.size());
  RolloutLeaf leaf(*b.box, base->clone(), 150, 1, kGamma);
  Transitions tr;
  for (std::size_t i = 0; i < kStates.size(); ++i) {
    const State s = kStates[i];
    std::vector<Moments> err(2);
    for (int seed = 0; seed < seeds; ++seed) {
      Rng rng(static_cast<std::uint64_t>(seed), i, 5, Task::kPlanning);
      const auto& est = planner->oracle().estimate(s, rng);
      for (std::size_t a = 0; a < 2; ++a) {
        ASSERT_TRUE(b.box->transitions(s, a, tr));
        double q = tr.reward;
        for (std::size_t j = 0; j < tr.size(); ++j) {
          q += kGamma * tr.prob[j] * v[b.solution->index(State(tr.states.data() + j * 2, 2))];
        }
        err[a].add(est.q[a] - q);
      }
    }
    // Children are within one job of s: the tail bound there covers them.
    std::vector<double> far{s[0] + 1, s[1] + 1};
    const double tail = kGamma * leaf.tail_bound(far);
    for (const Moments& m : err) {
      EXPECT_LE(std::fabs(m.mean()), t * m.se() + tail + 1e-9) << "state " << i;
    }
  }
}

TEST(RolloutPolicy, KeepsTheBaseActionUnlessTheBestClearsTheMargin) {
  auto m = builtin_models().create(
      "two_queue",
      {{"lambda", "0.2,0.1"}, {"mu", "0.3,0.95"}, {"cost", "1,2"}, {"reward", "linear"}});
  auto base = policy_registry().create(*m, "priority:1,2");
  auto stubborn = policy_registry().create(
      *m, "rollout(C=4,rollout_steps=30,margin=1e9,rollout_policy=\"priority:1,2\")");
  auto greedy = policy_registry().create(
      *m, "rollout(C=4,rollout_steps=30,margin=0,rollout_policy=\"priority:1,2\")");
  auto normal =
      policy_registry().create(*m, "rollout(C=4,rollout_steps=30,rollout_policy=\"priority:1,2\")");
  EXPECT_EQ(normal->name(), "rollout");
  int greedy_differs = 0, normal_differs = 0, stubborn_differs = 0;
  for (double x = 0; x <= 6; ++x) {
    for (double y = 0; y <= 6; ++y) {
      const std::vector<double> s{x, y};
      Rng r1(static_cast<std::uint64_t>(x * 7 + y), 0, 1, Task::kPlanning), r2 = r1, r3 = r1;
      Rng a1(1), a2(1), a3(1), a4(1);
      const std::size_t b = base->decide(s, a1, a1).action;
      stubborn_differs += stubborn->decide(s, r1, a2).action != b;
      greedy_differs += greedy->decide(s, r2, a3).action != b;
      normal_differs += normal->decide(s, r3, a4).action != b;
    }
  }
  // c mu says serve class 2 wherever it holds jobs: the plain argmax leaves the base there,
  // and the margin keeps it only where the rollouts cannot tell; a huge margin leaves it only
  // where all C paired differences agree exactly (zero spread: no noise to guard against).
  EXPECT_GT(greedy_differs, 10);
  EXPECT_GT(normal_differs, 5);
  EXPECT_LE(normal_differs, greedy_differs);
  EXPECT_LT(stubborn_differs, normal_differs);
}

TEST(RolloutPolicy, ImprovesOnItsBasePolicy) {
  // Serving class 1 first is the wrong priority here (c mu = 0.3 against 1.9); one step of
  // improvement over it moves toward c mu.
  auto average_cost = [](const std::string& policy) {
    RunSpec spec;
    spec.model = "two_queue(lambda=[0.15,0.1],mu=[0.3,0.95],cost=[1,2],reward=linear)";
    spec.policy = policy;
    spec.simulation.steps = 5000;
    spec.simulation.reps = 8;
    spec.simulation.seed = 4;
    spec.simulation.every = 0;
    return run(spec).aggregate.mean_reward;
  };
  const MeanSe base = average_cost("priority:1,2");
  const MeanSe improved =
      average_cost("rollout(C=4,gamma=0.95,rollout_steps=50,rollout_policy=\"priority:1,2\")");
  const double se = std::sqrt(base.se * base.se + improved.se * improved.se);
  EXPECT_GT(improved.mean - base.mean, testing::t_multiplier(8) * se)
      << "base " << base.mean << " improved " << improved.mean;
}

}  // namespace
}  // namespace stablerl
