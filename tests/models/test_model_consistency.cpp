// DESIGN.md's one consistency test, run for every registered model (in the spirit of
// OpenSpiel's basic tests): sampled next-state frequencies match the explicit distribution,
// states stay in the state space, rewards stay within bounds, a seed fixes the trajectory, and
// the name and parameters round-trip through the registry.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>

#include "models/value_sums_check.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace {

struct Case {
  std::string model;
  ParamMap params;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (const std::string& name : builtin_models().names()) {
    // `network` has no default spec: it must be named.
    const ParamMap params = name == "network" ? ParamMap{{"spec", "criss_cross_bh"}} : ParamMap{};
    // Every action's distribution is checked by sampling: the dg lines past 12 classes (1,024
    // to 16,384 joint actions) took 20 s to minutes a test, and are dg_reentrant_6's structure
    // at more stations, which dg_reentrant_6, _9 and _12 cover.
    if (builtin_models().create(name, params)->num_actions() > 256) continue;
    out.push_back({name, params});
  }
  out.push_back({"two_queue", {{"slot_order", "arrivals-first"}, {"reward", "linear"}}});
  out.push_back({"two_queue", {{"buffer", "4"}, {"init", "4,3"}}});
  out.push_back({"single_server", {{"lambda", "0.2,0.1,0.4,0.05"}, {"mu", "1,0.5,0.9,0.3"}}});
  out.push_back({"random_walk", {{"p", "1"}}});
  out.push_back({"random_walk", {{"p", "0.6"}, {"noise", "0.5"}, {"init", "3"}}});
  return out;
}

void PrintTo(const Case& c, std::ostream* os) {
  *os << c.model << "(";
  for (const auto& [k, v] : c.params) *os << k << "=" << v << ";";
  *os << ")";
}

class ModelConsistency : public ::testing::TestWithParam<Case> {};

std::vector<double> walk_states(const Model& m) {
  // A few states along a short random path from the initial state, so that tests cover
  // nonempty and boundary states alike.
  std::vector<double> states = m.initial_state(), s = states, next(m.dim());
  double r = 0;
  Rng rng(99);
  for (int t = 0; t < 6; ++t) {
    m.sample(s, static_cast<std::size_t>(t) % m.num_actions(), 1, rng, next, {&r, 1});
    s = next;
    states.insert(states.end(), s.begin(), s.end());
  }
  return states;
}

// n draws of `sampler` from each state along a short path and each action match
// transitions() outcome by outcome.
void expect_the_explicit_distribution(
    const Model& m, const std::function<void(State, std::size_t, std::size_t, Rng&,
                                             std::span<double>, std::span<double>)>& sampler) {
  const std::size_t d = m.dim(), n = 20000;
  std::vector<double> states = walk_states(m), next(n * d), rewards(n);
  Transitions tr;
  for (std::size_t i = 0; i < states.size() / d; ++i) {
    State s(states.data() + i * d, d);
    for (std::size_t a = 0; a < m.num_actions(); ++a) {
      ASSERT_TRUE(m.transitions(s, a, tr));
      std::map<std::vector<double>, double> p;
      double total = 0;
      for (std::size_t j = 0; j < tr.size(); ++j) {
        p[std::vector<double>(tr.states.begin() + j * d, tr.states.begin() + (j + 1) * d)] +=
            tr.prob[j];
        total += tr.prob[j];
      }
      EXPECT_NEAR(total, 1.0, 1e-12);
      Rng rng(5, i, a);
      sampler(s, a, n, rng, next, rewards);
      std::map<std::vector<double>, int> counts;
      for (std::size_t k = 0; k < n; ++k) {
        std::vector<double> x(next.begin() + k * d, next.begin() + (k + 1) * d);
        ASSERT_TRUE(m.valid_state(x));
        ASSERT_TRUE(p.count(x)) << "sampled a state the distribution gives probability 0";
        EXPECT_DOUBLE_EQ(rewards[k], tr.reward);
        ++counts[x];
      }
      // Each outcome frequency is binomial(n, p): within 5 standard errors (per-outcome false
      // alarm rate below 6e-7).
      for (const auto& [x, px] : p) {
        double f = static_cast<double>(counts[x]) / n;
        EXPECT_NEAR(f, px, 5 * std::sqrt(px * (1 - px) / n) + 1e-12);
      }
    }
  }
}

TEST_P(ModelConsistency, SamplesMatchTheExplicitDistribution) {
  auto m = builtin_models().create(GetParam().model, GetParam().params);
  if (!m->has_transitions()) GTEST_SKIP() << "no explicit transitions";
  expect_the_explicit_distribution(
      *m, [&](State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) { m->sample(s, a, n, rng, next, rewards); });
}

