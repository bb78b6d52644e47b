// A horizon in time: gamma_time sets the per-event discount from the model's events per unit of
// time, and a planner reports what its look-ahead covers in events and in time.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

double figure(const PolicyReport& r, const std::string& name) {
  for (const auto& [k, v] : r.figures) {
    if (k == name) return v;
  }
  ADD_FAILURE() << "no figure " << name;
  return NAN;
}

TEST(Lookahead, GammaPerUnitTimeBecomesGammaPerEvent) {
  for (const char* name : {"criss_cross_ih", "lu_kumar", "two_queue"}) {
    auto m = builtin_models().create(name);
    const double b = m->queueing()->time_scale();
    auto p = policy_registry().create(*m, "greedy-grid-sparse-sampling(C=2,H=3,gamma_time=0.8)");
    const double gamma = std::stod(p->params().at("gamma"));
    EXPECT_NEAR(std::pow(gamma, b), 0.8, 1e-12) << name;
    const PolicyReport r = p->report();
    EXPECT_EQ(r.section, "lookahead");
    EXPECT_DOUBLE_EQ(figure(r, "events"), 3);
    EXPECT_DOUBLE_EQ(figure(r, "events_per_time"), b);
    EXPECT_DOUBLE_EQ(figure(r, "time"), 3 / b);
    EXPECT_NEAR(figure(r, "discount_horizon_time"), 1 / ((1 - gamma) * b), 1e-9);
  }
  // Uniformized networks run several events per unit time: the same gamma_time is a larger
  // gamma per event there than on a slotted model.
  auto slotted = builtin_models().create("two_queue");
  auto network = builtin_models().create("criss_cross_ih");
  ASSERT_GT(network->queueing()->time_scale(), 1.0);
  EXPECT_GT(
      std::stod(
          policy_registry().create(*network, "rollout(gamma_time=0.9)")->params().at("gamma")),
      std::stod(
          policy_registry().create(*slotted, "rollout(gamma_time=0.9)")->params().at("gamma")));
  EXPECT_THROW(policy_registry().create(*slotted, "rollout(gamma_time=1)"), Error);
}

}  // namespace
}  // namespace stablerl
