#include <gtest/gtest.h>

#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

std::size_t act(Policy& p, std::vector<double> s, std::uint64_t seed = 1) {
  Rng plan(seed, 0, 0, Task::kPlanning), action(seed, 0, 0, Task::kAction);
  return p.decide(s, plan, action).action;
}

class Baselines : public ::testing::Test {
 protected:
  std::unique_ptr<Model> model_ = builtin_models().create(
      "single_server", {{"lambda", "0.1,0.1,0.1"}, {"mu", "0.9,0.5,0.3"}, {"cost", "1,1,4"}});
  std::unique_ptr<Policy> make(const std::string& spec) {
    return builtin_policies().create(*model_, spec);
  }
};

TEST_F(Baselines, LongestQueueBreaksTiesUniformly) {
  auto p = make("longest-queue");
  EXPECT_EQ(act(*p, {1, 5, 2}), 1u);
  int first = 0;
  const int n = 4000;
  for (int seed = 0; seed < n; ++seed) {
    std::size_t a = act(*p, {4, 1, 4}, seed);
    ASSERT_NE(a, 1u);
    first += a == 0;
  }
  EXPECT_NEAR(static_cast<double>(first) / n, 0.5, 4.5 * std::sqrt(0.25 / n));
}

TEST_F(Baselines, CMuServesTheLargestIndexAmongNonemptyQueues) {
  auto p = make("cmu");  // c mu = (0.9, 0.5, 1.2)
  EXPECT_EQ(act(*p, {1, 1, 1}), 2u);
  EXPECT_EQ(act(*p, {1, 1, 0}), 0u);
  EXPECT_EQ(act(*p, {0, 3, 0}), 1u);
}

TEST_F(Baselines, PriorityFollowsItsOrderAndValidatesIt) {
  auto p = make("priority:2,3,1");
  EXPECT_EQ(act(*p, {5, 1, 5}), 1u);
  EXPECT_EQ(act(*p, {5, 0, 5}), 2u);
  EXPECT_EQ(act(*p, {5, 0, 0}), 0u);
  EXPECT_EQ(p->name(), "priority:2,3,1");
  for (const char* bad :
       {"priority:1,2", "priority:1,1,2", "priority:0,1,2", "priority:1,2,x", "priority:"}) {
    EXPECT_THROW(make(bad), Error) << bad;
  }
}

TEST_F(Baselines, RandomPoliciesAreUniformOverTheirSupport) {
  auto uniform = make("random");
  auto wc = make("work-conserving-random");
  const int n = 6000;
  std::vector<int> cu(3, 0), cw(3, 0);
  for (int seed = 0; seed < n; ++seed) {
    ++cu[act(*uniform, {0, 2, 0}, seed)];
    ++cw[act(*wc, {3, 0, 1}, seed)];
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(static_cast<double>(cu[a]) / n, 1.0 / 3, 4.5 * std::sqrt(2.0 / 9 / n));
  }
  EXPECT_EQ(cw[1], 0) << "work-conserving-random served an empty queue";
  EXPECT_NEAR(static_cast<double>(cw[0]) / n, 0.5, 4.5 * std::sqrt(0.25 / n));
}

TEST_F(Baselines, UnknownPoliciesAndWrongModelsAreRefused) {
  try {
    make("shortest-queue");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "policy");
    EXPECT_NE(std::string(e.what()).find("longest-queue"), std::string::npos);
  }
  auto walk = builtin_models().create("random_walk");
  EXPECT_THROW(builtin_policies().create(*walk, "cmu"), Error);
  EXPECT_NO_THROW(builtin_policies().create(*walk, "random"));
  EXPECT_THROW(builtin_policies().create(*walk, "value-iteration"), Error);
}

}  // namespace
}  // namespace stablerl
