// The quadratic policies: h's algebra, the rules they reduce to, work conservation, and the
// cross-entropy search against the exact optimum of a truncated chain.

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <string>

#include "models/forwarding_model.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/interrupted.hpp"
#include "stablerl/core/rng.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/quadratic_policy.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "stablerl/planning/work_conserving.hpp"
#include "stats.hpp"

namespace stablerl {
namespace {

TEST(QuadraticValue, EvaluatesTheUpperTriangleRowByRow) {
  // h = 1 x + 2 y + 3 z + 4 x^2 + 5 xy + 6 xz + 7 y^2 + 8 yz + 9 z^2
  const QuadraticValue h = QuadraticValue::from_coefficients(3, {1, 2, 3, 4, 5, 6, 7, 8, 9});
  const double x = 2, y = -1, z = 3;
  const double s[] = {x, y, z};
  EXPECT_DOUBLE_EQ(h(State(s, 3)), 1 * x + 2 * y + 3 * z + 4 * x * x + 5 * x * y + 6 * x * z +
                                       7 * y * y + 8 * y * z + 9 * z * z);
  EXPECT_EQ(h.coefficients(), (std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8, 9}));
  const QuadraticValue d = QuadraticValue::diagonal({2, 5});
  EXPECT_EQ(d.coefficients(), (std::vector<double>{0, 0, 2, 0, 5}));
  try {
    (void)QuadraticValue::from_coefficients(3, {1, 2, 3});
    FAIL() << "accepted 3 coefficients for a 3-dimensional state";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "coefficients");
    EXPECT_NE(std::string(e.what()).find("9 for a 3-dimensional state"), std::string::npos)
        << e.what();
  }
}

// Two classes on one server, linear cost with c mu = (0.6, 1.5): the c-mu rule (class 2 first)
// is optimal; the start sum_k c_k q_k^2 serves class 1 once c_1 mu_1 (2 q_1 - 1) passes
// c_2 mu_2 (2 q_2 - 1), which costs more. Everything on the box {0..40}^2, where the average
// cost of each policy is exact (relative value iteration).
struct TwoClassCase {
  std::unique_ptr<Model> model = builtin_models().create(
      "two_queue",
      {{"lambda", "0.3,0.2"}, {"mu", "0.6,0.5"}, {"cost", "1,3"}, {"reward", "linear"}});
  std::unique_ptr<Model> box = truncate(*model, 40);
  AverageConfig exact{40};
  double cost_of(const QuadraticValue& h) const {
    QuadraticPolicy p(*box, h, "quadratic", {});
    return -evaluate_average(*box, exact, [&](State s) { return p.act(s); });
  }
};

TEST(PolicySearch, ClosesMostOfTheGapToTheExactOptimum) {
  TwoClassCase c;
  const QuadraticValue start = QuadraticValue::diagonal({1, 3});
  PolicySearchConfig config;
  config.rounds = 6;
  config.population = 20;
  config.train_steps = 20000;
  const PolicySearchResult r = search_quadratic(*c.box, start, config);
  const double optimum = -solve_average(*c.box, c.exact).gain;
  const double before = c.cost_of(start), after = c.cost_of(r.value);
  // The case is not trivial: the start is 30% above the optimum here.
  ASSERT_GT(before, optimum * 1.2) << before << " vs " << optimum;
  // The search (on sampled runs, not on the exact costs) must close 95% of the gap; it finds
  // the c-mu rule itself at this seed, so the exact cost equals the optimum.
  EXPECT_LE(after, optimum + 0.05 * (before - optimum))
      << "optimum " << optimum << ", start " << before << ", trained " << after;
  // What the search reports of its own validation agrees: better than the start there.
  EXPECT_GT(r.final_reward, r.start_reward);
  EXPECT_EQ(r.evaluations, 1 + config.rounds * config.population + 2);
}

// With B = 0, h = w.q: serving class k lowers E[h(s')] by w_k mu_k where q_k > 0, so the policy
// is the index rule argmax w_k mu_k over the nonempty classes: c-mu when w = c. Checked at every
// state of a box against the cmu rule (distinct c_k mu_k, so no ties).
TEST(QuadraticPolicy, ALinearHIsTheCMuRuleAtEveryState) {
  const ParamMap params{{"lambda", "0.2,0.2,0.2"}, {"mu", "0.9,0.5,0.7"}, {"cost", "1,3,2"}};
  auto m = builtin_models().create("single_server", params);
  auto quadratic = policy_registry().create(*m, "quadratic(coefficients=1,3,2,0,0,0,0,0,0)");
  auto cmu = policy_registry().create(*m, "cmu");
  Rng rng(1);
  std::size_t served = 0;
  for (int a = 0; a <= 5; ++a)
    for (int b = 0; b <= 5; ++b)
      for (int c = 0; c <= 5; ++c) {
        const double s[] = {double(a), double(b), double(c)};
        const std::size_t mine = quadratic->decide(State(s, 3), rng, rng).action;
        if (a + b + c == 0) continue;  // nothing to serve: any action is as good
        EXPECT_EQ(mine, cmu->decide(State(s, 3), rng, rng).action) << a << "," << b << "," << c;
        ++served;
      }
  EXPECT_EQ(served, 215u);
}