// The planners' one-uniform draws (Model::sample_one_uniform, a model's own tables or the
// default over transitions()) have the same law.
TEST_P(ModelConsistency, OneUniformSamplesMatchTheExplicitDistribution) {
  auto m = builtin_models().create(GetParam().model, GetParam().params);
  if (!m->has_transitions() || !m->deterministic_reward()) {
    EXPECT_THROW(m->require_explicit_transitions("one_uniform"), Error);
    GTEST_SKIP() << "no explicit transitions or a random reward";
  }
  Transitions scratch;
  expect_the_explicit_distribution(*m, [&](State s, std::size_t a, std::size_t n, Rng& rng,
                                           std::span<double> next, std::span<double> rewards) {
    m->sample_one_uniform(s, a, n, rng, next, rewards, scratch);
  });
}

// The oracle's level above its leaves (Model::sample_value_sums): whatever a model overrides,
// the sums are those of the states sample() (or sample_one_uniform()) draws from the same
// uniforms, bit for bit, and consume as many uniforms; with a memo too, filled at the first
// call and read after, at states along a path with every action.
TEST_P(ModelConsistency, ValueSumsAreThoseOfTheDrawnStatesBitForBit) {
  auto m = builtin_models().create(GetParam().model, GetParam().params);
  if (!m->deterministic_reward()) GTEST_SKIP() << "a random reward";
  const std::size_t d = m->dim();
  std::vector<double> s = m->initial_state(), next(d);
  Rng path(5);
  ValueMemo memo;
  std::size_t checked = 0;
  for (int t = 0; t < 40; ++t) {
    for (std::size_t a = 0; a < m->num_actions(); ++a) {
      for (bool one : {false, true}) {
        if (one && !m->has_transitions()) continue;
        for (int pass = 0; pass < 3; ++pass) {
          const std::size_t n = pass == 0 ? 1 : 7 + 6 * static_cast<std::size_t>(pass);
          SCOPED_TRACE("step " + std::to_string(t) + ", pass " + std::to_string(pass));
          ASSERT_NO_FATAL_FAILURE(test_support::expect_value_sums_as_drawn(
              *m, *m, s, a, n, one, Rng(t, a, pass), pass == 0 ? nullptr : &memo));
          ++checked;
        }
      }
    }
    // On along the path, away from the empty state.
    const std::size_t a = static_cast<std::size_t>(path.below(m->num_actions()));
    double r = 0;
    m->sample(s, a, 1, path, next, {&r, 1});
    std::copy_n(next.begin(), d, s.begin());
  }
  EXPECT_GT(checked, 0u);
}

TEST_P(ModelConsistency, StatesValidRewardsBoundedSeedsReproducible) {
  auto m = builtin_models().create(GetParam().model, GetParam().params);
  const std::size_t d = m->dim();
  RewardBounds rb = m->reward_bounds();
  auto trajectory = [&](std::uint64_t seed) {
    std::vector<double> s = m->initial_state(), next(d), out;
    double r = 0;
    for (std::uint64_t t = 0; t < 300; ++t) {
      Rng rng(seed, 0, t);
      std::size_t a = static_cast<std::size_t>(rng.below(m->num_actions()));
      m->sample(s, a, 1, rng, next, {&r, 1});
      EXPECT_TRUE(m->valid_state(next));
      EXPECT_GE(r, rb.lo);
      EXPECT_LE(r, rb.hi);
      if (m->deterministic_reward()) {
        EXPECT_DOUBLE_EQ(r, m->reward(s, a));
      }
      out.insert(out.end(), next.begin(), next.end());
      s = next;
    }
    return out;
  };
  EXPECT_EQ(trajectory(1), trajectory(1));
  EXPECT_NE(trajectory(1), trajectory(2));
}

TEST_P(ModelConsistency, NameAndParametersRoundTrip) {
  auto m = builtin_models().create(GetParam().model, GetParam().params);
  auto again = builtin_models().create(m->name(), m->params());
  EXPECT_EQ(again->name(), m->name());
  EXPECT_EQ(again->params(), m->params());
  EXPECT_EQ(again->initial_state(), m->initial_state());
  for (std::size_t a = 0; a < m->num_actions(); ++a) {
    EXPECT_EQ(again->action_name(a), m->action_name(a));
  }
}

INSTANTIATE_TEST_SUITE_P(AllModels, ModelConsistency, ::testing::ValuesIn(cases()),
                         [](const auto& info) {
                           return info.param.model + "_" + std::to_string(info.index);
                         });

}  // namespace
}  // namespace stablerl
