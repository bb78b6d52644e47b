// The planners' relative temperature: the Boltzmann choice depends on the Q estimates only up
// to shift and scale, unlike the paper's absolute tau.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/models/registry.hpp"
#include "stablerl/planning/planner_policy.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

// An oracle that returns fixed Q values a * base + b.
class FixedOracle final : public Oracle {
 public:
  FixedOracle(const Model& m, std::vector<double> q) : m_(m) { est_.q = std::move(q); }
  std::string kind() const override { return "vanilla"; }
  const OracleEstimate& estimate(State, Rng&) override { return est_; }
  double samples_per_call() const override { return 0; }
  ParamMap params() const override { return {}; }
  std::unique_ptr<Oracle> clone() const override {
    return std::make_unique<FixedOracle>(m_, est_.q);
  }
  const Model& model() const override { return m_; }

 private:
  const Model& m_;
  OracleEstimate est_;
};

std::vector<std::size_t> counts(PlannerPolicy& p, std::size_t n) {
  std::vector<std::size_t> c(3, 0);
  Rng plan(1, 0), act(2, 0);
  const std::vector<double> s{1, 1};
  for (std::size_t i = 0; i < n; ++i) ++c[p.decide(s, plan, act).action];
  return c;
}

TEST(Temperature, RelativeIsScaleFreeAbsoluteIsNot) {
  auto m = builtin_models().create("single_server", {{"lambda", "0.2,0.2,0.2"}});
  const std::vector<double> base{1.0, 0.5, 0.0};
  auto make = [&](double a, double b, bool relative) {
    std::vector<double> q;
    for (double x : base) q.push_back(a * x + b);
    PlannerPolicy p(std::make_unique<FixedOracle>(*m, q), 0.5);
    p.set_relative_temperature(relative);
    return p;
  };
  // Relative tau 0.5 over a spread of 1 (or 1e-4): weights e^0, e^-1, e^-2 on the same
  // uniforms, so the same draws exactly.
  PlannerPolicy r1 = make(1, 0, true), r2 = make(1e-4, 3, true);
  const std::vector<std::size_t> c1 = counts(r1, 20000), c2 = counts(r2, 20000);
  EXPECT_EQ(c1, c2);
  const double z = 1 + std::exp(-1.0) + std::exp(-2.0);
  EXPECT_NEAR(c1[0] / 20000.0, 1 / z, 4 * std::sqrt(0.25 / 20000));
  // Absolute tau 0.5 on the 1e-4 spread is nearly uniform.
  PlannerPolicy a2 = make(1e-4, 3, false);
  const std::vector<std::size_t> ca = counts(a2, 20000);
  EXPECT_NEAR(ca[0] / 20000.0, 1 / 3.0, 4 * std::sqrt(0.25 / 20000));
  EXPECT_EQ(r1.params().at("temperature"), "relative");
  EXPECT_EQ(a2.params().at("temperature"), "absolute");
  // The registry reads it.
  auto p = policy_registry().create(*m, "grid-sparse-sampling(temperature=relative)");
  EXPECT_EQ(p->params().at("temperature"), "relative");
}

}  // namespace
}  // namespace stablerl
