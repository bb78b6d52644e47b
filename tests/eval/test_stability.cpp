// Diagnostics on chains whose answers are known in closed form, and on two_queue at load 0.95.

#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/eval/run.hpp"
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
  // Excursions above b: from b + 1 back to b is one passage down, of mean 1 / (q - p) = 2.5
  // and variance 4 p q / (q - p)^3 = 13.125 (a skip-free walk). At the end a replication is
  // above 3 with probability (3/7)^4 = 0.034, so more than 3 of 8 open excursions has
  // probability below 1e-4.
  o.return_levels = {3};
  StabilityReport ret = diagnose_walks(w, o);
  ASSERT_EQ(ret.return_times.size(), 1u);
  const ReturnTimes& rt = ret.return_times[0];
  ASSERT_GT(rt.excursions, 1000u);
  const double se = std::sqrt(13.125 / static_cast<double>(rt.excursions));
  EXPECT_NEAR(rt.mean, 2.5, 4 * se) << rt.excursions << " excursions";
  EXPECT_LE(rt.never_returned, 3u);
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

std::string verdict_of(const std::string& model, const std::string& policy, std::uint64_t steps,
                       std::uint64_t reps, std::uint64_t seed = 1) {
  RunSpec spec;
  spec.model = model;
  spec.policy = policy;
  spec.simulation.steps = steps;
  spec.simulation.reps = reps;
  spec.simulation.seed = seed;
  spec.simulation.every = 0;
  RunResult r = run(spec);
  return r.stability ? r.stability->verdict + ": " + r.stability->reason : std::string("none");
}

TEST(StabilitySlow, TwoQueueAtLoadPointNineFiveIsDecidedAtPracticalLengths) {
  // lambda = (0.7, 0.155), mu = (0.9, 0.9): load 0.95, mean ||s|| about 3.4. Longest-queue and
  // c-mu are work-conserving, hence stable; uniform random serves queue 1 at 0.45 < 0.7 and
  // grows at 0.25 jobs per step. Across replications alone (3 degrees of freedom) the stable
  // runs were inconclusive at 2e5 x 4; batch means decide them.
  const std::string m = "two_queue(lambda=[0.7,0.155])";
  for (std::uint64_t seed : {1u, 2u, 3u, 4u}) {
    for (const char* p : {"longest-queue", "cmu"}) {
      const std::string v = verdict_of(m, p, 200000, 4, seed);
      EXPECT_EQ(v.rfind("stable", 0), 0u) << p << " seed " << seed << ": " << v;
    }
  }
  const std::string v = verdict_of(m, "random", 200000, 4);
  EXPECT_EQ(v.rfind("unstable", 0), 0u) << v;
}

TEST(StabilitySlow, AStaticPriorityJustAboveLoadOneIsUnstable) {
  // lambda = (0.75, 0.168), mu = 0.9: load 1.02, so any policy grows, at about 2% of the
  // arrival rate (0.018 jobs per step): slow, but linear.
  const std::string v = verdict_of("two_queue(lambda=[0.75,0.168])", "priority:1,2", 1000000, 4);
  EXPECT_EQ(v.rfind("unstable", 0), 0u) << v;
}

TEST(StabilitySlow, OneGrowingReplicationMakesTheRunUnstable) {
  // The truncated optimum on lu_kumar idles at the box edge, which absorbs: in this run three
  // replications grow at ~0.3 per slot and one stays near 10. Across replications the slope
  // interval was [0.002, 0.386] against a mean level of 29,000: inconclusive. One by one, the
  // growing replications are plain.
  const std::string v = verdict_of(
      "lu_kumar(reward=linear)",
      "value-iteration(cap=20,lost_jobs=block,non_idling=off,outside=nearest)", 200000, 4, 26);
  EXPECT_EQ(v.rfind("unstable: replication", 0), 0u) << v;
}

// The quantiles come from Boost.Math; check them independently: closed forms for 1 and 2
// degrees of freedom, and the CDF integrated numerically (Simpson on the density) elsewhere.
double t_cdf_numeric(double x, double df) {
  const double c = std::exp(std::lgamma((df + 1) / 2) - std::lgamma(df / 2)) / std::sqrt(df * M_PI);
  auto density = [&](double t) { return c * std::pow(1 + t * t / df, -(df + 1) / 2); };
  const int n = 200000;  // even
  double sum = density(0) + density(x);
  for (int i = 1; i < n; ++i) sum += (i % 2 ? 4 : 2) * density(x * i / n);
  return 0.5 + sum * x / n / 3;
}

TEST(Stability, StudentQuantilesAgreeWithAnIndependentComputation) {
  EXPECT_NEAR(student_t975(1), std::tan(M_PI * 0.475), 1e-12);  // Cauchy
  EXPECT_NEAR(student_t975(2), 0.95 / std::sqrt(2 * 0.975 * 0.025), 1e-12);
  for (std::size_t df : {3u, 7u, 30u, 120u, 121u, 1000u}) {
    EXPECT_NEAR(t_cdf_numeric(student_t975(df), static_cast<double>(df)), 0.975, 1e-9) << df;
  }
  // The old table jumped from 1.980 at 120 to 1.960 at 121 and said 1.96 at 1000.
  EXPECT_NEAR(student_t975(1000), 1.9623, 1e-4);
  EXPECT_GT(student_t975(121), 1.979);
  // Bonferroni over 4 replications, df 6.
  EXPECT_NEAR(t_cdf_numeric(student_t_quantile(1 - 0.025 / 4, 6), 6), 1 - 0.025 / 4, 1e-9);
  EXPECT_THROW(student_t975(0), Error);
}

}  // namespace
}  // namespace stablerl
