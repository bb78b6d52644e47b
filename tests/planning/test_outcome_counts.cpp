// OutcomeCounts refuses transitions it cannot draw from, naming what is wrong, before it draws:
// a model's explicit distribution is input like any other.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "models/value_sums_check.hpp"
#include "planning/outcome_counts.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl::detail {
namespace {

// A one-coordinate model whose transitions() a test writes.
class Listed final : public Model {
 public:
  using Fill = std::function<bool(Transitions&)>;
  explicit Listed(Fill fill) : fill_(std::move(fill)) {}
  std::string name() const override { return "listed"; }
  ParamMap params() const override { return {}; }
  std::size_t dim() const override { return 1; }
  std::size_t num_actions() const override { return 1; }
  std::string action_name(std::size_t) const override { return "a"; }
  RewardBounds reward_bounds() const override { return {0, 1}; }
  void sample(State s, std::size_t, std::size_t n, Rng&, std::span<double> next,
              std::span<double> rewards) const override {
    for (std::size_t i = 0; i < n; ++i) next[i] = s[0], rewards[i] = 0;
  }
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t) const override { return -s[0]; }  // values the outcomes
  bool has_transitions() const override { return true; }
  bool transitions(State, std::size_t, Transitions& out) const override {
    out.clear();
    return fill_(out);
  }

 private:
  Fill fill_;
};

// The error draw() throws for the model's transitions, or "" when it draws.
std::string refusal(const Listed::Fill& fill, std::size_t width = 8) {
  Listed m(fill);
  OutcomeCounts counts(m, width);
  Transitions t;
  std::vector<std::uint32_t> hits;
  Rng rng(1);
  const std::vector<double> s{0};
  try {
    counts.draw(s, 0, rng, t, hits);
  } catch (const Error& e) {
    return e.field() + ": " + e.what();
  }
  return "";
}

Listed::Fill outcomes(std::vector<double> prob, std::size_t states) {
  return [prob, states](Transitions& t) {
    t.prob = prob;
    t.states.assign(states, 1.0);
    return true;
  };
}

bool has(const std::string& got, const std::string& part) {
  return got.find(part) != std::string::npos;
}

// The refusals every reader of transitions() owes, through `refuse` (the error a draw from the
// given law throws, or "" when it draws).
void expect_refuses_bad_laws(const std::function<std::string(const Listed::Fill&)>& refuse) {
  EXPECT_EQ(refuse(outcomes({0.25, 0.75}, 2)), "");
  // Probabilities off 1: the inverse CDF and the binomials would draw different laws.
  for (const std::vector<double>& p :
       {std::vector<double>{0.6, 0.6}, {0.2, 0.3}, {1e308, 1e308}, {}}) {
    const std::string got = refuse(outcomes(p, p.size()));
    EXPECT_TRUE(has(got, "transitions") && has(got, "a sum of 1")) << got;
  }
  for (double bad : {-0.5, std::nan(""), HUGE_VAL}) {
    const std::string got = refuse(outcomes({bad, 1.0}, 2));
    EXPECT_TRUE(has(got, "finite probabilities >= 0")) << got;
  }
  // Next states that do not match the outcomes: reading them would run past the end.
  std::string got = refuse(outcomes({0.5, 0.5}, 1));
  EXPECT_TRUE(has(got, "1 next-state values") && has(got, "2 (2 outcomes of 1 coordinates)"))
      << got;
  got = refuse([](Transitions&) { return false; });
  EXPECT_TRUE(has(got, "explicit transitions for every state and action")) << got;
}

TEST(OutcomeCounts, RefusesTransitionsItCannotDrawFrom) {
  expect_refuses_bad_laws([](const Listed::Fill& fill) { return refusal(fill); });
  EXPECT_EQ(refusal(outcomes({0.25, 0.75}, 2), 200), "");  // the tree of binomials
  const std::string got = refusal(outcomes(
      std::vector<double>(OutcomeCounts::kMaxOutcomes + 1, 1.0 / (OutcomeCounts::kMaxOutcomes + 1)),
      OutcomeCounts::kMaxOutcomes + 1));
  EXPECT_TRUE(has(got, "counts") && has(got, "4097")) << got;
}

