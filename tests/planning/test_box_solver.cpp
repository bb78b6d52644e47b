// The box solvers' transition templates and sweeps against the models they stand for.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include <tbb/global_control.h>

#include "planning/box_mdp.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

// Every state's moves from the templates (shared entries plus the action's own), merged, equal
// the model's own transitions there: the template claim checked exhaustively on small boxes.
void expect_templates_match(const std::string& name, const ParamMap& params, std::int64_t cap,
                            LostJobs lost_jobs = LostJobs::kBlock) {
  auto m = builtin_models().create(name, params);
  auto box_model = truncate(*m, cap);
  const detail::BoxMdp box = detail::build_box(*box_model, cap, lost_jobs);
  const std::vector<double> charges =
      lost_jobs == LostJobs::kCharge ? lost_job_charges(*box_model, cap) : std::vector<double>{};
  ASSERT_GT(box.width, 0) << name << ": expected templates";
  ASSERT_LT(box.patterns, box.states) << name;
  std::vector<double> x(box.dim);
  Transitions tr;
  std::size_t checked = 0;
  for (std::size_t i = 0; i < box.states; ++i) {
    box.decode(i, x);
    std::size_t pattern = 0;
    for (double v : x) {
      pattern = pattern * (2 * static_cast<std::size_t>(box.width) + 1) +
                box.coordinate_class(static_cast<std::size_t>(v));
    }
    const std::size_t* s = box.start.data() + pattern * (box.actions + 1);
    for (std::size_t a = 0; a < box.actions; ++a) {
      std::map<std::size_t, double> from_template, from_model;
      for (std::size_t e = s[0]; e < s[1]; ++e) from_template[i + box.offset[e]] += box.prob[e];
      for (std::size_t e = s[1 + a]; e < s[2 + a]; ++e)
        from_template[i + box.offset[e]] += box.prob[e];
      box_model->transitions(x, a, tr);
      for (std::size_t j = 0; j < tr.size(); ++j) {
        if (tr.prob[j] > 0) {
          from_model[box.index(State(tr.states.data() + j * box.dim, box.dim))] += tr.prob[j];
        }
      }
      ASSERT_EQ(from_template.size(), from_model.size()) << name << " state " << i << " a " << a;
      for (const auto& [t, p] : from_model) {
        ASSERT_NEAR(from_template[t], p, 1e-12) << name << " state " << i << " action " << a;
      }
      // With charges, the reward less each expected lost job's charge.
      double reward = tr.reward;
      for (std::size_t k = 0; k < charges.size(); ++k) reward -= tr.lost[k] * charges[k];
      EXPECT_NEAR(box.reward_of(i, pattern, a), reward, 1e-12 * std::max(1.0, std::fabs(reward)));
      ++checked;
    }
  }
  EXPECT_EQ(checked, box.states * box.actions);
}

TEST(BoxSolver, TemplatesReproduceEveryStatesTransitions) {
  expect_templates_match("two_queue", {}, 6);
  expect_templates_match("two_queue", {{"slot_order", "arrivals-first"}}, 5);
  expect_templates_match("single_server", {}, 4);
  expect_templates_match("criss_cross_bh", {}, 6);
  expect_templates_match("lu_kumar", {}, 5);
  expect_templates_match("n_model", {}, 7);
  expect_templates_match("tandem", {}, 5);
  expect_templates_match("switch_2x2", {}, 4);
}

TEST(BoxSolver, TemplatesCarryTheLostJobChargeAtEveryState) {
  const ParamMap linear{{"reward", "linear"}};
  expect_templates_match("two_queue", linear, 6, LostJobs::kCharge);
  expect_templates_match("lu_kumar", linear, 5, LostJobs::kCharge);
  expect_templates_match("criss_cross_bh", linear, 6, LostJobs::kCharge);
  expect_templates_match("n_model_harrison", linear, 7, LostJobs::kCharge);
  expect_templates_match("tandem", linear, 5, LostJobs::kCharge);
}

