// The closed-form greedy step of the quadratic policies against full enumeration: at every
// state of a box (or, beyond 4^6 states, at random states) of every built-in model and
// network, with and without the work-conserving view, the action valued in closed form has
// the least expected h over the explicit transitions, and is the enumeration's own action
// wherever no other action ties with it in value.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "stablerl/core/rng.hpp"
#include "stablerl/models/network_spec.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/quadratic_policy.hpp"
#include "stablerl/planning/work_conserving.hpp"

namespace stablerl {
namespace {

// E[h(s') | s, a] over the model's transitions of the action carried out.
double expected_h(const Model& m, const QuadraticValue& h, State s, std::size_t a) {
  Transitions t;
  EXPECT_TRUE(m.transitions(s, a, t));
  double v = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    v += t.prob[i] * h(State(t.states.data() + i * m.dim(), m.dim()));
  }
  return v;
}

// Coefficients of mixed signs and sizes, with a positive diagonal most of the time.
QuadraticValue random_h(std::size_t d, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<double> c(QuadraticValue::num_coefficients(d));
  for (double& x : c) x = 4 * rng.uniform() - 1.5;
  return QuadraticValue::from_coefficients(d, c);
}

struct Tally {
  std::size_t states = 0, same = 0;
};

// Compares the two methods at s; returns whether they chose the same action.
void compare_at(const Model& m, const std::shared_ptr<const WorkConservingModel>& view,
                QuadraticPolicy& fast, QuadraticPolicy& slow, const QuadraticValue& h, State s,
                Tally& tally, const std::string& what) {
  const std::size_t a = fast.act(s), b = slow.act(s);
  ++tally.states;
  if (a == b) {
    ++tally.same;
    return;
  }
  const double va = expected_h(m, h, s, view ? view->effective(s, a) : a);
  const double vb = expected_h(m, h, s, view ? view->effective(s, b) : b);
  // A tie in exact arithmetic read through two summation orders: a few ulps of the values.
  const double scale = std::max({1.0, std::fabs(va), std::fabs(vb), std::fabs(h(s))});
  EXPECT_LE(std::fabs(va - vb), 1e-11 * scale)
      << what << ": closed form " << m.action_name(a) << " (" << va << ") against "
      << m.action_name(b) << " (" << vb << ")";
}

TEST(ServerGreedy, ChoosesTheEnumerationsActionOnEveryBuiltInModelUpToTies) {
  std::vector<std::unique_ptr<Model>> models;
  for (const auto& name : builtin_models().names()) {
    if (name == "network") continue;
    auto m = builtin_models().create(name);
    if (m->has_transitions()) models.push_back(std::move(m));
  }
  std::size_t closed_form = 0;
  for (const auto& m : models) {
    const std::size_t d = m->dim();
    const bool fast_path = quadratic_decision_cost(*m, GreedyMethod::kAuto) <
                           quadratic_decision_cost(*m, GreedyMethod::kOutcomes);
    closed_form += fast_path;
    for (int with_view = 0; with_view < 2; ++with_view) {
      std::shared_ptr<const WorkConservingModel> view;
      if (with_view) {
        if (!m->queueing()) continue;
        view = std::make_shared<const WorkConservingModel>(*m);
      }
      // Enumeration costs actions x outcomes x coefficients a state: the largest networks (16,384
      // joint actions at 21 classes) get a few dozen random states and one h, the small ones
      // their whole box and three.
      const double per_state = static_cast<double>(m->num_actions()) *
                               static_cast<double>(QuadraticValue::num_coefficients(d)) *
                               static_cast<double>(2 * d + 2);
      const int random_states = static_cast<int>(std::clamp(4e7 / per_state, 20.0, 3000.0));
      const std::uint64_t seeds = per_state > 1e6 ? 1 : 3;
      for (std::uint64_t seed = 1; seed <= seeds; ++seed) {
        const QuadraticValue h = random_h(d, seed);
        QuadraticPolicy fast(*m, h, "q", {}, view, std::nullopt, GreedyMethod::kAuto);
        QuadraticPolicy slow(*m, h, "q", {}, view, std::nullopt, GreedyMethod::kOutcomes);
        const std::string what =
            m->name() + (view ? " (work-conserving)" : "") + " seed " + std::to_string(seed);
        Tally tally;
        std::vector<double> s(d, 0.0);
        if (std::pow(4.0, static_cast<double>(d)) <= 4096) {
          for (;;) {  // every state of {0..3}^d
            compare_at(*m, view, fast, slow, h, s, tally, what);
            std::size_t k = 0;
            while (k < d && s[k] == 3) s[k++] = 0;
            if (k == d) break;
            s[k] += 1;
          }
        } else {
          Rng rng(seed + 100);
          for (int i = 0; i < random_states; ++i) {
            for (double& x : s) x = std::floor(rng.uniform() * (i % 2 ? 4 : 40));
            compare_at(*m, view, fast, slow, h, s, tally, what);
          }
        }
        // Ties in value are rare with these coefficients: the same action almost everywhere.
        EXPECT_GE(tally.same, tally.states * 95 / 100) << what;
      }
    }
  }
  // The closed form is not vacuous: the uniformized networks with one server per class use it.
  EXPECT_GE(closed_form, 8u);
}

TEST(ServerGreedy, StandsAsideWhereItWouldNotBeExact) {
  // A shared class (the N-model's servers interact through its job count), slotted time and a
  // buffer cap: every action's outcomes instead.
  for (const std::string name : {"n_model_harrison", "lu_kumar", "two_queue"}) {
    auto m = builtin_models().create(name);
    EXPECT_EQ(quadratic_decision_cost(*m, GreedyMethod::kAuto),
              quadratic_decision_cost(*m, GreedyMethod::kOutcomes))
        << name;
  }
  auto criss = builtin_models().create("criss_cross_bh");
  EXPECT_LT(quadratic_decision_cost(*criss, GreedyMethod::kAuto),
            quadratic_decision_cost(*criss, GreedyMethod::kOutcomes));
  auto capped = builtin_models().create("criss_cross_bh", {{"buffer", "5"}});
  EXPECT_EQ(quadratic_decision_cost(*capped, GreedyMethod::kAuto),
            quadratic_decision_cost(*capped, GreedyMethod::kOutcomes));
}

}  // namespace
}  // namespace stablerl