// Model::sample_one_uniform reads transitions() as untrusted too: a law it cannot draw from is
// refused, naming what is wrong, before a sample is written.
TEST(ModelSampleOneUniform, RefusesTransitionsItCannotDrawFrom) {
  expect_refuses_bad_laws([](const Listed::Fill& fill) {
    Listed m(fill);
    Transitions scratch;
    std::vector<double> next(4, -1.0), rewards(4, -1.0);
    Rng rng(1);
    const std::vector<double> s{0};
    try {
      m.sample_one_uniform(s, 0, 4, rng, next, rewards, scratch);
    } catch (const Error& e) {
      EXPECT_EQ(next, std::vector<double>(4, -1.0)) << "nothing written before the refusal";
      return e.field() + ": " + e.what();
    }
    return std::string();
  });
}

// The oracle's level above its leaves on the default one-uniform path: with a memo present the
// law is refused as without one (nothing claimed), and whatever the memo holds the sums are
// those of the drawn states, bit for bit: zero-mass outcomes inside and at the end, and more
// outcomes than a memo slot holds (drawn from the sums checked once).
TEST(ModelSampleOneUniform, ValueSumsWithAMemoAreThoseOfTheDrawnStates) {
  expect_refuses_bad_laws([](const Listed::Fill& fill) {
    Listed m(fill);
    Transitions scratch;
    std::vector<double> next(4, -1.0), rewards(4, -1.0);
    ValueMemo memo;
    Rng rng(1);
    const std::vector<double> s{0};
    try {
      m.sample_value_sums(s, 0, 4, rng, true,
                          SampleWork{next.data(), rewards.data(), &scratch, &memo});
    } catch (const Error& e) {
      EXPECT_EQ(memo.find(s, std::uint64_t{1} << 63), nullptr) << "nothing claimed";
      return e.field() + ": " + e.what();
    }
    return std::string();
  });
  const auto law = [](std::size_t m, bool zeros) {
    return [m, zeros](Transitions& t) {
      t.prob.assign(m, 0.0);
      double total = 0;
      for (std::size_t j = 0; j < m; ++j) {
        if (zeros && (j % 3 == 1 || j + 1 == m)) continue;  // zero mass inside and at the end
        t.prob[j] = 1.0 + static_cast<double>(j % 5);
        total += t.prob[j];
      }
      for (double& p : t.prob) p /= total;
      t.states.resize(m);
      for (std::size_t j = 0; j < m; ++j) t.states[j] = static_cast<double>(j * j % 17);
      t.reward = -0.5;
      return true;
    };
  };
  for (std::size_t m : {5u, 30u, 31u, 40u}) {
    for (bool zeros : {false, true}) {
      Listed model(law(m, zeros));
      ValueMemo memo;
      for (int call = 0; call < 3; ++call) {
        const std::size_t n = 37;
        const std::vector<double> s{2};
        SCOPED_TRACE(std::to_string(m) + " outcomes, call " + std::to_string(call));
        SampleSums got;
        ASSERT_NO_FATAL_FAILURE(test_support::expect_value_sums_as_drawn(
            model, model, s, 0, n, true, Rng(m, call), &memo, &got));
        ASSERT_EQ(got.reward, -0.5 * static_cast<double>(n));
        ASSERT_LT(got.value, 0.0) << "the outcomes are valued";
      }
    }
  }
}

// The default draws each outcome with its probability, a zero-mass outcome never (inside and
// at the end), and the last outcome with mass for a uniform above the last running sum.
TEST(ModelSampleOneUniform, DrawsEachOutcomeWithItsProbability) {
  Listed m([](Transitions& t) {
    t.prob = {0.2, 0.0, 0.5, 0.3, 0.0};
    t.states = {0, 1, 2, 3, 4};
    return true;
  });
  const std::size_t n = 200000;
  std::vector<double> next(n), rewards(n);
  Transitions scratch;
  Rng rng(7);
  const std::vector<double> s{0};
  m.sample_one_uniform(s, 0, n, rng, next, rewards, scratch);
  std::vector<double> freq(5, 0.0);
  for (double x : next) freq[static_cast<std::size_t>(x)] += 1.0 / n;
  const std::vector<double> p{0.2, 0.0, 0.5, 0.3, 0.0};
  for (std::size_t j = 0; j < 5; ++j) {
    EXPECT_NEAR(freq[j], p[j], 5 * std::sqrt(p[j] * (1 - p[j]) / n) + 1e-12) << "outcome " << j;
  }
}

}  // namespace
}  // namespace stablerl::detail