// With an outside h, the policy is the inside h's where ||s||_1 <= level and the outside h's
// beyond, state by state on a box: here two index rules that disagree everywhere both queues
// hold jobs (c-mu weights 1,3,2 inside, 3,1,1 outside).
TEST(QuadraticPolicy, ActsByTheOutsideHBeyondItsLevel) {
  const ParamMap params{{"lambda", "0.2,0.2,0.2"}, {"mu", "0.9,0.5,0.7"}, {"cost", "1,3,2"}};
  auto m = builtin_models().create("single_server", params);
  auto inside = policy_registry().create(*m, "quadratic(coefficients=1,3,2,0,0,0,0,0,0)");
  auto outside = policy_registry().create(*m, "quadratic(coefficients=3,1,1,0,0,0,0,0,0)");
  auto both = policy_registry().create(
      *m, "quadratic(coefficients=1,3,2,0,0,0,0,0,0,outside=3,1,1,0,0,0,0,0,0,outside_level=6)");
  Rng rng(1);
  std::size_t beyond = 0, differ = 0;
  for (int a = 0; a <= 6; ++a)
    for (int b = 0; b <= 6; ++b)
      for (int c = 0; c <= 6; ++c) {
        const double s[] = {double(a), double(b), double(c)};
        const State x(s, 3);
        const bool far = a + b + c > 6;
        const std::size_t expected = (far ? outside : inside)->decide(x, rng, rng).action;
        EXPECT_EQ(both->decide(x, rng, rng).action, expected) << a << "," << b << "," << c;
        beyond += far;
        differ += inside->decide(x, rng, rng).action != outside->decide(x, rng, rng).action;
      }
  EXPECT_GT(beyond, 100u);
  EXPECT_GT(differ, 100u);  // the two rules do disagree, so the check above can fail
  // Either without the other is refused, naming the one given.
  for (const std::string spec :
       {"quadratic(outside=3,1,1,0,0,0,0,0,0)", "quadratic(outside_level=6)"}) {
    try {
      (void)policy_registry().create(*m, spec);
      FAIL() << "accepted " << spec;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("outside and outside_level together"), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW((void)policy_registry().create(*m, "quadratic(outside=1,2,outside_level=6)"), Error);
}

// Whatever h, on a network the policy acts through the work-conserving view: no server idles,
// or serves an empty class, while a class it can serve holds jobs; checked at every state of a
// box for coefficients of both signs (a negative linear part rewards idling without the view).
TEST(QuadraticPolicy, NeverWastesAServerOnANetwork) {
  for (const std::string name : {"n_model_harrison", "criss_cross_bh"}) {
    auto m = builtin_models().create(name);
    const QueueingModel& q = *m->queueing();
    const std::size_t d = m->dim();
    std::vector<double> c(QuadraticValue::num_coefficients(d));
    for (std::size_t i = 0; i < c.size(); ++i) c[i] = i % 3 == 0 ? -5.0 : 0.5 * double(i);
    std::string spec = "quadratic(coefficients=";
    for (std::size_t i = 0; i < c.size(); ++i) spec += (i ? "," : "") + format_double(c[i]);
    auto p = policy_registry().create(*m, spec + ")");
    Rng rng(1);
    std::vector<double> s(d, 0.0);
    std::size_t checked = 0;
    for (;;) {
      const std::size_t a = p->decide(s, rng, rng).action;
      EXPECT_EQ(wasted_servers(q, s, a), 0u) << name << " action " << m->action_name(a);
      ++checked;
      std::size_t k = 0;
      while (k < d && s[k] == 4) s[k++] = 0;
      if (k == d) break;
      s[k] += 1;
    }
    EXPECT_EQ(checked, static_cast<std::size_t>(std::pow(5, d)));
  }
}

// The control variates of the search read the policy's transitions of the action it chose:
// they must be model.transitions(s, act(s)) at every state, also where an action valued after
// the best one is worse (its transitions must not replace the chosen ones).
TEST(QuadraticPolicy, KeepsTheTransitionsOfTheChosenAction) {
  for (const std::string name : {"criss_cross_bh", "n_model_harrison"}) {
    auto m = builtin_models().create(name);
    auto view = std::make_shared<const WorkConservingModel>(*m);
    const std::size_t d = m->dim();
    std::vector<double> c(QuadraticValue::num_coefficients(d));
    for (std::size_t i = 0; i < c.size(); ++i) c[i] = 1.0 + 0.3 * double(i % 4);
    // The outcomes path keeps them (the closed form values no outcomes: the search then asks
    // the model).
    QuadraticPolicy p(*m, QuadraticValue::from_coefficients(d, c), "quadratic", {}, view,
                      std::nullopt, GreedyMethod::kOutcomes);
    std::vector<double> s(d, 0.0);
    Transitions expected;
    std::size_t not_last = 0;
    for (;;) {
      const std::size_t a = p.act(s);
      ASSERT_TRUE(m->transitions(s, a, expected));
      EXPECT_EQ(p.chosen_transitions().prob, expected.prob) << name;
      EXPECT_EQ(p.chosen_transitions().states, expected.states) << name;
      EXPECT_EQ(p.chosen_transitions().reward, expected.reward) << name;
      not_last += a != view->effective(s, m->num_actions() - 1);
      std::size_t k = 0;
      while (k < d && s[k] == 4) s[k++] = 0;
      if (k == d) break;
      s[k] += 1;
    }
    EXPECT_GT(not_last, 0u) << name << ": the best was always the last action valued";
  }
}

// A search small enough for the fast tests: 2 rounds of 6 candidates, 3,000 steps each.
PolicySearchConfig small_search() {
  PolicySearchConfig c;
  c.rounds = 2;
  c.population = 6;
  c.train_steps = 3000;
  return c;
}

// With fallback (the default) the search's result acts by its start beyond the start's peak,
// a level the start's validation run reached; without it, by the trained h everywhere. The
// recorded outside and outside_level, given back to `quadratic`, reproduce the planner's
// actions, inside and beyond the level.
TEST(PolicySearch, FallsBackToItsStartBeyondItsPeakAndRecordsIt) {
  auto m = builtin_models().create("criss_cross_bh");
  auto view = std::make_shared<const WorkConservingModel>(*m);
  PolicySearchConfig config = small_search();
  const QuadraticValue start = QuadraticValue::diagonal({1, 1, 1});
  const PolicySearchResult with = search_quadratic(*m, start, config, view);
  ASSERT_TRUE(with.outside.has_value());
  EXPECT_EQ(with.outside->h.coefficients(), start.coefficients());
  EXPECT_GT(with.outside->level, 0);
  EXPECT_TRUE(std::isfinite(with.outside->level));
  config.fallback = false;
  EXPECT_FALSE(search_quadratic(*m, start, config, view).outside.has_value());

  auto planner =
      policy_registry().create(*m, "policy-search(rounds=2,population=6,train_steps=3000)");
  const ParamMap rec = planner->params();
  ASSERT_TRUE(rec.count("outside") && rec.count("outside_level"));
  const double level = std::stod(rec.at("outside_level"));
  auto again = policy_registry().create(
      *m, "quadratic(coefficients=[" + rec.at("trained_coefficients") + "],outside=[" +
              rec.at("outside") + "],outside_level=" + rec.at("outside_level") + ")");
  auto trained_only = policy_registry().create(
      *m, "quadratic(coefficients=[" + rec.at("trained_coefficients") + "])");
  Rng rng(1);
  std::size_t beyond = 0, differ_beyond = 0;
  for (int a = 0; a <= 30; a += 3)
    for (int b = 0; b <= 30; b += 3)
      for (int c = 0; c <= 30; c += 3) {
        const double s[] = {double(a), double(b), double(c)};
        const State x(s, 3);
        const std::size_t mine = planner->decide(x, rng, rng).action;
        EXPECT_EQ(again->decide(x, rng, rng).action, mine) << a << "," << b << "," << c;
        if (a + b + c > level) {
          ++beyond;
          differ_beyond += trained_only->decide(x, rng, rng).action != mine;
        }
      }
  EXPECT_GT(beyond, 100u) << "level " << level;
  EXPECT_GT(differ_beyond, 0u) << "the fallback changed no action beyond the level";
}

// Candidates run as parallel tasks on streams keyed by (seed, round, candidate): the search
// finds the same coefficients on 1 and on 2 threads, bit for bit.
TEST(PolicySearch, IsTheSameOnAnyThreadCount) {
  auto m = builtin_models().create("n_model_harrison");
  auto view = std::make_shared<const WorkConservingModel>(*m);
  PolicySearchConfig config = small_search();
  PolicySearchResult r[2];
  for (int t = 0; t < 2; ++t) {
    tbb::task_arena arena(t + 1);
    arena.execute([&] {
      r[t] = search_quadratic(*m, QuadraticValue::diagonal({3, 1}), config, view);
    });
  }
  EXPECT_EQ(r[0].value.coefficients(), r[1].value.coefficients());
  EXPECT_EQ(r[0].final_reward, r[1].final_reward);
  EXPECT_EQ(r[0].start_reward, r[1].start_reward);
  EXPECT_GT(r[0].refits, 0) << "the covariance path was not exercised";
  // Another seed is another search.
  config.seed = 2;
  EXPECT_NE(search_quadratic(*m, QuadraticValue::diagonal({3, 1}), config, view).start_reward,
            r[0].start_reward);
}

// Restarts: search k runs on the streams of seed + k and every finalist is valued on seed's
// validation stream, so k = 0 is the single search, the start is the same run, and the result
// is the best finalist of all of them: never below the single search on that stream, and where
// it differs from it, strictly above. validation_steps = 4 x train_steps is the default.
TEST(PolicySearch, RestartsKeepTheBestFinalistOfEverySearchOnOneValidationStream) {
  auto m = builtin_models().create("n_model_harrison");
  auto view = std::make_shared<const WorkConservingModel>(*m);
  const QuadraticValue start = QuadraticValue::diagonal({3, 1});
  PolicySearchConfig config = small_search();
  const PolicySearchResult one = search_quadratic(*m, start, config, view);
  config.validation_steps = 4 * config.train_steps;
  const PolicySearchResult same = search_quadratic(*m, start, config, view);
  EXPECT_EQ(same.value.coefficients(), one.value.coefficients());
  EXPECT_EQ(same.final_reward, one.final_reward);
  config.validation_steps = 0;
  bool moved = false;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    config.seed = seed;
    config.restarts = 1;
    const PolicySearchResult single = search_quadratic(*m, start, config, view);
    config.restarts = 3;
    const PolicySearchResult best = search_quadratic(*m, start, config, view);
    EXPECT_EQ(best.start_reward, single.start_reward) << "seed " << seed;
    EXPECT_EQ(best.evaluations, 1 + 3 * config.rounds * config.population + 3 * 2);
    EXPECT_GE(best.final_reward, single.final_reward) << "seed " << seed;
    if (best.value.coefficients() != single.value.coefficients()) {
      moved = true;
      EXPECT_GT(best.final_reward, single.final_reward) << "seed " << seed;
    }
    EXPECT_GE(best.refits, single.refits);  // the refits of all three searches
    // The record: every round of the three searches, every finalist's validation reading (the
    // first search's two are the single search's, on the same stream), and the result's reward
    // the best of those and the start's.
    const auto rounds = static_cast<std::size_t>(3 * config.rounds);
    ASSERT_EQ(best.round_best.size(), rounds);
    ASSERT_EQ(best.round_median.size(), rounds);
    ASSERT_EQ(best.round_spread.size(), rounds);
    for (std::size_t i = 0; i < rounds; ++i) {
      EXPECT_GE(best.round_best[i], best.round_median[i]) << "round " << i;
      EXPECT_TRUE(std::isfinite(best.round_spread[i]) && best.round_spread[i] > 0);
    }
    ASSERT_EQ(best.finalist_rewards.size(), 6u);
    ASSERT_EQ(single.finalist_rewards.size(), 2u);
    EXPECT_EQ(best.finalist_rewards[0], single.finalist_rewards[0]);
    EXPECT_EQ(best.finalist_rewards[1], single.finalist_rewards[1]);
    const double top =
        *std::max_element(best.finalist_rewards.begin(), best.finalist_rewards.end());
    EXPECT_EQ(best.final_reward, std::max(best.start_reward, top));
  }
  EXPECT_TRUE(moved) << "no restart found a better finalist than the first search";
  // A longer validation is another run of the start, so another reading of it.
  config.seed = 1;
  config.restarts = 1;
  config.validation_steps = 8 * config.train_steps;
  EXPECT_NE(search_quadratic(*m, start, config, view).start_reward, one.start_reward);
}

// Validation reruns: the start and every finalist run again on further streams, and the
// result is the best mean over its runs. Nothing before that changes (the same finalists and
// first readings), each mean differs from its first reading (so the reruns ran on other
// events), the result's reward is the best mean, all of it is the same on 1 and on 2 threads,
// and on some seed the means choose another finalist than the first stream does.
TEST(PolicySearch, ValidationRerunsChooseByTheMeanOverStreamsOfTheirOwn) {
  auto m = builtin_models().create("n_model_harrison");
  auto view = std::make_shared<const WorkConservingModel>(*m);
  const QuadraticValue start = QuadraticValue::diagonal({3, 1});
  PolicySearchConfig config = small_search();
  config.restarts = 2;
  const PolicySearchResult once = search_quadratic(*m, start, config, view);
  EXPECT_TRUE(std::isnan(once.start_mean));
  EXPECT_TRUE(once.finalist_means.empty());
  config.validation_reruns = 2;
  PolicySearchResult r[2];
  for (int t = 0; t < 2; ++t) {
    tbb::task_arena arena(t + 1);
    arena.execute([&] { r[t] = search_quadratic(*m, start, config, view); });
  }
  EXPECT_EQ(r[0].value.coefficients(), r[1].value.coefficients());
  EXPECT_EQ(r[0].finalist_means, r[1].finalist_means);
  const PolicySearchResult& again = r[0];
  EXPECT_EQ(again.start_reward, once.start_reward);
  EXPECT_EQ(again.finalist_rewards, once.finalist_rewards);
  EXPECT_EQ(again.evaluations, once.evaluations + 5 * 2);
  ASSERT_EQ(again.finalist_means.size(), 4u);
  EXPECT_TRUE(std::isfinite(again.start_mean));
  EXPECT_NE(again.start_mean, again.start_reward) << "no rerun on another stream";
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_TRUE(std::isfinite(again.finalist_means[k]));
    EXPECT_NE(again.finalist_means[k], again.finalist_rewards[k]) << "no rerun on another stream";
  }
  // The index of the best of the start (-1) and the finalists, the earlier on a tie.
  auto best_of = [](double start_value, const std::vector<double>& finalist_values) {
    std::int64_t best = -1;
    double value = start_value;
    for (std::size_t k = 0; k < finalist_values.size(); ++k) {
      if (finalist_values[k] > value) {
        value = finalist_values[k];
        best = static_cast<std::int64_t>(k);
      }
    }
    return std::pair{best, value};
  };
  const auto [chosen, mean] = best_of(again.start_mean, again.finalist_means);
  EXPECT_EQ(again.final_reward, mean);
  const std::int64_t first = best_of(once.start_reward, once.finalist_rewards).first;
  if (chosen < 0) {
    EXPECT_EQ(again.value.coefficients(), start.coefficients());
  } else if (chosen == first) {
    EXPECT_EQ(again.value.coefficients(), once.value.coefficients());
  } else {
    EXPECT_NE(again.value.coefficients(), once.value.coefficients());
  }
  bool moved = chosen != first;
  for (std::uint64_t seed = 2; seed <= 8 && !moved; ++seed) {
    config.seed = seed;
    const PolicySearchResult s = search_quadratic(*m, start, config, view);
    moved = best_of(s.start_mean, s.finalist_means).first !=
            best_of(s.start_reward, s.finalist_rewards).first;
  }
  EXPECT_TRUE(moved) << "the reruns never changed the choice";
}

