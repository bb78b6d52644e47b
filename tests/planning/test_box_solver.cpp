// The box solvers' transition templates and sweeps against the models they stand for.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <map>

#include "planning/box_mdp.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

// Every state's moves from the templates (shared entries plus the action's own), merged, equal
// the model's own transitions there: the template claim checked exhaustively on small boxes.
void expect_templates_match(const std::string& name, const ParamMap& params, std::int64_t cap) {
  auto m = builtin_models().create(name, params);
  auto box_model = truncate(*m, cap);
  const detail::BoxMdp box = detail::build_box(*box_model, cap);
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
      EXPECT_DOUBLE_EQ(box.reward_of(i, a), tr.reward);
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

}  // namespace
}  // namespace stablerl
namespace stablerl {
TEST(BoxSolverDebug, Probe) {
  auto m = builtin_models().create("criss_cross_ih", {});
  const char* env = getenv("CAP");
  std::int64_t cap = env ? atoi(env) : 40;
  for (int dep : {0, 3, 5, 10}) for (double ap : {0.9, 1.0}) for (std::int64_t ev : {0, 2, 10}) {
    if (getenv("ONLY") && dep != atoi(getenv("ONLY"))) continue;
    AverageConfig c;
    c.cap = cap;
    c.evaluation_sweeps = ev;
    c.aperiodicity = ap;
    c.acceleration_depth = dep;
    c.tolerance = 1e-7; c.max_iterations = 20000;
    auto t0 = std::chrono::steady_clock::now();
    try {
      auto sol = solve_average(*truncate(*m, cap), c);
      double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      printf("dep %d ap %g ev %ld gain %.12g [%.12g %.12g] sweeps %ld  %.2fs\n", dep, ap, (long)ev, sol.gain, sol.gain_lower, sol.gain_upper, (long)sol.iterations, dt);
    } catch (std::exception& e) { printf("ev %ld: %s\n", (long)ev, e.what()); }
  }
}
}