// The same model without the translation-invariance claim: the solver falls back to tables
// built state by state, an independent path to the same MDP.
class StoredTables final : public Model {
 public:
  explicit StoredTables(std::unique_ptr<Model> m) : m_(std::move(m)) {}
  std::string name() const override { return m_->name(); }
  ParamMap params() const override { return m_->params(); }
  std::size_t dim() const override { return m_->dim(); }
  std::size_t num_actions() const override { return m_->num_actions(); }
  std::string action_name(std::size_t a) const override { return m_->action_name(a); }
  RewardBounds reward_bounds() const override { return m_->reward_bounds(); }
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override {
    m_->sample(s, a, n, rng, next, rewards);
  }
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override { return m_->reward(s, a); }
  bool transitions(State s, std::size_t a, Transitions& out) const override {
    return m_->transitions(s, a, out);
  }
  bool has_transitions() const override { return true; }
  bool integer_states() const override { return true; }

 private:
  std::unique_ptr<Model> m_;
};

std::unique_ptr<Model> boxed(const std::string& name, std::int64_t cap,
                             const ParamMap& params = {}) {
  return truncate(*builtin_models().create(name, params), cap);
}

TEST(BoxSolver, TemplatesAndStoredTablesGiveTheSameSolution) {
  for (const char* name : {"lu_kumar", "criss_cross_bm", "two_queue"}) {
    const std::int64_t cap = 7;
    auto templ = boxed(name, cap);
    StoredTables tables(boxed(name, cap));
    ASSERT_GT(detail::build_box(*templ, cap).width, 0);
    ASSERT_EQ(detail::build_box(tables, cap).width, 0);
    AverageConfig ac;
    ac.cap = cap;
    const auto a = solve_average(*templ, ac), b = solve_average(tables, ac);
    EXPECT_NEAR(a.gain, b.gain, 1e-8 * std::fabs(a.gain)) << name;
    EXPECT_LE(a.gain_lower, b.gain_upper) << name;
    EXPECT_LE(b.gain_lower, a.gain_upper) << name;
    const auto da = solve_discounted(*templ, {0.95, cap, 1e-9});
    const auto db = solve_discounted(tables, {0.95, cap, 1e-9});
    for (std::size_t i = 0; i < da.v.size(); ++i) {
      ASSERT_NEAR(da.v[i], db.v[i], 2e-9) << name << " " << i;
    }
  }
}

TEST(BoxSolver, ResultsDoNotDependOnTheNumberOfThreads) {
  auto m = boxed("criss_cross_bh", 18);
  AverageConfig c;
  c.cap = 18;
  c.tolerance = 1e-8;
  ValueIterationSolution one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = solve_average(*m, c);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = solve_average(*m, c);
  }
  EXPECT_EQ(one.iterations, two.iterations);
  EXPECT_EQ(one.gain_lower, two.gain_lower);
  EXPECT_EQ(one.gain_upper, two.gain_upper);
  EXPECT_EQ(one.v, two.v);
  EXPECT_EQ(one.policy, two.policy);
}

