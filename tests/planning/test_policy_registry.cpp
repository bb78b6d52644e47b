// The policy registry: one table that creates, lists and validates every policy, capability
// predicates instead of casts, cost estimates from the parameters alone, every used value
// recorded, and one family of queueing rules that behaves the same on a model and its network
// twin.

#include <gtest/gtest.h>

#include "stablerl/core/error.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/models/single_server.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {
namespace {

// A spec that builds on two_queue for every registered policy.
std::string buildable(const std::string& name) {
  if (name == "priority") return "priority:2,1";
  // The searches train before they act: a small search is enough to build one.
  if (name == "policy-search" || name == "planner") {
    return name + "(rounds=1,population=5,train_steps=100,restarts=1,validation_steps=0)";
  }
  return name;
}

TEST(PolicyRegistry, TheUnknownNameErrorListsEveryRegisteredPolicy) {
  auto m = builtin_models().create("two_queue");
  try {
    builtin_policies().create(*m, "shortest-queue");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "policy");
    for (const auto& name : builtin_policies().names()) {
      EXPECT_NE(e.allowed().find(name), std::string::npos) << name;
    }
  }
  EXPECT_GE(builtin_policies().names().size(), 15u);
}

TEST(PolicyRegistry, EveryPolicyBuildsWithItsDefaultsAndRecordsEveryValueItUses) {
  auto m = builtin_models().create("two_queue");
  for (const auto& e : builtin_policies().entries()) {
    const std::string spec = buildable(e.name);
    const ResolvedPolicy r =
        builtin_policies().resolve(*m, parse_component_spec(spec, "policy"), {}, {});
    auto p = r.build(*m, {});
    const ParamMap recorded = p->params();
    for (const auto& [key, text] : r.params.texts()) {
      ASSERT_TRUE(recorded.count(key)) << e.name << " does not record " << key;
      // "auto" settings record what they chose for this model.
      if (text == "auto") {
        EXPECT_NE(recorded.at(key), "auto") << e.name << ": " << key;
      } else {
        EXPECT_EQ(recorded.at(key), text) << e.name << ": " << key;
      }
    }
    // The recorded name is a spec the registry reads back.
    EXPECT_NO_THROW(builtin_policies().create(*m, buildable(p->name()))) << p->name();
  }
}

TEST(PolicyRegistry, CostEstimatesComeFromParametersAndMatchTheBuiltOracles) {
  auto m = builtin_models().create("two_queue");
  for (const char* spec : {"sparse-sampling(C=3,H=4)", "greedy-grid-sparse-sampling(C=5,H=6)",
                           "grid-sparse-sampling(C=2,H=9,draw_leaves=true)", "adaptive"}) {
    const ResolvedPolicy r =
        builtin_policies().resolve(*m, parse_component_spec(spec, "policy"), {}, {});
    EXPECT_EQ(r.samples_per_decision, r.build(*m, {})->expected_samples_per_decision()) << spec;
    EXPECT_GT(r.samples_per_decision, 0) << spec;
  }
  // (|A| C)^1 + ... + (|A| C)^(H-1) for the vanilla oracle skipping its unused leaf level.
  const ResolvedPolicy v = builtin_policies().resolve(
      *m, parse_component_spec("sparse-sampling(C=3,H=4)", "policy"), {}, {});
  EXPECT_EQ(v.samples_per_decision, 6 + 36 + 216);
  // Astronomical parameters are refused by the estimate alone: nothing is allocated.
  const ResolvedPolicy huge = builtin_policies().resolve(
      *m, parse_component_spec("sparse-sampling(C=1e9,H=1e9)", "policy"), {}, {});
  EXPECT_GT(huge.samples_per_decision, 1e300);
  EXPECT_EQ(
      builtin_policies().resolve(*m, parse_component_spec("cmu", "policy")).samples_per_decision,
      0);
}