// `planner` is policy-search with 200 candidates per round, two searches and 2,000,000-step
// validation runs, and every other setting policy-search's (resolved: nothing trains); built,
// its defaults reach the search (two searches' candidates and four finalists counted).
TEST(PolicySearch, ThePlannerIsPolicySearchWithTheRecommendedDefaults) {
  auto m = builtin_models().create("two_queue");
  auto texts = [&](const std::string& spec) {
    return policy_registry().resolve(*m, parse_component_spec(spec, "policy")).params.texts();
  };
  const ParamMap planner = texts("planner"), search = texts("policy-search");
  EXPECT_EQ(planner.at("population"), "200");
  EXPECT_EQ(planner.at("restarts"), "2");
  EXPECT_EQ(planner.at("validation_steps"), "2000000");
  EXPECT_EQ(search.at("population"), "50");
  EXPECT_EQ(search.at("restarts"), "1");
  EXPECT_EQ(search.at("validation_steps"), "0");
  EXPECT_EQ(texts("planner(population=50,restarts=1,validation_steps=0)"), search);
  const PolicySearchConfig recommended = planner_config();
  EXPECT_NO_THROW(recommended.validate());
  EXPECT_EQ(recommended.population, 200);
  EXPECT_EQ(recommended.restarts, 2);
  EXPECT_EQ(recommended.validation_steps, 2000000u);
  auto built = policy_registry().create(
      *m, "planner(rounds=1,population=5,train_steps=100,validation_steps=10)");
  // The start, 2 searches x 1 round x 5 candidates, and each search's last mean and best.
  EXPECT_EQ(built->params().at("train_evaluations"), "15");
  EXPECT_EQ(policy_registry()
                .create(*m, "policy-search(rounds=1,population=5,train_steps=100)")
                ->params()
                .at("train_evaluations"),
            "8");
}

