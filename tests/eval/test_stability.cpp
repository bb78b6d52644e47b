// Diagnostics on chains whose answers are known in closed form, and on two_queue at load 0.95.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/eval/report.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

// Reflected walk X' = max(X + xi, 0), xi = +1 w.p. p_up, -1 otherwise.
std::vector<std::vector<double>> walks(double p_up, std::size_t reps, std::size_t steps) {
  std::vector<std::vector<double>> out(reps);
  for (std::size_t r = 0; r < reps; ++r) {
    Rng rng(17, r);
    double x = 0;
    for (std::size_t t = 0; t < steps; ++t) {
      out[r].push_back(x);
      x = rng.uniform() < p_up ? x + 1 : std::max(x - 1, 0.0);
    }
  }
  return out;
}

StabilityReport diagnose_walks(const std::vector<std::vector<double>>& w,
                               const StabilityOptions& o = {}) {
  std::vector<std::span<const double>> v(w.begin(), w.end());
  return diagnose(v, v, o);
}

TEST(Stability, NegativeDriftIsStableWithTheGeometricTail) {
  auto w = walks(0.3, 8, 20000);
  StabilityOptions o;
  o.tail_levels = {0, 1, 2, 4};
  StabilityReport r = diagnose_walks(w, o);
  EXPECT_EQ(r.verdict, "stable") << r.reason;
  // Stationary law pi(x) ~ (p/q)^x, so P(X > b) = (3/7)^(b + 1).
  for (const TailPoint& t : r.tail) {
    const double exact = std::pow(3.0 / 7.0, t.b + 1);
    EXPECT_NEAR(t.p, exact, 4 * t.se + 1e-12) << "b = " << t.b;
  }
  // Drift of L = X above 0 is p - q = -0.4.
  for (const DriftBin& bin : r.drift) {
    if (bin.from >= 1 && bin.count > 1000) EXPECT_NEAR(bin.drift, -0.4, 4 * bin.se);
  }
  for (const ReturnTimes& ret : r.return_times) EXPECT_LE(ret.never_returned, 8u);
}

TEST(Stability, PositiveDriftIsUnstableWithTheRightSlope) {
  auto w = walks(0.7, 8, 20000);
  StabilityReport r = diagnose_walks(w);
  EXPECT_EQ(r.verdict, "unstable") << r.reason;
  EXPECT_LE(r.slope_lo, 0.4);
  EXPECT_GE(r.slope_hi, 0.4);
  EXPECT_NEAR(r.slope, 0.4, 0.01);
  EXPECT_NE(r.reason.find("grows at"), std::string::npos);
}

TEST(Stability, ZeroDriftIsNeverCalledStable) {
  for (std::uint64_t steps : {5000u, 20000u}) {
    auto w = walks(0.5, 8, steps);
    StabilityReport r = diagnose_walks(w);
    EXPECT_NE(r.verdict, "stable") << r.reason;
  }
}

TEST(Stability, OneReplicationIsInconclusive) {
  auto w = walks(0.3, 1, 5000);
  EXPECT_EQ(diagnose_walks(w).verdict, "inconclusive");
}

TEST(Stability, TwoQueueAtLoadPointNineFive) {
  // lambda = (0.7, 0.155), mu = (0.9, 0.9): load 0.95. Uniform random serves queue 1 at rate
  // 0.45 < 0.7; longest-queue and c-mu are work-conserving, hence stable.
  auto m = builtin_models().create("two_queue", {{"lambda", "0.7,0.155"}});
  auto verdict = [&](const std::string& policy, std::uint64_t steps) {
    SimulationConfig c;
    c.steps = steps;
    c.reps = 8;
    c.every = 0;
    auto res = simulate(*m, *builtin_policies().create(*m, policy), c);
    auto rep = diagnose_result(res);
    return rep ? rep->verdict + ": " + rep->reason : std::string("none");
  };
  EXPECT_EQ(verdict("random", 20000).rfind("unstable", 0), 0u) << verdict("random", 20000);
  // Heavy traffic mixes slowly (relaxation time ~ 1/(1 - rho)^2 = 400 slots), so the trend's
  // confidence interval needs long runs to fall below the 25% rise threshold.
  for (const char* p : {"longest-queue", "cmu"}) {
    std::string v = verdict(p, 400000);
    EXPECT_EQ(v.rfind("stable", 0), 0u) << p << ": " << v;
  }
}

TEST(Stability, StudentQuantiles) {
  EXPECT_DOUBLE_EQ(student_t975(1), 12.706);
  EXPECT_DOUBLE_EQ(student_t975(7), 2.365);
  EXPECT_DOUBLE_EQ(student_t975(1000), 1.96);
}

}  // namespace
}  // namespace stablerl