// Criss-cross under preemptive priority to class 1 at station 1 has a closed form: class 1 is an
// M/M/1 queue, its output is Poisson (Burke), so class 2 is an M/M/1 queue too, and class 3 is
// the low class of a two-class preemptive M/M/1 priority queue:
// E[T3] = (1/mu3) / (1 - rho1) + (lambda1/mu1^2 + lambda3/mu3^2) / ((1 - rho1)(1 - rho1 - rho3)).
TEST(BoxSolver, CertifiedBoundsBracketTheCrissCrossPriorityClosedForm) {
  const double lambda = 0.6, mu1 = 2, mu2 = 1.5, mu3 = 2;
  const double r1 = lambda / mu1, r2 = lambda / mu2, r3 = lambda / mu3;
  const double t3 = (1 / mu3) / (1 - r1) +
                    (lambda / (mu1 * mu1) + lambda / (mu3 * mu3)) / ((1 - r1) * (1 - r1 - r3));
  const double exact = r1 / (1 - r1) + r2 / (1 - r2) + lambda * t3;  // 2.1666...
  const std::int64_t cap = 40;  // P(a buffer reaches 40) is below 1e-8 at these loads
  auto m = boxed("criss_cross_im", cap);
  const QueueingModel& q = *m->queueing();
  auto priority = [&](State x) {
    const int s1 = x[0] > 0 ? 0 : (x[2] > 0 ? 2 : -1);
    const int s2 = x[1] > 0 ? 1 : -1;
    const int choice[] = {s1, s2};
    return q.action_for(choice);
  };
  AverageConfig c;
  c.cap = cap;
  c.tolerance = 1e-9;
  const GainBounds b = evaluate_average_bounds(*m, c, priority);
  EXPECT_LE(b.lower, b.upper);
  EXPECT_LE(b.upper - b.lower, 1e-8 * exact);
  // Truncation lowers the cost by less than 1e-6 here; the interval must hold the closed form.
  EXPECT_LE(-b.upper, exact + 1e-9) << -b.upper << " vs " << exact;
  EXPECT_GE(-b.lower, exact - 1e-6) << -b.lower << " vs " << exact;
  // The optimum can only do better, and does (the published optimum is 2.084).
  const ValueIterationSolution opt = solve_average(*m, c);
  EXPECT_GT(opt.gain_lower, b.upper);
  EXPECT_NEAR(-opt.gain, 2.084, 0.001);
}

TEST(BoxSolver, AccelerationWarmStartsAndPolicyEvaluationChangeOnlyTheSweeps) {
  auto m = boxed("criss_cross_bm", 15);
  AverageConfig c;
  c.cap = 15;
  c.tolerance = 1e-9;
  const ValueIterationSolution base = solve_average(*m, c);
  EXPECT_LE(base.gain_upper - base.gain_lower, 1e-9 * std::fabs(base.gain));
  for (int variant = 0; variant < 3; ++variant) {
    AverageConfig v = c;
    ValueIterationSolution small;
    if (variant == 0) v.acceleration_depth = 0;
    if (variant == 1) v.evaluation_sweeps = 0;
    if (variant == 2) {
      AverageConfig sc = c;
      sc.cap = 8;
      small = solve_average(*boxed("criss_cross_bm", 8), sc);
      v.warm_start = &small;
    }
    const ValueIterationSolution other = solve_average(*m, v);
    // Two certified intervals of the same number overlap.
    EXPECT_LE(other.gain_lower, base.gain_upper) << variant;
    EXPECT_LE(base.gain_lower, other.gain_upper) << variant;
    EXPECT_NEAR(other.gain, base.gain, 2e-9 * std::fabs(base.gain)) << variant;
  }
}

TEST(BoxSolver, GaussSeidelDiscountedErrorBoundHolds) {
  auto m = boxed("lu_kumar", 10);
  const auto loose = solve_discounted(*m, {0.99, 10, 1e-3});
  const auto tight = solve_discounted(*m, {0.99, 10, 1e-8});
  double worst = 0;
  for (std::size_t i = 0; i < loose.v.size(); ++i) {
    worst = std::max(worst, std::fabs(loose.v[i] - tight.v[i]));
  }
  EXPECT_LE(worst, loose.error_bound + 1e-9);
  EXPECT_GT(worst, 0.0);
}

TEST(BoxSolver, BadSettingsNameTheField) {
  auto m = boxed("two_queue", 5);
  AverageConfig c;
  c.cap = 5;
  c.acceleration_depth = -1;
  EXPECT_THROW(
      {
        try {
          solve_average(*m, c);
        } catch (const Error& e) {
          EXPECT_EQ(e.field(), "acceleration_depth");
          throw;
        }
      },
      Error);
  c.acceleration_depth = 5;
  const ValueIterationSolution disc = solve_discounted(*m, {0.9, 5});
  c.warm_start = &disc;
  EXPECT_THROW(
      {
        try {
          solve_average(*m, c);
        } catch (const Error& e) {
          EXPECT_EQ(e.field(), "warm_start");
          throw;
        }
      },
      Error);
}

}  // namespace
}  // namespace stablerl