// The start's mean over its validation runs, against runs made by hand: the start acting
// alone (no divergence limit, nothing outside, as its first run) for a warm-up of a tenth and
// then validation_steps on validation stream j = Rng(seed, 0, j), plain scores. Stream 0 by
// hand is the search's start_reward; the mean is that and streams 1 and 2, in that order.
TEST(PolicySearch, TheStartsMeanIsItsFirstRunAndItsRerunsAveraged) {
  auto m = builtin_models().create("n_model_harrison");
  auto view = std::make_shared<const WorkConservingModel>(*m);
  const QuadraticValue start = QuadraticValue::diagonal({3, 1});
  PolicySearchConfig config = small_search();
  config.shadow = false;
  config.validation_reruns = 2;
  config.seed = 3;
  const PolicySearchResult r = search_quadratic(*m, start, config, view);
  const std::uint64_t steps = 4 * config.train_steps;
  auto by_hand = [&](std::uint64_t stream) {
    QuadraticPolicy policy(*m, start, "quadratic", {}, view, std::nullopt);
    Rng rng(config.seed, 0, stream, Task::kTest);
    std::vector<double> s = m->initial_state(), next(m->dim());
    double reward = 0, sum = 0;
    for (std::uint64_t t = 0; t < steps / 10 + steps; ++t) {
      m->sample(s, policy.act(s), 1, rng, next, std::span<double>(&reward, 1));
      s.swap(next);
      if (t >= steps / 10) sum += reward;
    }
    return sum / static_cast<double>(steps);
  };
  const double first = by_hand(0);
  EXPECT_EQ(r.start_reward, first);
  EXPECT_EQ(r.start_mean, (first + by_hand(1) + by_hand(2)) / 3);
}

