// Work-conserving views: no server wastes capacity, working actions pass unchanged, and the
// planners built on the view act only with such actions.

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "models/forwarding_model.hpp"
#include "models/value_sums_check.hpp"
#include "planning/wasted_capacity.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/network_spec.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {
namespace {

using test_support::wasted_capacity;

// Every state of {0..m}^d and every action: the mapped action wastes the least any action
// can, an action that wastes nothing is its own image, and the view's tables map it alike.
void expect_work_conserving(const Model* model, const std::string& name, double m) {
  const QueueingModel& q = *model->queueing();
  const WorkConservingModel view(*model);
  const std::size_t d = model->dim(), actions = model->num_actions();
  std::vector<double> x(d, 0.0);
  std::size_t changed = 0;
  for (;;) {
    std::size_t least = SIZE_MAX;
    for (std::size_t b = 0; b < actions; ++b) least = std::min(least, wasted_capacity(q, x, b));
    for (std::size_t a = 0; a < actions; ++a) {
      const std::size_t f = work_conserving_action(q, actions, x, a);
      ASSERT_LT(f, actions);
      EXPECT_EQ(wasted_capacity(q, x, f), least) << name << " action " << a;
      if (wasted_capacity(q, x, a) == 0) EXPECT_EQ(f, a) << name;
      ASSERT_EQ(view.effective(x, a), f) << name << " action " << a;
      const auto row = view.effective_actions(x);
      ASSERT_EQ(row.size(), actions) << name;
      ASSERT_EQ(row[a], f) << name << " action " << a;
      changed += f != a;
    }
    std::size_t k = 0;
    while (k < d && ++x[k] > m) x[k++] = 0;
    if (k == d) break;
  }
  EXPECT_GT(changed, 0u) << name;
}

void expect_work_conserving(const std::string& name, double m) {
  expect_work_conserving(builtin_models().create(name).get(), name, m);
}

TEST(WorkConserving, MappedActionsWasteNoCapacity) {
  expect_work_conserving("lu_kumar", 2);
  expect_work_conserving("criss_cross_bh", 2);
  expect_work_conserving("n_model_harrison", 3);
  expect_work_conserving("dg_reentrant_6", 1);
  expect_work_conserving("two_queue", 3);
  expect_work_conserving("switch_2x2", 1);  // exclusive groups: whole actions
  // Two servers with tied and untied c mu on shared classes: the tables' order breaks ties to
  // the lower class index as best_nonempty does.
  expect_work_conserving("criss_cross_ih", 3);
  expect_work_conserving("rybko_stolyar", 2);
  expect_work_conserving("reentrant_line", 1);
  // c mu tied three ways at server 1 and two ways at server 2 (the view's table is built from
  // the reference; LargeViewsMapLikeTheReference checks the per-server tables' tie order).
  const NetworkSpec tied = parse_network_toml(R"(
name = "tied"
time = "slotted"
[[class]]
lambda = 0.1
[[class]]
lambda = 0.1
[[class]]
lambda = 0.1
cost = 2
[[server]]
mu = [0.5, 0.5, 0.25]
[[server]]
mu = [0, 0.4, 0.2]
)",
                                              "tied");
  const Network net(tied, "tied", ParamMap{});
  expect_work_conserving(&net, "tied", 2);
}

// A NaN count holds no job for the reference (neither to work on nor to switch to) and so for
// the view's table, which reads a state only as which classes hold jobs.
TEST(WorkConserving, ANaNCountHoldsNoJob) {
  for (const char* name : {"lu_kumar", "criss_cross_bh", "switch_2x2"}) {
    auto model = builtin_models().create(name);
    const WorkConservingModel view(*model);
    const std::size_t actions = model->num_actions();
    for (std::size_t nan_at = 0; nan_at < model->dim(); ++nan_at) {
      std::vector<double> x(model->dim(), 0.0), empty = x;
      x[nan_at] = NAN;
      for (std::size_t a = 0; a < actions; ++a) {
        const std::size_t f = work_conserving_action(*model->queueing(), actions, x, a);
        EXPECT_EQ(f, work_conserving_action(*model->queueing(), actions, empty, a)) << name;
        ASSERT_EQ(view.effective(x, a), f) << name << " action " << a;
      }
    }
  }
}

// Past kMaxPatternEntries (here 2^17 patterns of 17 classes at two servers) the view maps
// actions from its per-server tables: the same actions as the reference at random states.
TEST(WorkConserving, LargeViewsMapLikeTheReference) {
  std::string toml = "name = \"wide\"\ntime = \"slotted\"\n";
  std::string mu1 = "[", mu2 = "[";
  for (int k = 0; k < 17; ++k) {
    toml += fmt::format("[[class]]\nlambda = 0.01\ncost = {}\n", 1 + k % 3);
    mu1 += fmt::format("{}{}", k ? ", " : "", k < 9 ? 0.1 * (1 + k % 4) : 0.0);
    mu2 += fmt::format("{}{}", k ? ", " : "", k >= 6 ? 0.05 * (1 + k % 2) : 0.0);
  }
  toml += "[[server]]\nmu = " + mu1 + "]\n[[server]]\nmu = " + mu2 + "]\n";
  const Network net(parse_network_toml(toml, "wide"), "wide", ParamMap{});
  const WorkConservingModel view(net);
  ASSERT_GT((std::size_t{1} << net.dim()) * net.num_actions(),
            WorkConservingModel::kMaxPatternEntries);
  Rng rng(8);
  std::size_t changed = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<double> x(net.dim());
    for (double& v : x) v = rng.below(3) == 0 ? static_cast<double>(rng.below(3)) : 0.0;
    for (std::size_t a = 0; a < net.num_actions(); ++a) {
      const std::size_t f = work_conserving_action(net, net.num_actions(), x, a);
      ASSERT_EQ(view.effective(x, a), f) << "trial " << trial << " action " << a;
      ASSERT_TRUE(view.effective_actions(x).empty());
      changed += f != a;
    }
  }
  EXPECT_GT(changed, 1000u);
}