TEST(PolicyRegistry, CapabilitiesDecideWhichModelsAPolicyRunsOn) {
  auto walk = builtin_models().create("random_walk");
  auto work = builtin_models().create("workload");
  for (const char* rule : {"cmu", "maxweight", "longest-queue", "priority:1", "lbfs",
                           "backpressure", "work-conserving-random"}) {
    try {
      builtin_policies().create(*walk, rule);
      FAIL() << rule;
    } catch (const Error& e) {
      EXPECT_EQ(e.field(), "policy") << rule;
      EXPECT_NE(e.allowed().find("queueing model"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(builtin_policies().create(*walk, "random"));
  EXPECT_NO_THROW(builtin_policies().create(*walk, "sparse-sampling"));
  // workload queues hold work, not jobs: the rules apply, truncation does not.
  EXPECT_NO_THROW(builtin_policies().create(*work, "cmu"));
  EXPECT_THROW(builtin_policies().create(*work, "value-iteration"), Error);
}

TEST(PolicyRegistry, SpecParametersAndExtraParametersMergeAndClashesAreErrors) {
  auto m = builtin_models().create("two_queue");
  auto p = builtin_policies().create(*m, "sparse-sampling(C=3)", {{"H", "2"}});
  EXPECT_EQ(p->params().at("C"), "3");
  EXPECT_EQ(p->params().at("H"), "2");
  EXPECT_THROW(builtin_policies().create(*m, "sparse-sampling(C=3)", {{"C", "2"}}), Error);
  EXPECT_THROW(builtin_policies().create(*m, "cmu:2"), Error);  // no positional argument
  EXPECT_THROW(builtin_policies().create(*m, "cmu(C=2)"), Error);
  EXPECT_THROW(builtin_policies().create(*m, "cmu(ties=first)"), Error);
  EXPECT_THROW(builtin_policies().create(*m, "priority"), Error);  // the order is required
}

// A parameter that names a policy is a nested spec, resolved with the rest: a bad one is
// refused by resolve (what sweep --list and validate_run call), naming the parameter.
TEST(PolicyRegistry, NestedPolicySpecsAreResolvedWithTheRestNamingTheirParameter) {
  auto m = builtin_models().create("two_queue");
  auto field_of = [&](const std::string& spec) {
    try {
      builtin_policies().resolve(*m, parse_component_spec(spec, "policy"));
    } catch (const Error& e) {
      return std::string(e.field()) + " | " + e.what();
    }
    return std::string("no error");
  };
  const std::string bogus = field_of("value-iteration(cap=5,outside=bogus)");
  EXPECT_EQ(bogus.rfind("policy value-iteration: outside", 0), 0u) << bogus;
  EXPECT_NE(bogus.find("bogus"), std::string::npos) << bogus;
  EXPECT_NE(field_of("value-iteration(cap=5,outside=\"lbfs(ties=nope)\")").find("outside"),
            std::string::npos);
  EXPECT_NE(field_of("value-iteration(cap=5,outside=\"value-iteration(cap=3)\")").find("itself"),
            std::string::npos);
  EXPECT_EQ(field_of("value-iteration(cap=5,outside=nearest)"), "no error");
  EXPECT_EQ(field_of("value-iteration(cap=5,outside=maxweight)"), "no error");
  // A rollout's base policy must not plan.
  const std::string planning = field_of(
      "sparse-sampling(C=2,H=2,leaf=rollout,rollout_policy=\"grid-sparse-sampling(C=2,H=2)\")");
  EXPECT_NE(planning.find("rollout_policy"), std::string::npos) << planning;
  EXPECT_NE(planning.find("does not plan"), std::string::npos) << planning;
  EXPECT_EQ(field_of("sparse-sampling(C=2,H=2,leaf=rollout,rollout_policy=cmu)"), "no error");
}

TEST(OracleRegistry, CreatesBothOraclesByNameWithTypedParameters) {
  auto m = builtin_models().create("two_queue");
  EXPECT_EQ(builtin_oracles().names(), (std::vector<std::string>{"vanilla", "grid"}));
  auto grid = builtin_oracles().create(*m, parse_component_spec("grid(C=7,H=3)", "oracle"));
  EXPECT_EQ(grid->kind(), "grid");
  EXPECT_EQ(grid->params().at("C"), "7");
  Rng rng(1);
  EXPECT_EQ(grid->estimate(std::vector<double>{2, 1}, rng).q.size(), 2u);
  EXPECT_THROW(builtin_oracles().create(*m, parse_component_spec("grid(eps=0)", "oracle")), Error);
}

// The network with the same classes, rates and costs as a single-server model.
std::unique_ptr<Model> network_twin(const Model& m) {
  const QueueingModel& q = *m.queueing();
  NetworkSpec spec;
  spec.name = "twin";
  NetworkServer server{"s1", {}};
  for (std::size_t k = 0; k < q.num_classes(); ++k) {
    spec.classes.push_back({"k" + std::to_string(k + 1), q.arrival_rate(k),
                            std::vector<double>(q.num_classes(), 0.0), q.holding_cost(k), 0.0});
    server.mu.push_back(q.service_rate(0, k));
  }
  spec.servers.push_back(server);
  return std::make_unique<Network>(spec, "twin", ParamMap{});
}

// The class a decision actually serves (-1 when it serves nothing).
int served(const Model& m, std::size_t action, State q) {
  const int k = m.queueing()->served_class(action, 0);
  return k >= 0 && q[static_cast<std::size_t>(k)] > 0 ? k : -1;
}

TEST(QueueingRules, TheSameNameBehavesTheSameOnAModelAndItsNetworkTwin) {
  auto three = builtin_models().create(
      "single_server", {{"lambda", "0.1,0.2,0.1"}, {"mu", "0.9,0.45,0.3"}, {"cost", "1,2,3"}});
  for (const Model* m : {three.get()}) {
    auto twin = network_twin(*m);
    for (const char* rule : {"maxweight", "backpressure", "cmu", "longest-queue", "lbfs", "fbfs",
                             "priority:3,1,2", "work-conserving-random", "maxweight(ties=random)",
                             "cmu(ties=longest)", "longest-queue(ties=longest)"}) {
      auto a = builtin_policies().create(*m, rule);
      auto b = builtin_policies().create(*twin, rule);
      int differences = 0, decisions = 0;
      for (double x = 0; x <= 4; ++x) {
        for (double y = 0; y <= 4; ++y) {
          for (double z = 0; z <= 4; ++z) {
            const std::vector<double> s{x, y, z};
            for (std::uint64_t seed = 1; seed <= 8; ++seed) {
              Rng p1(seed), a1(seed, 0, 0, Task::kAction), p2(seed), a2(seed, 0, 0, Task::kAction);
              differences += served(*m, a->decide(s, p1, a1).action, s) !=
                             served(*twin, b->decide(s, p2, a2).action, s);
              ++decisions;
            }
          }
        }
      }
      EXPECT_EQ(differences, 0) << rule << " over " << decisions << " decisions";
    }
  }
  // And the built-in two_queue against the shipped networks/two_queue.toml.
  auto tq = builtin_models().create("two_queue");
  auto net = builtin_models().create("network", {{"spec", "two_queue"}});
  for (const char* rule : {"cmu", "longest-queue", "maxweight"}) {
    auto a = builtin_policies().create(*tq, rule);
    auto b = builtin_policies().create(*net, rule);
    for (double x = 0; x <= 6; ++x) {
      for (double y = 0; y <= 6; ++y) {
        const std::vector<double> s{x, y};
        Rng p1(3), a1(3), p2(3), a2(3);
        EXPECT_EQ(served(*tq, a->decide(s, p1, a1).action, s),
                  served(*net, b->decide(s, p2, a2).action, s))
            << rule << " at " << x << "," << y;
      }
    }
  }
}

TEST(QueueingRules, TieBreakingIsTheDocumentedParameter) {
  auto m = builtin_models().create("two_queue", {{"mu", "0.9,0.9"}});
  auto decide = [&](const std::string& rule, std::vector<double> s, std::uint64_t seed) {
    Rng p(seed), a(seed);
    return builtin_policies().create(*m, rule)->decide(s, p, a).action;
  };
  // cmu indices tie (c mu = 0.9 each): index picks queue 1, longest the longer queue.
  EXPECT_EQ(decide("cmu", {1, 5}, 1), 0u);  // the default: lowest index
  EXPECT_EQ(decide("cmu(ties=longest)", {1, 5}, 1), 1u);
  EXPECT_EQ(decide("cmu(ties=longest)", {5, 1}, 1), 0u);
  // Random ties: both queues come up, and only tied queues ever do.
  int first = 0;
  for (std::uint64_t seed = 0; seed < 400; ++seed)
    first += decide("maxweight(ties=random)", {3, 3}, seed) == 0;
  EXPECT_GT(first, 150);
  EXPECT_LT(first, 250);
  for (std::uint64_t seed = 0; seed < 50; ++seed) {
    EXPECT_EQ(decide("maxweight(ties=random)", {3, 4}, seed), 1u);
  }
}

TEST(ModelRegistry, DefaultsComeFromTheSchemaAndEveryModelRecordsThem) {
  for (const auto& e : builtin_models().entries()) {
    if (e.name == "network") {
      EXPECT_THROW(builtin_models().create(e.name), Error);  // no default spec: it must be named
      continue;
    }
    auto m = builtin_models().create(e.name);
    const ParamMap recorded = m->params();
    for (const auto& d : e.params.defs()) {
      if (!d.default_text()) continue;
      ASSERT_TRUE(recorded.count(d.name())) << e.name << " does not record " << d.name();
      EXPECT_EQ(recorded.at(d.name()), *d.default_text()) << e.name << ": " << d.name();
    }
    // Rebuilding from what it recorded gives the same parameters.
    EXPECT_EQ(builtin_models().create(e.name, recorded)->params(), recorded) << e.name;
  }
  // two_queue's defaults are SingleServerParams{}'s: one source, no drift.
  const SingleServerParams d;
  EXPECT_EQ(builtin_models().create("two_queue")->params().at("lambda"),
            format_double_list(d.lambda));
}

}  // namespace
}  // namespace stablerl