// n_model_harrison claiming that R lies in [-1, 0]: every controlled mean (near -47) is then
// outside R's range, a failed fit, and a failed fit scores -infinity (its plain mean would be
// ranked against controlled means). So the start, every candidate and every finalist score
// -infinity, no round refits and the result is the start; with plain scores the same model
// searches as usual.
class MisboundedModel : public test_support::ExplicitForwardingModel {
 public:
  using ExplicitForwardingModel::ExplicitForwardingModel;
  RewardBounds reward_bounds() const override { return {-1, 0}; }
  std::vector<double> initial_state() const override { return inner().initial_state(); }
};

TEST(PolicySearch, APathWhoseControlVariatesFitFailedLoses) {
  auto inner = builtin_models().create("n_model_harrison");
  const MisboundedModel m(*inner);
  const QuadraticValue start = QuadraticValue::diagonal({3, 1});
  PolicySearchConfig config = small_search();
  const PolicySearchResult failed = search_quadratic(m, start, config);
  EXPECT_EQ(failed.start_reward, -INFINITY);
  EXPECT_EQ(failed.final_reward, -INFINITY);
  EXPECT_EQ(failed.refits, 0);
  EXPECT_EQ(failed.value.coefficients(), start.coefficients());
  // Nothing refitted, so the Gaussian kept its starting spread; every reading is -infinity.
  ASSERT_EQ(failed.round_spread.size(), static_cast<std::size_t>(config.rounds));
  for (std::size_t i = 0; i < failed.round_spread.size(); ++i) {
    EXPECT_EQ(failed.round_spread[i], 1.0);
    EXPECT_EQ(failed.round_best[i], -INFINITY);
  }
  EXPECT_EQ(failed.finalist_rewards, std::vector<double>(2, -INFINITY));
  config.shadow = false;
  const PolicySearchResult plain = search_quadratic(m, start, config);
  EXPECT_TRUE(std::isfinite(plain.start_reward));
  EXPECT_GT(plain.refits, 0);
}

