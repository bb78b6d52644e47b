#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "models/value_sums_check.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/models/network.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/value_iteration.hpp"
#include "transition_moments.hpp"

namespace stablerl {
namespace {

TEST(Network, TrafficEquationsAndLoadsOfTheBuiltIns) {
  struct Expected {
    std::string name;
    std::vector<double> arrival, load;
  };
  const std::vector<Expected> cases{
      {"two_queue", {0.3, 0.3}, {0.3 / 0.9 * 2}},
      {"single_server", {0.25, 0.25, 0.25}, {0.25 / 0.9 * 3}},
      {"tandem", {0.3, 0.3, 0.3}, {0.3 / 0.9, 0.3 / 0.8, 0.3 / 0.7}},
      {"lu_kumar", {0.3, 0.3, 0.3, 0.3}, {0.3 / 0.9 + 0.3 / 0.5, 0.3 / 0.5 + 0.3 / 0.9}},
      {"rybko_stolyar", {0.3, 0.3, 0.3, 0.3}, {0.3 / 0.9 + 0.3 / 0.5, 0.3 / 0.5 + 0.3 / 0.9}},
      {"reentrant_line", {0.2, 0.2, 0.2, 0.2, 0.2, 0.2}, {0.4 / 0.8, 0.4 / 0.6, 0.4 / 0.7}},
      {"criss_cross_il", {0.3, 0.3, 0.3}, {0.3, 0.2}},
      {"criss_cross_im", {0.6, 0.6, 0.6}, {0.6, 0.4}},
      {"criss_cross_ih", {0.9, 0.9, 0.9}, {0.9, 0.6}},
      {"criss_cross_bl", {0.3, 0.3, 0.3}, {0.3, 0.3}},
      {"criss_cross_bm", {0.6, 0.6, 0.6}, {0.6, 0.6}},
      {"criss_cross_bh", {0.9, 0.9, 0.9}, {0.9, 0.9}},
      {"n_model", {0.7, 0.35}, {0.0, 0.35 / 0.6}},  // class 1 is flexible
      {"switch_2x2", {0.4, 0.35, 0.35, 0.4}, {0.75, 0.75}},
  };
  for (const auto& c : cases) {
    NetworkSpec spec = load_network(c.name);
    TrafficReport t = traffic_equations(spec);
    ASSERT_EQ(t.arrival.size(), c.arrival.size()) << c.name;
    for (std::size_t k = 0; k < c.arrival.size(); ++k) {
      EXPECT_NEAR(t.arrival[k], c.arrival[k], 1e-12) << c.name << " class " << k + 1;
    }
    for (std::size_t s = 0; s < c.load.size(); ++s) {
      EXPECT_NEAR(t.load[s], c.load[s], 1e-12) << c.name << " server " << s + 1;
    }
  }
  EXPECT_EQ(traffic_equations(load_network("n_model")).flexible, std::vector<std::size_t>{0});
  // A probabilistic feedback route: a = 0.2 / (1 - 0.5).
  NetworkSpec fb = parse_network_toml(
      "[[class]]\nlambda = 0.2\nroute = [0.5]\n[[server]]\nmu = [0.9]\n", "feedback.toml");
  EXPECT_NEAR(traffic_equations(fb).arrival[0], 0.4, 1e-12);
}

TEST(Network, SpecRoundTripsThroughToml) {
  for (const std::string& name : builtin_network_names()) {
    NetworkSpec spec = load_network(name);
    NetworkSpec again = parse_network_toml(spec.to_toml(), name + " (round trip)");
    EXPECT_EQ(again.to_toml(), spec.to_toml()) << name;
  }
}

// Rates, costs and initial states are refused where a derived figure would stop being a
// number: two rates of 1e308 overflowed the uniformization constant to inf, every event
// probability read 0, and an overloaded network looked empty and stable.
TEST(Network, RatesCostsAndInitialStatesWhoseFiguresOverflowAreRefused) {
  auto field_of = [](const std::string& toml) {
    try {
      Network net(parse_network_toml(toml, "edge.toml"), "edge", {}, 0);
    } catch (const Error& e) {
      return e.has_field() ? e.field() : std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string head = "time = \"uniformized\"\n";
  EXPECT_EQ(field_of(head + "[[class]]\nlambda = 1e308\n[[class]]\nlambda = 1e308\n"
                            "[[server]]\nmu = [1, 1]\n"),
            "rates");
  EXPECT_EQ(field_of(head + "[[class]]\nlambda = 1e300\n[[server]]\nmu = [1e300]\n"), "no error");
  EXPECT_EQ(field_of("[[class]]\nlambda = 0.1\ninit = 1e300\n[[server]]\nmu = [0.5]\n"),
            "class 1 (k1) init");
  EXPECT_EQ(field_of("[[class]]\nlambda = 0.1\ninit = 1e15\n[[server]]\nmu = [0.5]\n"), "no error");
  EXPECT_EQ(field_of("[[class]]\nlambda = 0.1\ncost = 1e300\n[[server]]\nmu = [0.5]\n"),
            "class 1 (k1) cost");
  EXPECT_EQ(field_of(head + "uniformization = inf\n[[class]]\nlambda = 1\n[[server]]\n"
                            "mu = [1]\n"),
            "edge.toml:2: 'uniformization' must be finite");
}

TEST(Network, NamesWithEscapesRoundTrip) {
  // Found by the fuzzer: names with backslashes, quotes and control characters must be escaped.
  NetworkSpec spec = parse_network_toml(
      "name = \"a\\\\b\\\"c\\td\\u0001\"\n[[class]]\nlambda = 0.1\n[[server]]\nname = "
      "\"s\\\\\\\\1\"\n"
      "mu = [0.5]\n",
      "escapes.toml");
  EXPECT_EQ(spec.name, "a\\b\"c\td\x01");
  NetworkSpec again = parse_network_toml(spec.to_toml(), "again.toml");
  EXPECT_EQ(again.name, spec.name);
  EXPECT_EQ(again.servers[0].name, "s\\\\1");
  EXPECT_EQ(again.to_toml(), spec.to_toml());
  // Class names too (they were written unescaped: a"b did not read back).
  NetworkSpec quoted = parse_network_toml(
      "[[class]]\nname = \"a\\\"b\"\nlambda = 0.1\n[[class]]\nname = 'c\\d'\n[[server]]\n"
      "mu = [0.5, 0.5]\n",
      "class-names.toml");
  NetworkSpec back = parse_network_toml(quoted.to_toml(), "again.toml");
  EXPECT_EQ(back.classes[0].name, "a\"b");
  EXPECT_EQ(back.classes[1].name, "c\\d");
  // Found by the fuzzer: a newline and a run of single quotes, which toml++'s own writer put
  // in a multi-line literal string that cannot hold three quotes in a row.
  NetworkSpec run = parse_network_toml(
      "[[class]]\nlambda = 0.1\n[[server]]\nname = \"s\\\\'''''\\next\"\n"
      "mu = [0.5]\n",
      "quote-run.toml");
  EXPECT_EQ(run.servers[0].name, "s\\'''''\next");
  NetworkSpec run_back = parse_network_toml(run.to_toml(), "again.toml");
  EXPECT_EQ(run_back.servers[0].name, run.servers[0].name);
  EXPECT_EQ(run_back.to_toml(), run.to_toml());
}

std::string error_of(const std::string& toml);

TEST(NetworkSlow, ValidationAndTrafficEquationsScaleToThousandsOfClasses) {
  // 5000 chained classes: the old fixed-point check took K passes of K^2 (past 60 s); the
  // backward search and the component-by-component solve are near-linear in the edges.
  const std::size_t n = 5000;
  std::string toml;
  for (std::size_t k = 1; k <= n; ++k) {
    toml += k == 1 ? "[[class]]\nlambda = 0.01\n" : "[[class]]\n";
    if (k < n) toml += "next = " + std::to_string(k + 1) + "\n";
  }
  toml += "[[server]]\nmu = [";
  for (std::size_t k = 0; k < n; ++k) toml += k ? ", 0.5" : "0.5";
  toml += "]\n";
  NetworkSpec chain = parse_network_toml(toml, "chain.toml");
  TrafficReport t = traffic_equations(chain);
  for (std::size_t k = 0; k < n; k += 997) EXPECT_NEAR(t.arrival[k], 0.01, 1e-15) << k;
  EXPECT_NEAR(t.load[0], n * 0.01 / 0.5, 1e-9);
  // One class more is refused before the 5001 x 5001 routing matrix is allocated.
  EXPECT_NE(error_of(toml + "[[class]]\n").find("at most 5000 classes"), std::string::npos);
}

TEST(Network, TrafficEquationsOfALargeRingMatchTheClosedForm) {
  // k -> k+1 (mod n) with probability 0.9, else exit; arrivals at class 1 only. Then
  // a_k = 0.9^(k-1) a_1 and a_1 = lambda / (1 - 0.9^n). n = 500 takes the iterative path.
  const std::size_t n = 500;
  NetworkSpec ring;
  ring.name = "ring";
  for (std::size_t k = 0; k < n; ++k) {
    NetworkClass c;
    c.name = "k" + std::to_string(k + 1);
    c.lambda = k == 0 ? 0.1 : 0.0;
    c.route.assign(n, 0.0);
    c.route[(k + 1) % n] = 0.9;
    ring.classes.push_back(c);
  }
  ring.servers.push_back({"s1", std::vector<double>(n, 1.0)});
  ring.validate();
  TrafficReport t = traffic_equations(ring);
  const double a1 = 0.1 / (1 - std::pow(0.9, static_cast<double>(n)));
  for (std::size_t k = 0; k < n; k += 37) {
    EXPECT_NEAR(t.arrival[k] / (std::pow(0.9, static_cast<double>(k)) * a1), 1.0, 1e-12) << k;
  }
}

TEST(Network, TwoQueueNetworkHasTheSingleServerTransitions) {
  auto net = builtin_models().create("network", {{"spec", "two_queue"}});
  auto ss = builtin_models().create("two_queue");
  // The network's action 0 idles; actions 1 and 2 serve classes 1 and 2.
  Transitions a, b;
  for (std::vector<double> s : {std::vector<double>{0, 0}, {3, 1}, {0, 2}}) {
    for (std::size_t k = 0; k < 2; ++k) {
      net->transitions(s, k + 1, a);
      ss->transitions(s, k, b);
      std::map<std::vector<double>, double> pa, pb;
      for (std::size_t i = 0; i < a.size(); ++i)
        pa[{a.states[2 * i], a.states[2 * i + 1]}] += a.prob[i];
      for (std::size_t i = 0; i < b.size(); ++i)
        pb[{b.states[2 * i], b.states[2 * i + 1]}] += b.prob[i];
      ASSERT_EQ(pa.size(), pb.size());
      for (const auto& [x, p] : pa) EXPECT_NEAR(p, pb[x], 1e-15);
    }
  }
  EXPECT_EQ(net->action_name(2), "s1:k2");
  EXPECT_EQ(net->action_name(0), "s1:idle");
}

// A slotted network of K classes with independent arrivals (2^K patterns) at one server: with
// 4 classes each action's outcomes are tabulated once, with 16 (2^17 outcomes per action) they
// are past the table's bound and enumerated per call. Both must give the closed forms: total
// mass 1, E[s'_k] = s_k + lambda_k [s_k < cap] - mu [k served], and a class at its buffer loses
// lambda_k per slot.
TEST(Network, SlottedOutcomesTabulatedOrEnumeratedFollowTheClosedForms) {
  for (std::size_t classes : {4u, 16u}) {
    std::string toml;
    std::vector<double> lambda;
    for (std::size_t k = 0; k < classes; ++k) {
      lambda.push_back(0.02 + 0.01 * static_cast<double>(k));
      toml += fmt::format("[[class]]\nlambda = {}\n", lambda.back());
    }
    toml += "[[server]]\nmu = [";
    for (std::size_t k = 0; k < classes; ++k) toml += k ? ", 0.5" : "0.5";
    toml += "]\n";
    const std::int64_t cap = 4;
    Network net(parse_network_toml(toml, "wide.toml"), "wide", {}, cap);
    // Classes at 1, 2, 3 and at the buffer, in turn.
    std::vector<double> s(classes);
    for (std::size_t k = 0; k < classes; ++k) s[k] = static_cast<double>(1 + k % 4);
    Transitions t;
    for (std::size_t a : {std::size_t{0}, std::size_t{2}}) {
      const int served = net.choice(a, 0);
      ASSERT_TRUE(net.transitions(s, a, t));
      const std::size_t outcomes = (std::size_t{1} << classes) * (served >= 0 ? 2 : 1);
      ASSERT_EQ(t.size(), outcomes) << classes << " classes, action " << a;
      const auto [mass, mean] = stablerl::testing::transition_moments(t, classes);
      EXPECT_NEAR(mass, 1.0, 1e-12);
      for (std::size_t k = 0; k < classes; ++k) {
        const bool full = s[k] >= static_cast<double>(cap);
        const double expected =
            s[k] + (full ? 0.0 : lambda[k]) - (served == static_cast<int>(k) ? 0.5 : 0.0);
        EXPECT_NEAR(mean[k], expected, 1e-12) << classes << " classes, class " << k;
        EXPECT_NEAR(t.lost[k], full ? lambda[k] : 0.0, 1e-12) << classes << " classes, " << k;
      }
    }
  }
}

std::string error_of(const std::string& toml) {
  try {
    parse_network_toml(toml, "bad.toml");
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

// A slotted network with drawn routes, two servers on one class and arrivals first.
constexpr const char* kDrawnRoutes = R"(
name = "drawn_routes"
time = "slotted"
slot_order = "arrivals-first"
[[class]]
lambda = 0.3
route = [0, 0.5, 0.25]
[[class]]
lambda = 0.7
[[class]]
route = [0.4, 0, 0]
[[server]]
mu = [0.6, 0, 0.9]
[[server]]
mu = [0.5, 0.8, 0]
[[server]]
mu = [0, 0.3, 0.2]
)";

// A uniformized network with drawn routes (one with mass left over: the job leaves) and two
// servers on one class.
constexpr const char* kUniformizedRoutes = R"(
name = "uniformized_routes"
time = "uniformized"
[[class]]
lambda = 0.3
route = [0, 0.5, 0.25]
[[class]]
lambda = 0.2
route = [0.4, 0, 0]
[[class]]
[[server]]
mu = [0.6, 0, 0.9]
[[server]]
mu = [0.5, 0.8, 0]
)";

// Where a job of class k goes: its single next class, or none, without a draw; else by the
// inverse CDF of its route (a uniform past the route's mass: it leaves).
int reference_route(const Network& net, std::size_t k, Rng& rng) {
  const std::size_t classes = net.num_classes();
  int nonzero = 0, only = -1;
  for (std::size_t j = 0; j < classes; ++j) {
    if (net.routing(k, j) > 0) ++nonzero, only = static_cast<int>(j);
  }
  if (nonzero == 0 || (nonzero == 1 && net.routing(k, static_cast<std::size_t>(only)) == 1.0)) {
    return only;
  }
  const double u = rng.uniform();
  double acc = 0;
  for (std::size_t j = 0; j < classes; ++j) {
    acc += net.routing(k, j);
    if (u < acc) return static_cast<int>(j);
  }
  return -1;
}

// One uniformized event drawn the documented way: the running sums of lambda_k / B, then of
// mu[s][k] / B server by server; the first sum above a uniform names the event (none: nothing
// happens); a service token draws its class's route, and moves a job only where its server
// works on the class and the class holds more jobs than the servers before it on the class.
std::vector<double> reference_event(const Network& net, State s, std::size_t a, double cap,
                                    Rng& rng) {
  const std::size_t classes = net.num_classes(), servers = net.num_servers();
  const double b = net.spec().event_rate();
  std::vector<double> sums;
  double acc = 0;
  for (std::size_t k = 0; k < classes; ++k) sums.push_back(acc += net.arrival_rate(k) / b);
  for (std::size_t sv = 0; sv < servers; ++sv) {
    for (std::size_t k = 0; k < classes; ++k) sums.push_back(acc += net.service_rate(sv, k) / b);
  }
  const double u = rng.uniform();
  std::size_t e = 0;
  while (e < sums.size() && !(u < sums[e])) ++e;
  std::vector<double> q(s.begin(), s.end());
  const auto add = [&](int k) {
    if (k >= 0 && q[static_cast<std::size_t>(k)] < cap) q[static_cast<std::size_t>(k)] += 1;
  };
  if (e == sums.size()) return q;
  if (e < classes) {
    add(static_cast<int>(e));
    return q;
  }
  const std::size_t server = (e - classes) / classes, k = (e - classes) % classes;
  const int to = reference_route(net, k, rng);
  double ahead = 0;
  for (std::size_t sv = 0; sv < server; ++sv)
    ahead += net.served_class(a, sv) == static_cast<int>(k);
  if (net.served_class(a, server) == static_cast<int>(k) && q[k] > ahead) {
    q[k] -= 1;
    add(to);
  }
  return q;
}

// A slot drawn the documented way, from the QueueingModel view alone: each working server's
// completion (uniform() < mu) and, where its class has no single next class, its route by
// inverse CDF; then each class with lambda > 0 its arrival; then arrivals (first or after
// service), service from the counts at that point, routed jobs last, each capped at `cap`.
std::vector<double> reference_slot(const Network& net, State s, std::size_t a, double cap,
                                   Rng& rng) {
  const std::size_t classes = net.num_classes();
  std::vector<int> served, target;
  std::vector<bool> success;
  for (std::size_t sv = 0; sv < net.num_servers(); ++sv) {
    const int k = net.served_class(a, sv);
    if (k < 0) continue;
    const auto kk = static_cast<std::size_t>(k);
    served.push_back(k);
    success.push_back(rng.uniform() < net.service_rate(sv, kk));
    target.push_back(reference_route(net, kk, rng));
  }
  std::vector<bool> arrives(classes, false);
  for (std::size_t k = 0; k < classes; ++k) {
    arrives[k] = net.arrival_rate(k) > 0 && rng.uniform() < net.arrival_rate(k);
  }
  std::vector<double> q(s.begin(), s.end());
  const auto add = [&](int k) {
    if (k >= 0 && q[static_cast<std::size_t>(k)] < cap) q[static_cast<std::size_t>(k)] += 1;
  };
  const bool first = net.spec().slot_order == SlotOrder::kArrivalsFirst;
  for (std::size_t k = 0; first && k < classes; ++k) {
    if (arrives[k]) add(static_cast<int>(k));
  }
  std::vector<int> routed;
  for (std::size_t j = 0; j < served.size(); ++j) {
    double& x = q[static_cast<std::size_t>(served[j])];
    if (!success[j] || x <= 0) continue;
    x -= 1;
    routed.push_back(target[j]);
  }
  for (std::size_t k = 0; !first && k < classes; ++k) {
    if (arrives[k]) add(static_cast<int>(k));
  }
  for (int k : routed) add(k);
  return q;
}

// The slotted sampler (tables per action, the Bernoulli compares on raw bits) against that
// reference, bit for bit and uniform for uniform: every slotted built-in, and a network with
// drawn routes, two servers on one class, arrivals first and a buffer.
TEST(Network, SlottedSamplesAreTheDocumentedSlotDrawnFromTheSameUniforms) {
  const std::string custom = kDrawnRoutes;
  std::vector<std::unique_ptr<Model>> models;
  for (const char* name :
       {"lu_kumar", "rybko_stolyar", "n_model", "reentrant_line", "switch_2x2", "tandem"}) {
    models.push_back(builtin_models().create(name));
  }
  const NetworkSpec spec = parse_network_toml(custom, "custom");
  models.push_back(std::make_unique<Network>(spec, "drawn_routes", ParamMap{}, 0));
  models.push_back(std::make_unique<Network>(spec, "drawn_routes", ParamMap{}, 2));
  models.push_back(models[0]->queueing()->truncated(1));
  int checked = 0;
  for (const auto& m : models) {
    const auto& net = dynamic_cast<const Network&>(*m);
    const double cap = m.get() == models[models.size() - 2].get() ? 2
                       : m.get() == models.back().get()           ? 1
                                                                  : INFINITY;
    const std::size_t dim = m->dim();
    // Beside empty and nonempty classes, a -0.0 count (a valid state) and a NaN one, which
    // the slot serves (its "holds at most 0 jobs" test is false) and never caps.
    std::vector<std::vector<double>> states{std::vector<double>(dim, 0.0),
                                            std::vector<double>(dim, 1.0),
                                            std::vector<double>(dim, 2.0)};
    states.push_back(std::vector<double>(dim, -0.0));
    states.push_back(std::vector<double>(dim, 1.0));
    states.back()[dim - 1] = NAN;
    for (std::vector<double> s : states) {
      if (s[0] == 1.0 || s[0] == 2.0) s[0] = 0;  // one class empty beside the others
      for (std::size_t a = 0; a < m->num_actions(); ++a) {
        Rng fast(3, a), slow(3, a);
        const std::size_t n = 40;
        std::vector<double> next(n * dim), rewards(n);
        m->sample(s, a, n, fast, next, rewards);
        for (std::size_t i = 0; i < n; ++i) {
          const std::vector<double> want = reference_slot(net, s, a, cap, slow);
          // Bit for bit: -0.0 against +0.0 and NaN against NaN count.
          ASSERT_EQ(std::memcmp(next.data() + i * dim, want.data(), dim * sizeof(double)), 0)
              << m->name() << " action " << a << " sample " << i;
          const double r = m->reward(s, a);
          ASSERT_EQ(std::memcmp(&rewards[i], &r, sizeof r), 0);
        }
        ASSERT_EQ(fast.next_u64(), slow.next_u64()) << m->name() << ": the same uniforms";
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 100);
}

// Empty, all at 1, all at -0.0, one NaN count among ones, and `busy` jobs in every class but
// the last (empty).
std::vector<std::vector<double>> probe_states(std::size_t dim, double busy) {
  std::vector<std::vector<double>> states{
      std::vector<double>(dim, 0.0), std::vector<double>(dim, 1.0), std::vector<double>(dim, -0.0)};
  states.push_back(std::vector<double>(dim, 1.0));
  states.back()[0] = NAN;
  states.push_back(std::vector<double>(dim, busy));
  states.back()[dim - 1] = 0;
  return states;
}

// The uniformized sampler (a table per action and event) against that reference, bit for bit
// and uniform for uniform: the uniformized built-ins and a network with drawn routes and two
// servers on one class, with and without a buffer, at empty, -0.0, NaN and busy states.
TEST(Network, UniformizedSamplesAreTheDocumentedEventDrawnFromTheSameUniforms) {
  std::vector<std::unique_ptr<Model>> models;
  for (const char* name :
       {"criss_cross_bh", "criss_cross_ih", "dg_reentrant_6", "n_model_harrison"}) {
    models.push_back(builtin_models().create(name));
  }
  const NetworkSpec routes = parse_network_toml(kUniformizedRoutes, "custom");
  models.push_back(std::make_unique<Network>(routes, "uniformized_routes", ParamMap{}, 0));
  models.push_back(std::make_unique<Network>(routes, "uniformized_routes", ParamMap{}, 1));
  int checked = 0;
  for (const auto& m : models) {
    const auto& net = dynamic_cast<const Network&>(*m);
    const double cap = m.get() == models.back().get() ? 1 : INFINITY;
    const std::size_t dim = m->dim();
    for (const std::vector<double>& s : probe_states(dim, 1.0)) {
      for (std::size_t a = 0; a < m->num_actions(); ++a) {
        Rng fast(5, a), slow(5, a);
        const std::size_t n = 60;
        std::vector<double> next(n * dim), rewards(n);
        m->sample(s, a, n, fast, next, rewards);
        for (std::size_t i = 0; i < n; ++i) {
          const std::vector<double> want = reference_event(net, s, a, cap, slow);
          ASSERT_EQ(std::memcmp(next.data() + i * dim, want.data(), dim * sizeof(double)), 0)
              << m->name() << " action " << a << " sample " << i;
        }
        ASSERT_EQ(fast.next_u64(), slow.next_u64()) << m->name() << ": the same uniforms";
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 100);
}

// Ten built-in networks covering both time models (the criss-cross regimes differ only in
// their rates, so two of them stand for the six).
std::vector<std::unique_ptr<Model>> some_builtin_networks() {
  std::vector<std::unique_ptr<Model>> models;
  for (const char* name :
       {"criss_cross_bh", "criss_cross_ih", "dg_reentrant_6", "n_model_harrison", "lu_kumar",
        "rybko_stolyar", "n_model", "reentrant_line", "switch_2x2", "tandem"}) {
    models.push_back(builtin_models().create(name));
  }
  return models;
}

// The oracle's level above its leaves reads each draw's outcome into the values of the
// outcomes' next states (Network::sample_value_sums): the same sums as the drawn states' values,
// bit for bit and uniform for uniform, with and without a memo, on the built-ins (uniformized
// and slotted) and on networks with drawn routes (where it takes the default), with and without
// a buffer, at empty, -0.0, NaN and busy states.
TEST(Network, ValueSumsAreThoseOfTheSamplesBitForBit) {
  std::vector<std::unique_ptr<Model>> models = some_builtin_networks();
  // Slotted with drawn routes (the default), with and without a buffer.
  models.push_back(std::make_unique<Network>(parse_network_toml(kDrawnRoutes, "custom"),
                                             "drawn_routes", ParamMap{}, 0));
  models.push_back(std::make_unique<Network>(parse_network_toml(kDrawnRoutes, "custom"),
                                             "drawn_routes", ParamMap{}, 2));
  models.push_back(
      std::make_unique<Network>(load_network("lu_kumar"), "lu_kumar_capped", ParamMap{}, 2));
  const NetworkSpec routes = parse_network_toml(kUniformizedRoutes, "custom");
  models.push_back(std::make_unique<Network>(routes, "uniformized_routes", ParamMap{}, 0));
  models.push_back(std::make_unique<Network>(routes, "uniformized_routes", ParamMap{}, 1));
  models.push_back(
      std::make_unique<Network>(load_network("criss_cross_bh"), "capped", ParamMap{}, 1));
  int checked = 0;
  for (const auto& m : models) {
    ValueMemo memo;
    for (int pass = 0; pass < 3; ++pass) {
      for (const std::vector<double>& s : probe_states(m->dim(), 3.0)) {
        for (std::size_t a = 0; a < m->num_actions(); ++a) {
          const std::size_t n = 5 + 11 * static_cast<std::size_t>(pass);
          SCOPED_TRACE(m->name() + ", pass " + std::to_string(pass));
          ASSERT_NO_FATAL_FAILURE(test_support::expect_value_sums_as_drawn(
              *m, *m, s, a, n, false, Rng(7, a, pass), pass == 0 ? nullptr : &memo));
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 100);
}

// Transitions without a buffer come from decoded entries (uniformized) or per-outcome programs
// (slotted); with a buffer no state reaches (10^6) they go through apply(), outcome by outcome.
// The two must agree bit for bit on the built-ins and on a network with drawn routes, two
// servers on a class and arrivals first, at states with empty classes, for every action.
TEST(Network, TransitionsWithoutABufferAreThoseOfABufferNeverReached) {
  std::vector<std::unique_ptr<Model>> models = some_builtin_networks();
  models.push_back(std::make_unique<Network>(parse_network_toml(kDrawnRoutes, "custom"),
                                             "drawn_routes", ParamMap{}, 0));
  // Uniformized with drawn routes: a service token is one entry per next class, and one for
  // the job leaving with the rest of the route's mass.
  models.push_back(std::make_unique<Network>(parse_network_toml(kUniformizedRoutes, "custom"),
                                             "uniformized_routes", ParamMap{}, 0));
  int checked = 0;
  for (const auto& open : models) {
    const std::string name = open->name();
    const auto& net = dynamic_cast<const Network&>(*open);
    const Network capped(net.spec(), name, ParamMap{}, 1000000);
    const std::size_t d = open->dim();
    Rng rng(17);
    for (int trial = 0; trial < 30; ++trial) {
      std::vector<double> s(d);
      for (double& x : s) x = static_cast<double>(rng.below(4));
      if (trial == 0) std::fill(s.begin(), s.end(), -0.0);
      if (trial == 1) s[0] = NAN;
      for (std::size_t a = 0; a < open->num_actions(); ++a) {
        Transitions fast, slow;
        ASSERT_TRUE(open->transitions(s, a, fast));
        ASSERT_TRUE(capped.transitions(s, a, slow));
        ASSERT_EQ(fast.prob, slow.prob) << name;
        ASSERT_EQ(fast.size(), slow.size());
        ASSERT_EQ(std::memcmp(fast.states.data(), slow.states.data(),
                              fast.states.size() * sizeof(double)),
                  0)
            << name << " action " << a << " trial " << trial;
        ASSERT_EQ(std::memcmp(&fast.reward, &slow.reward, sizeof fast.reward), 0);
        ASSERT_EQ(fast.lost, std::vector<double>(d, 0.0));
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(Network, BadSpecsNameTheKey) {
  const std::string server = "[[server]]\nmu = [0.5]\n";
  EXPECT_NE(error_of("[[class]]\nlambda = -0.1\n" + server).find("lambda"), std::string::npos);
  EXPECT_NE(error_of("[[class]]\nlambda = 1.5\n" + server).find("slotted"), std::string::npos);
  EXPECT_NE(
      error_of("[[class]]\nlambda = 0.1\n[[class]]\n" + std::string("[[server]]\nmu = [0.5, 0]\n"))
          .find("no server"),
      std::string::npos);
  EXPECT_NE(
      error_of("[[class]]\nlambda = 0.1\nroute = [0.7]\n[[class]]\n[[server]]\nmu = [0.5, 0.5]\n")
          .find("route"),
      std::string::npos);
  EXPECT_NE(
      error_of("[[class]]\nlambda = 0.1\nroute = [0.6, 0.6]\n[[class]]\n[[server]]\nmu = [0.5, "
               "0.5]\n")
          .find("at most 1"),
      std::string::npos);
  // Class 1 -> 2 -> 1 with no exit.
  EXPECT_NE(
      error_of("[[class]]\nlambda = 0.1\nnext = 2\n[[class]]\nnext = 1\n[[server]]\nmu = [0.5, "
               "0.5]\n")
          .find("leave the network"),
      std::string::npos);
  EXPECT_NE(error_of("[[class]]\nlambda = 0.1\ncolour = 1\n" + server)
                .find("bad.toml:3: unknown key 'colour'"),
            std::string::npos);
  EXPECT_NE(error_of("speed = 1\n[[class]]\n" + server).find("bad.toml:1: unknown key 'speed'"),
            std::string::npos);
  EXPECT_NE(error_of("[[class]]\nnext = 7\n" + server).find("next"), std::string::npos);
  EXPECT_NE(error_of("[[class]\n").find("bad.toml:1"), std::string::npos);
  EXPECT_NE(
      error_of("time = \"uniformized\"\nuniformization = 0.1\n[[class]]\nlambda = 1\n" + server)
          .find("uniformization"),
      std::string::npos);
  EXPECT_THROW(load_network("no_such_network"), Error);
}

TEST(Network, BaselinesPickPerServer) {
  auto m = builtin_models().create("lu_kumar");
  const auto& net = dynamic_cast<const Network&>(*m);
  auto act = [&](const std::string& policy, std::vector<double> q) {
    auto p = builtin_policies().create(*m, policy);
    Rng a(1), b(2);
    std::size_t action = p->decide(q, a, b).action;
    return std::make_pair(net.choice(action, 0), net.choice(action, 1));
  };
  // mu = (0.9, 0.5, 0.9, 0.5); station 1 serves classes 1, 4; station 2 classes 2, 3.
  EXPECT_EQ(act("maxweight", {1, 3, 1, 2}), std::make_pair(3, 1));  // 0.9 vs 1.0; 1.5 vs 0.9
  EXPECT_EQ(act("priority:4,2,3,1", {1, 0, 1, 1}), std::make_pair(3, 2));
  EXPECT_EQ(act("lbfs", {1, 1, 1, 1}), std::make_pair(3, 2));  // deeper classes first
  EXPECT_EQ(act("fbfs", {1, 1, 1, 1}), std::make_pair(0, 1));
  EXPECT_EQ(act("cmu", {1, 1, 1, 1}), std::make_pair(0, 2));
  EXPECT_EQ(act("longest-queue", {0, 0, 0, 0}), std::make_pair(-1, -1));
  // Backpressure: class 1 (q 5) against its downstream class 2 (q 5) has weight 0: idle unless
  // class 4 (which exits) has work.
  EXPECT_EQ(act("backpressure", {5, 5, 0, 0}), std::make_pair(-1, 1));
  EXPECT_THROW(builtin_policies().create(*m, "priority:1,2"), Error);
}

TEST(Network, CostMaxWeightWeighsQueuesByHoldingCost) {
  // Harrison's N-model: server 2 serves class 1 at rate 1/2 or class 2 at rate 1; costs (3, 1).
  auto m = builtin_models().create("n_model_harrison");
  const auto& net = dynamic_cast<const Network&>(*m);
  auto second = [&](const std::string& policy, std::vector<double> q) {
    auto p = builtin_policies().create(*m, policy);
    Rng a(1), b(2);
    return net.choice(p->decide(q, a, b).action, 1);
  };
  EXPECT_EQ(second("cost-maxweight", {2, 5}), 1);  // 3 * 2 / 2 = 3 < 5
  EXPECT_EQ(second("cost-maxweight", {4, 5}), 0);  // 3 * 4 / 2 = 6 > 5
  EXPECT_EQ(second("maxweight", {4, 5}), 1);       // 4 / 2 = 2 < 5: blind to the costs
  EXPECT_EQ(second("cost-maxweight", {4, 0}), 0);  // never an empty class
}

TEST(Network, SwitchActionsAreMatchingsAndMaxWeightPicksTheHeaviest) {
  auto m = builtin_models().create("switch_2x2");
  const auto& net = dynamic_cast<const Network&>(*m);
  // Inputs choose among {idle, 2 queues}: 9 products, minus the 2 that send both inputs to one
  // output.
  EXPECT_EQ(m->num_actions(), 7u);
  for (std::size_t a = 0; a < m->num_actions(); ++a) {
    int c1 = net.choice(a, 0), c2 = net.choice(a, 1);
    EXPECT_FALSE(c1 == 0 && c2 == 2) << m->action_name(a);  // both to output 1
    EXPECT_FALSE(c1 == 1 && c2 == 3) << m->action_name(a);  // both to output 2
  }
  auto p = builtin_policies().create(*m, "maxweight");
  Rng r1(1), r2(2);
  // Weights q: (1, 5, 4, 1). Matchings: {k1, k4} = 2, {k2, k3} = 9.
  std::size_t a = p->decide(std::vector<double>{1, 5, 4, 1}, r1, r2).action;
  EXPECT_EQ(net.choice(a, 0), 1);
  EXPECT_EQ(net.choice(a, 1), 2);
  EXPECT_THROW(net.action_for(std::vector<int>{0, 2}), Error);
  EXPECT_NE(error_of("exclusive = [[1, 5]]\n[[class]]\nlambda = 0.1\n[[server]]\nmu = [0.5]\n")
                .find("exclusive"),
            std::string::npos);
}

TEST(NetworkSlow, CrissCrossClassOnePriorityMatchesTheClosedForm) {
  // Station 1 with strict priority to class 1 is a work-conserving M/M/1 (mu_1 = mu_3) and
  // class-1 departures are Poisson, so E[jobs] = rho_1/(1-rho_1) + rho_2/(1-rho_2).
  for (const char* name : {"criss_cross_il", "criss_cross_bl"}) {
    auto m = builtin_models().create(name);
    const auto& spec = dynamic_cast<const Network&>(*m).spec();
    const double l = spec.classes[0].lambda, rho1 = 2 * l / 2, rho2 = l / spec.servers[1].mu[1];
    const double exact = rho1 / (1 - rho1) + rho2 / (1 - rho2);
    auto prio = builtin_policies().create(*m, "priority:1,3,2");
    const std::int64_t cap = 18;  // P(station 1 holds > 18 jobs) = 0.3^19: negligible
    auto box = truncate(*m, cap);
    double gain = evaluate_average(*box, {cap}, [&](State s) {
      Rng a(0), b(0);
      return prio->decide(s, a, b).action;
    });
    EXPECT_NEAR(-gain, exact, 1e-3) << name;
    // The optimal policy can only do better.
    EXPECT_LE(-solve_average(*box, {cap}).gain, -gain + 1e-9) << name;
    // Simulation: the time-average number of jobs within its 4-standard-error band.
    SimulationConfig c;
    c.steps = 200000;
    c.reps = 8;
    c.every = 0;
    auto res = simulate(*m, *prio, c);
    Aggregate agg = aggregate(res);
    EXPECT_NEAR(agg.time_avg_l1.mean, exact, 4 * agg.time_avg_l1.se) << name;
  }
}

TEST(Network, AverageCostOptimumOfTheSingleServerIsTheCMuRule) {
  auto m = builtin_models().create("two_queue",
                                   {{"reward", "linear"}, {"cost", "1,2"}, {"mu", "0.9,0.6"}});
  auto sol = solve_average(*truncate(*m, 40), {40});
  for (double x = 0; x <= 12; ++x) {
    for (double y = 0; y <= 12; ++y) {
      if (x + y == 0) continue;
      std::vector<double> s{x, y};
      EXPECT_EQ(sol.policy[sol.index(s)], y > 0 ? 1u : 0u) << x << "," << y;
    }
  }
}

TEST(Network, LuKumarBadPriorityGrowsWhileLbfsAndMaxWeightDoNot) {
  auto m = builtin_models().create("lu_kumar");
  auto growth = [&](const std::string& policy) {
    SimulationConfig c;
    c.steps = 200000;
    c.reps = 4;
    c.every = 0;
    return *diagnose_result(simulate(*m, *builtin_policies().create(*m, policy), c));
  };
  StabilityReport bad = growth("priority:4,2,3,1");
  EXPECT_GT(bad.slope_lo, 0.0) << bad.reason;
  for (const char* p : {"lbfs", "maxweight"}) {
    StabilityReport ok = growth(p);
    EXPECT_LE(ok.slope_lo, 0.0) << p << ": " << ok.reason;
    EXPECT_NE(ok.verdict, "unstable") << p;
  }
}

}  // namespace
}  // namespace stablerl
