#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/adaptive_policy.hpp"

namespace stablerl {
namespace {

TEST(Adaptive, HalvesExactlyWhenTheNormReachesLogSquaredT) {
  EXPECT_FALSE(AdaptivePolicy::halves(0, 1e9));        // no test at t = 0
  EXPECT_TRUE(AdaptivePolicy::halves(1, 0.0));         // ln^2 1 = 0
  const double l10 = std::log(10.0) * std::log(10.0);  // 5.30
  EXPECT_TRUE(AdaptivePolicy::halves(10, l10));
  EXPECT_FALSE(AdaptivePolicy::halves(10, std::nextafter(l10, 0.0)));

  // Drive the policy along a scripted trajectory of the random walk, whose norm is |x|.
  auto m = builtin_models().create("random_walk");
  AdaptiveConfig cfg;
  cfg.h_max = 2;
  cfg.c_max = 2;
  AdaptivePolicy p(*m, cfg);
  const std::vector<double> xs{9, 0, 0, 1, 1, 2, 3, 4, 4, 5, 6};
  double delta = 1;
  std::vector<std::uint64_t> halved;
  for (std::size_t t = 0; t < xs.size(); ++t) {
    std::vector<double> s{xs[t]};
    Rng plan(1, 0, t, Task::kPlanning), act(1, 0, t, Task::kAction);
    Decision d = p.decide(s, plan, act);
    ASSERT_EQ(p.step_columns(), (std::vector<std::string>{"delta", "tau", "C", "H"}));
    EXPECT_DOUBLE_EQ(d.columns[0], delta) << t;
    EXPECT_DOUBLE_EQ(d.columns[1], std::sqrt(delta)) << t;
    const double l = t ? std::log(static_cast<double>(t)) : 0;
    const bool expect = t >= 1 && xs[t] >= l * l;
    EXPECT_EQ(p.delta() < delta, expect) << "t = " << t;
    if (expect) {
      delta /= 2;
      halved.push_back(t);
    }
  }
  EXPECT_DOUBLE_EQ(p.delta(), delta);
  // The end-of-replication report carries the same schedule.
  const PolicyReport r = p.report();
  EXPECT_EQ(r.section, "adaptive");
  EXPECT_DOUBLE_EQ(r.figures[0].second, delta);
  EXPECT_EQ(r.events[0].second, halved);
}

TEST(Adaptive, CappedScheduleFollowsItsFormulas) {
  auto m = builtin_models().create("two_queue");
  AdaptiveConfig cfg;
  cfg.h_max = 100;
  cfg.c_max = 1000;
  cfg.c0 = 0.1;
  cfg.tau_scale = 0.5;
  AdaptivePolicy p(*m, cfg);
  // delta = 1/4, gamma = 0.9: H = ceil(ln 0.25 / ln 0.9) = 14; C = ceil(0.1 * 16 * ln 4) = 3.
  ScheduledParams s = p.schedule(0.25);
  EXPECT_EQ(s.depth, 14);
  EXPECT_EQ(s.width, 3);
  EXPECT_DOUBLE_EQ(s.tau, 0.25);
  // delta = 1: both formulas give 0; the least an oracle can do is H = C = 1.
  EXPECT_EQ(p.schedule(1.0).depth, 1);
  EXPECT_EQ(p.schedule(1.0).width, 1);
  cfg.h_max = 5;
  cfg.c_max = 8;
  AdaptivePolicy capped(*m, cfg);
  EXPECT_EQ(capped.schedule(1e-3).depth, 5);
  EXPECT_EQ(capped.schedule(1e-3).width, 8);
}

TEST(Adaptive, TheoryScheduleIsLemmaOne) {
  auto m = builtin_models().create("two_queue");
  AdaptiveConfig cfg;
  cfg.schedule = DeltaSchedule::kTheory;
  AdaptivePolicy p(*m, cfg);
  ScheduledParams s = p.schedule(0.1);
  EXPECT_EQ(s.depth, 22);
  EXPECT_NEAR(static_cast<double>(s.width), 9654906, 0.5);
  EXPECT_GT(p.expected_samples_per_decision(), 1e30);  // what the cost guard refuses
}

TEST(Adaptive, BudgetBlocksHalvingsInsteadOfOverrunning) {
  auto m = builtin_models().create("two_queue");
  AdaptiveConfig cfg;
  // delta = 1/2 gives H = 3, C = 28: 56 + 56^2 = 3192 samples, within the budget; delta = 1/4
  // gives C = 50 (capped): 100 + 100^2 samples, which it is not.
  cfg.h_max = 3;
  cfg.c_max = 50;
  cfg.c0 = 10;
  cfg.budget = 5000;
  AdaptivePolicy p(*m, cfg);
  std::vector<double> s{20, 20};  // far above ln^2 t for small t
  std::uint64_t most = 0;
  for (std::uint64_t t = 0; t < 30; ++t) {
    Rng plan(1, 0, t, Task::kPlanning), act(1, 0, t, Task::kAction);
    Decision d = p.decide(s, plan, act);
    EXPECT_LE(d.samples, 5000u);
    most = std::max(most, d.samples);
  }
  EXPECT_GT(p.blocked_halvings(), 0u);
  EXPECT_EQ(most, 3192u);
  EXPECT_DOUBLE_EQ(p.delta(), 0.5);
}

TEST(Adaptive, BadSettingsNameTheirField) {
  auto m = builtin_models().create("two_queue");
  auto field_of = [&](auto&& edit) {
    AdaptiveConfig c;
    edit(c);
    try {
      AdaptivePolicy p(*m, c);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("no error");
  };
  EXPECT_EQ(field_of([](AdaptiveConfig& c) { c.delta0 = 0; }), "delta0");
  EXPECT_EQ(field_of([](AdaptiveConfig& c) { c.delta0 = 1.5; }), "delta0");
  EXPECT_EQ(field_of([](AdaptiveConfig& c) { c.h_max = 0; }), "H_max");
  EXPECT_EQ(field_of([](AdaptiveConfig& c) { c.c_max = 0; }), "C_max");
  EXPECT_EQ(field_of([](AdaptiveConfig& c) { c.oracle = "tree"; }), "oracle");
  auto lin = builtin_models().create("two_queue", {{"reward", "linear"}});
  AdaptiveConfig theory;
  theory.schedule = DeltaSchedule::kTheory;
  EXPECT_THROW(AdaptivePolicy(*lin, theory), Error);
}

}  // namespace
}  // namespace stablerl