// A stop request (SIGINT in a sweep or experiment) ends the search with Interrupted, through the
// library call and through the registry's PolicyContext.
TEST(PolicySearch, StopsWhenAskedTo) {
  auto m = builtin_models().create("n_model_harrison");
  std::atomic<bool> stop{true};
  PolicySearchConfig config;
  config.rounds = 1;
  config.population = 5;
  config.train_steps = 100000;
  config.stop = &stop;
  EXPECT_THROW((void)search_quadratic(*m, QuadraticValue::diagonal({3, 1}), config), Interrupted);
  PolicyContext context;
  context.stop = &stop;
  EXPECT_THROW((void)policy_registry().create(*m, "planner", {}, context), Interrupted);
  stop = false;
  config.train_steps = 100;
  EXPECT_NO_THROW((void)search_quadratic(*m, QuadraticValue::diagonal({3, 1}), config));
}

// A start near the top of the double range (search_quadratic takes it; the registry refuses
// coefficients above 1e150) with a wide spread has a variance past the double range: no
// direction is explored, no candidate acts on infinite coefficients, and the start comes back.
TEST(PolicySearch, AGaussianBeyondTheDoubleRangeKeepsItsStart) {
  auto m = builtin_models().create("n_model_harrison");
  PolicySearchConfig config;
  config.rounds = 2;
  config.population = 5;
  config.train_steps = 100;
  config.spread = 1e10;
  const QuadraticValue start = QuadraticValue::diagonal({1e300, 1e300});
  const PolicySearchResult r = search_quadratic(*m, start, config);
  EXPECT_EQ(r.value.coefficients(), start.coefficients());
  EXPECT_EQ(r.final_reward, r.start_reward);
  // The start, 2 x 5 candidates (each the start) and both finalists.
  EXPECT_EQ(r.evaluations, 13);
}