TEST(WorkConserving, TheViewSamplesTheMappedAction) {
  auto model = builtin_models().create("lu_kumar");
  const WorkConservingModel view(*model);
  // Only class 1 waits at station 1: "s1 idle" and "s1 serves the empty class 4" both act as
  // "s1 serves class 1", sample for sample on the same stream.
  // Station 2 has nothing to do, so what it is set to stays as it was.
  const std::vector<double> s{3, 0, 0, 0};
  for (std::size_t a = 0; a < model->num_actions(); ++a) {
    const std::size_t f = view.effective(s, a);
    ASSERT_EQ(model->queueing()->served_class(f, 0), 0) << model->action_name(a);
    EXPECT_EQ(model->queueing()->served_class(f, 1), model->queueing()->served_class(a, 1));
    std::vector<double> from_view(40), from_model(40), r1(10), r2(10);
    Rng g1(5, 0), g2(5, 0);
    view.sample(s, a, 10, g1, from_view, r1);
    model->sample(s, f, 10, g2, from_model, r2);
    EXPECT_EQ(from_view, from_model);
    EXPECT_EQ(r1, r2);
  }
}

// The view hands the oracle's level above its leaves to the base's batched and memoized paths:
// the sums are those of the view's own drawn states (sample() or the default one-uniform draws
// over its transitions) valued by Model's loop over the view's rewards, bit for bit and
// uniform for uniform, with and without a memo, on slotted and uniformized networks and
// two_queue, at states with empty classes.
TEST(WorkConserving, TheViewsValueSumsAreThoseOfItsDrawnStates) {
  // Model's own max_reward (the loop over the view's rewards), not the view's override.
  struct Unforwarded final : test_support::ExplicitForwardingModel {
    explicit Unforwarded(const WorkConservingModel& view) : ExplicitForwardingModel(view) {}
  };

  int checked = 0;
  for (const char* name : {"lu_kumar", "criss_cross_bh", "dg_reentrant_6", "two_queue"}) {
    auto model = builtin_models().create(name);
    const WorkConservingModel view(*model);
    const Unforwarded reference(view);
    const std::size_t d = model->dim();
    ValueMemo memo;
    Rng states(3);
    for (int trial = 0; trial < 30; ++trial) {
      std::vector<double> s(d);
      for (double& x : s) x = static_cast<double>(states.below(3));  // empty classes often
      for (std::size_t a = 0; a < model->num_actions(); ++a) {
        for (bool one : {false, true}) {
          SCOPED_TRACE(std::string(name) + ", trial " + std::to_string(trial));
          ASSERT_NO_FATAL_FAILURE(test_support::expect_value_sums_as_drawn(
              view, reference, s, a, 9, one, Rng(trial, a, one), trial % 2 ? &memo : nullptr));
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(WorkConserving, PlannersOnNetworksActOnlyWithWorkingActions) {
  auto model = builtin_models().create("lu_kumar", {{"reward", "linear"}});
  const QueueingModel& q = *model->queueing();
  auto on = policy_registry().create(*model, "greedy-grid-sparse-sampling(C=2,H=3)");
  auto off =
      policy_registry().create(*model, "greedy-grid-sparse-sampling(C=2,H=3,work_conserving=off)");
  EXPECT_EQ(on->params().at("work_conserving"), "on");
  EXPECT_EQ(off->params().at("work_conserving"), "off");
  auto single = policy_registry().create(*builtin_models().create("two_queue"), "sparse-sampling");
  EXPECT_EQ(single->params().at("work_conserving"), "off");  // the paper's setting
  Rng p1(1, 0), a1(1, 1), p2(1, 0), a2(1, 1);
  std::size_t off_wasted = 0;
  for (double x1 : {0.0, 2.0, 5.0}) {
    for (double x4 : {0.0, 1.0, 4.0}) {
      for (double x2 : {0.0, 3.0}) {
        const std::vector<double> s{x1, x2, 1, x4};
        EXPECT_EQ(wasted_capacity(q, s, on->decide(s, p1, a1).action), 0u);
        off_wasted += wasted_capacity(q, s, off->decide(s, p2, a2).action);
      }
    }
  }
  // Without the view the small tree wastes capacity somewhere (what the option is for).
  EXPECT_GT(off_wasted, 0u);
}

}  // namespace
}  // namespace stablerl