// Bad settings are refused naming the setting, before anything is simulated.
TEST(PolicySearch, RefusesBadSettingsNamingThem) {
  auto m = builtin_models().create("two_queue");
  auto field_of = [&](const std::string& spec) {
    try {
      (void)policy_registry().create(*m, spec);
    } catch (const Error& e) {
      return e.field() + ": " + e.what();
    }
    return std::string("accepted");
  };
  EXPECT_EQ(field_of("quadratic(coefficients=1,2)").rfind("coefficients: ", 0), 0u)
      << field_of("quadratic(coefficients=1,2)");
  EXPECT_NE(field_of("quadratic(coefficients=1,2)").find("5 values for two_queue"),
            std::string::npos);
  EXPECT_EQ(field_of("policy-search(population=4)").find("accepted"), std::string::npos);
  EXPECT_NE(field_of("policy-search(population=4)").find("population"), std::string::npos);
  EXPECT_NE(field_of("policy-search(rounds=0)").find("rounds"), std::string::npos);
  EXPECT_NE(field_of("policy-search(coefficients=1)").find("coefficients"), std::string::npos);
  auto workload = builtin_models().create("workload");
  try {
    (void)policy_registry().create(*workload, "quadratic");
    FAIL() << "a model without transitions was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("explicit transitions"), std::string::npos) << e.what();
  }
  // The same refusals when a spec is only resolved (validate_run, sweeps, experiments check
  // every run this way before the first starts), and the guards on size.
  auto resolve_field = [&](const Model& model, const std::string& spec) {
    try {
      (void)policy_registry().resolve(model, parse_component_spec(spec, "policy"));
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("accepted");
  };
  EXPECT_EQ(resolve_field(*m, "quadratic(coefficients=1,2)"), "coefficients");
  EXPECT_EQ(resolve_field(*m, "policy-search(coefficients=1,2,3)"), "coefficients");
  EXPECT_EQ(resolve_field(*m, "planner(train_steps=5)"), "train_steps");
  EXPECT_EQ(resolve_field(*m, "quadratic(coefficients=0,0,0,0,0)"), "coefficients");
  EXPECT_EQ(resolve_field(*m, "quadratic(coefficients=0,0,1e200,0,1)"), "coefficients");
  EXPECT_EQ(resolve_field(*m, "quadratic(coefficients=0,0,1e150,0,1)"), "accepted");
  EXPECT_EQ(resolve_field(*m, "planner(train_steps=10000000000,rounds=1000)"), "train_steps");
  // 16 queues: 2^17 arrival and service outcomes per action, 16 actions per decision.
  std::string lambda, mu;
  for (int k = 0; k < 16; ++k) {
    lambda += std::string(k ? "," : "") + "0.01";
    mu += std::string(k ? "," : "") + "0.9";
  }
  auto wide = builtin_models().create("single_server", {{"lambda", lambda}, {"mu", mu}});
  EXPECT_EQ(resolve_field(*wide, "planner"), "train_steps");
  PolicyContext tight;
  tight.budget = 1000;
  try {
    (void)policy_registry().resolve(*wide, parse_component_spec("quadratic", "policy"), {}, tight);
    FAIL() << "one decision of 2 million outcomes passed a budget of 1000";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "budget") << e.what();
  }
  PolicySearchConfig bad;
  bad.train_steps = 5;
  EXPECT_THROW((void)search_quadratic(*m, QuadraticValue::diagonal({1, 1}), bad), Error);
  bad = {};
  bad.spread = 0;
  EXPECT_THROW((void)search_quadratic(*m, QuadraticValue::diagonal({1, 1}), bad), Error);
  // The field a library call refuses `config` for ("accepted" if it runs).
  const auto search_field = [&](const PolicySearchConfig& config) {
    try {
      (void)search_quadratic(*m, QuadraticValue::diagonal({1, 1}), config);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("accepted");
  };
  bad = {};
  bad.fallback_scale = 0;  // a fallback level of 0 x the start's peak
  EXPECT_EQ(search_field(bad), "fallback_scale");
  EXPECT_EQ(resolve_field(*m, "planner(restarts=0)"), "restarts");
  EXPECT_EQ(resolve_field(*m, "planner(restarts=65)"), "restarts");
  EXPECT_EQ(resolve_field(*m, "planner(validation_steps=9)"), "validation_steps");
  EXPECT_EQ(resolve_field(*m, "planner(validation_steps=-1)"), "validation_steps");
  EXPECT_EQ(resolve_field(*m, "planner(validation_steps=0,restarts=2)"), "accepted");
  for (const std::int64_t restarts : {std::int64_t{0}, PolicySearchConfig::kMaxRestarts + 1}) {
    bad = {};
    bad.restarts = restarts;
    EXPECT_EQ(search_field(bad), "restarts") << restarts;
  }
  bad = {};
  bad.validation_steps = 9;
  EXPECT_EQ(search_field(bad), "validation_steps");
  EXPECT_EQ(resolve_field(*m, "planner(fallback_scale=0)"), "fallback_scale");
  EXPECT_EQ(resolve_field(*m, "planner(fallback_scale=nan)"), "fallback_scale");
}

// The recommended planner (planner_config()) against the exact optimum of the truncated chain (its
// policy simulated on the same streams) and against MaxWeight and the search's start, 16 x
// 1,000,000 events: it beats both, and its excess over the optimum is at most `within` (relative)
// with 95% confidence, each comparison a paired t interval over the replications.
void expect_near_the_optimum(const std::string& model, const std::string& optimum_spec,
                             double within) {
  auto m = builtin_models().create(model);
  auto trained = policy_registry().create(*m, "planner");
  auto start = policy_registry().create(*m, "quadratic");
  auto optimal = policy_registry().create(*m, optimum_spec);
  auto maxweight = policy_registry().create(*m, "maxweight");
  SimulationConfig c;
  c.steps = 1000000;
  c.warmup = 100000;
  c.reps = 16;
  c.every = 0;
  c.record_norms = false;
  auto costs = [&](const Policy& p) {
    std::vector<double> out;
    for (const ReplicationResult& r : simulate(*m, p, c).reps) out.push_back(-r.mean_reward);
    return out;
  };
  const std::vector<double> mine = costs(*trained), first = costs(*start), best = costs(*optimal),
                            mw = costs(*maxweight);
  // Mean of a - b and the half-width of its 95% t interval.
  auto paired = [](const std::vector<double>& a, const std::vector<double>& b) {
    double mean = 0, var = 0;
    for (std::size_t i = 0; i < a.size(); ++i) mean += (a[i] - b[i]) / double(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) var += std::pow(a[i] - b[i] - mean, 2);
    const double se = std::sqrt(var / double(a.size() - 1) / double(a.size()));
    return std::pair{mean, testing::t_multiplier(a.size(), 1, 0.05) * se};
  };
  double optimum = 0;
  for (double v : best) optimum += v / double(best.size());
  const auto [over_start, over_start_ci] = paired(first, mine);
  EXPECT_GT(over_start - over_start_ci, 0)
      << model << ": start - trained = " << over_start << " +- " << over_start_ci;
  const auto [over_mw, over_mw_ci] = paired(mw, mine);
  EXPECT_GT(over_mw - over_mw_ci, 0)
      << model << ": maxweight - trained = " << over_mw << " +- " << over_mw_ci;
  const auto [gap, gap_ci] = paired(mine, best);
  std::printf(
      "%s: optimum %.4g; trained - optimal %.3g +- %.3g; start - trained %.3g +- %.3g; "
      "maxweight - trained %.3g +- %.3g\n",
      model.c_str(), optimum, gap, gap_ci, over_start, over_start_ci, over_mw, over_mw_ci);
  EXPECT_LE(gap + gap_ci, within * optimum)
      << model << ": trained - optimal = " << gap << " +- " << gap_ci << " at optimum " << optimum;
}

// 7 minutes under AddressSanitizer; the fast tests above run the same code paths there.
#if defined(__SANITIZE_ADDRESS__)
#define SKIP_UNDER_ASAN() GTEST_SKIP() << "a statistical test of results, run in the release build"
#else
#define SKIP_UNDER_ASAN() (void)0
#endif

// End to end on Harrison's N-model, where the optimum is known (45.85 by relative value
// iteration): the trained policy against its own start (sum_k c_k q_k^2, about 4% above the
// optimum), MaxWeight and the optimal policy of the truncated chain. Different policies still
// queue differently on the same events, so with 4 replications a paired interval is about 3%
// of the cost wide here; with 16 the test asks that the optimum's lead be below 2% (issue 9's
// bound) with 95% confidence (measured: -0.34 +- 0.54 at an optimum of 47.0 on these streams;
// policy-search's defaults -0.31 +- 0.57, and -0.30 +- 0.41 with the search's plain scores).
TEST(PolicySearchSlow, BeatsItsStartAndComesWithinTwoPercentOfTheOptimumOnTheNModel) {
  SKIP_UNDER_ASAN();
  expect_near_the_optimum("n_model_harrison", "value-iteration(average=true,cap=100)", 0.02);
}

// Criss-cross in balanced heavy traffic: the optimum feeds station 2 only while its queue is
// below a threshold that grows slowly with q_1, a curve that needs several coefficients of B to
// move together. Within 1%, issue 9's bound for the criss-cross regimes: the trained policy is
// at -0.021 +- 0.087 of the optimum's 15.14 (policy-search's defaults -0.046 +- 0.114, and
// -0.002 +- 0.097 with plain scores); that search with a diagonal Gaussian at 0.128 +- 0.074
// fails it (and the defaults before it, 8 rounds of 20, stopped 5% above).
TEST(PolicySearchSlow, FindsTheSwitchingCurveOfTheHeavyCrissCross) {
  SKIP_UNDER_ASAN();
  expect_near_the_optimum("criss_cross_bh", "value-iteration(average=true,cap=60)", 0.01);
}

// Criss-cross in imbalanced heavy traffic: the optimum keeps feeding station 2 below a
// threshold in q_2 that hardly moves with q_1, which a search scored by plain 100,000-event
// averages missed (0.143 +- 0.105 above the optimum's 9.88 over these streams, 1.45%); scored
// with control variates it is found (0.029 +- 0.061; policy-search's defaults 0.013 +- 0.064).
// Within 1%, issue 9's bound.
TEST(PolicySearchSlow, ComesWithinOnePercentOfTheOptimumOnTheImbalancedHeavyCrissCross) {
  SKIP_UNDER_ASAN();
  expect_near_the_optimum("criss_cross_ih", "value-iteration(average=true,cap=60)", 0.01);
}

}  // namespace
}  // namespace stablerl
