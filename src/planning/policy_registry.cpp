#include "stablerl/planning/policy_registry.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "registry_parts.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/adaptive_policy.hpp"
#include "stablerl/planning/oracle_registry.hpp"
#include "stablerl/planning/planner_policy.hpp"
#include "stablerl/planning/rules.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {

std::unique_ptr<Policy> ResolvedPolicy::build(const Model& model,
                                              const PolicyContext& context) const {
  return entry->make(model, params, context);
}

ResolvedPolicy PolicyRegistry::resolve(const Model& model, const ComponentSpec& spec,
                                       const ParamMap& extra, const PolicyContext& context,
                                       const FieldNamer& namer) const {
  const PolicyEntry& e = entry(spec.name);
  ParamMap given = spec.params;
  if (!spec.positional.empty()) {
    if (e.positional.empty()) {
      throw Error(
          "policy", spec.name + ":" + spec.positional,
          fmt::format("'{}' without an argument, or {}(key=value, ...)", spec.name, spec.name));
    }
    given[e.positional] = spec.positional;
  }
  for (const auto& [key, value] : extra) {
    if (given.count(key)) {
      throw Error(namer ? namer(key) : key, value,
                  "a value set once (it is set in the policy spec as well)");
    }
    given[key] = value;
  }
  if (e.unsupported) {
    if (auto why = e.unsupported(model)) throw Error("policy", spec.name, *why);
  }
  ResolvedPolicy r;
  r.entry = &e;
  r.params = e.params.resolve(given, "policy " + spec.name, namer);
  // Nested policy specs (value-iteration's outside, a rollout's base policy) resolve now, with
  // the rest, so that a bad one is refused before anything runs, naming its parameter.
  for (const ParamDef& d : e.params.defs()) {
    if (!d.names_policy() || !given.count(d.name())) continue;
    const std::string text = r.params.text(d.name());
    const auto& words = d.policy_keywords();
    if (std::find(words.begin(), words.end(), text) != words.end()) continue;
    const std::string field = namer ? namer(d.name()) : d.name();
    std::string allowed = words.empty()
                              ? std::string("a policy spec")
                              : fmt::format("{} or a policy spec", fmt::join(words, ", "));
    try {
      const ResolvedPolicy nested = resolve(model, parse_component_spec(text, field), {}, context);
      if (nested.entry == &e) {
        throw Error(field, text, fmt::format("{} other than {} itself", allowed, spec.name));
      }
      if (!d.policy_may_plan() && nested.samples_per_decision > 0) {
        throw Error(field, text,
                    "a policy that does not plan (a rule such as maxweight, lbfs or cmu, or a "
                    "solved value-iteration policy)");
      }
    } catch (const Error& err) {
      if (err.field() == field) throw;
      throw Error(fmt::format("policy {}: {}", spec.name, field), text,
                  fmt::format("{} that {} accepts ({})", allowed, model.name(), err.what()));
    }
  }
  if (e.cost) r.samples_per_decision = e.cost(model, r.params, context);
  if (e.memory) r.memory = e.memory(model, r.params, context);
  return r;
}

std::unique_ptr<Policy> PolicyRegistry::create(const Model& model, const std::string& spec,
                                               const ParamMap& extra,
                                               const PolicyContext& context) const {
  const ResolvedPolicy r = resolve(model, parse_component_spec(spec, "policy"), extra, context);
  // The guards run before anything is built, here as in the run API.
  if (r.samples_per_decision > context.budget) {
    throw Error("budget", format_double(context.budget),
                fmt::format("at least the {:.3g} samples per decision that policy {} on {} "
                            "would draw; lower C or H, or raise the budget",
                            r.samples_per_decision, spec, model.name()));
  }
  check_memory("memory", r.memory.shared + r.memory.per_instance, context.memory,
               "policy " + spec + " on " + model.name());
  return r.build(model, context);
}

std::optional<std::string> needs_queueing(const Model& model) {
  if (model.queueing()) return std::nullopt;
  return fmt::format(
      "a policy defined for model '{}'; this rule needs a queueing model (classes and servers: "
      "two_queue, single_server, workload or a network)",
      model.name());
}

std::optional<std::string> needs_truncation(const Model& model) {
  if (model.queueing() && model.integer_states()) return std::nullopt;
  return fmt::format(
      "a policy for a queueing model whose state counts jobs, which value iteration truncates "
      "to a box; '{}' has no truncation",
      model.name());
}

namespace {

ParamDef tau_param() {
  return ParamDef("tau", ParamType::kDouble)
      .def(0.01)
      .at_least(0)
      .doc("Boltzmann temperature (0: greedy); Theorem 1 takes delta = tau^2");
}

ParamDef ties_param(TieBreak fallback) {
  return ParamDef("ties", ParamType::kChoice)
      .choices({"index", "random", "longest"})
      .def(to_string(fallback))
      .doc(
          "among equally good classes: the lowest index, a uniformly random one, or the "
          "longest queue (then the lowest index)");
}

// A planner over `oracle_name`; `preset` replaces the oracle's defaults (a named configuration
// such as rollout), and a preset planner reports `name` as its own.
void add_planner(PolicyRegistry& r, const std::string& name, const std::string& oracle_name,
                 bool greedy, const std::string& description, const ParamMap& preset = {}) {
  const OracleEntry* oracle = &builtin_oracles().entry(oracle_name);
  ParamSchema params;
  for (ParamDef def : oracle->params.defs()) {
    if (auto it = preset.find(def.name()); it != preset.end()) def.def(it->second);
    params.add(std::move(def));
  }
  if (!greedy) {
    params.add(tau_param());
    params.add(ParamDef("temperature", ParamType::kChoice)
                   .choices({"absolute", "relative"})
                   .def(std::string("absolute"))
                   .doc("Boltzmann planners: tau as given (the paper's), or relative: tau x "
                        "(max Q - min Q) at each root, so the choice does not turn uniform "
                        "where the reward's differences are small"));
  }
  params.add(detail::gamma_time_param());
  params.add(detail::work_conserving_param());
  r.add({name,
         description,
         params,
         "",
         {},
         [oracle](const Model& m, const Params& p, const PolicyContext&) {
           return oracle->cost(m, p);
         },
         [oracle, greedy, name, named = !preset.empty()](
             const Model& m, const Params& p, const PolicyContext& c) -> std::unique_ptr<Policy> {
           std::shared_ptr<const WorkConservingModel> view = detail::work_conserving_view(m, p);
           const Params given = detail::with_gamma_time(m, p);
           auto o = oracle->make(view ? static_cast<const Model&>(*view) : m, given);
           o->set_sample_limit(c.budget);
           o->set_memory_limit(c.memory);
           auto policy = std::make_unique<PlannerPolicy>(std::move(o), greedy ? 0.0 : p.real("tau"),
                                                         std::move(view));
           if (!greedy) policy->set_relative_temperature(p.text("temperature") == "relative");
           if (named) policy->set_name(name);
           return policy;
         },
         [oracle](const Model& m, const Params& p, const PolicyContext&) {
           return MemoryEstimate{0, oracle->memory(m, p)};
         }});
}

void add_planners(PolicyRegistry& r) {
  add_planner(r, "sparse-sampling", "vanilla", false,
              "the paper's planner: Boltzmann choice over the sparse-sampling oracle's Q");
  add_planner(r, "greedy-sparse-sampling", "vanilla", true,
              "argmax of the sparse-sampling oracle's Q (ties uniform)");
  add_planner(r, "grid-sparse-sampling", "grid", false,
              "Boltzmann choice over the epsilon-grid oracle's Q (Section 3.2)");
  add_planner(r, "greedy-grid-sparse-sampling", "grid", true,
              "argmax of the epsilon-grid oracle's Q");
  r.add({"adaptive",
         "Section 3.3: delta halves whenever ||s_t|| >= ln^2 t; tau, C and H follow delta",
         AdaptivePolicy::schema(),
         "",
         {},
         [](const Model& m, const Params& p, const PolicyContext& c) {
           return AdaptivePolicy(m, AdaptiveConfig::from(p, c.budget))
               .expected_samples_per_decision();
         },
         [](const Model& m, const Params& p, const PolicyContext& c) -> std::unique_ptr<Policy> {
           AdaptiveConfig config = AdaptiveConfig::from(p, c.budget);
           config.memory = c.memory;
           return std::make_unique<AdaptivePolicy>(m, config);
         },
         [](const Model& m, const Params& p, const PolicyContext& c) {
           return MemoryEstimate{
               0, AdaptivePolicy(m, AdaptiveConfig::from(p, c.budget)).memory_bound()};
         }});
}

using Kind = QueueingRule::Kind;

// A rule with a `ties` parameter (or none when ties cannot happen).
void add_rule(PolicyRegistry& r, const std::string& name, Kind kind, std::optional<TieBreak> ties,
              const std::string& description,
              std::function<std::vector<std::size_t>(const QueueingModel&)> ranks = {}) {
  ParamSchema params;
  if (ties) params.add(ties_param(*ties));
  r.add({name,
         description,
         params,
         "",
         needs_queueing,
         {},
         [name, kind, ranks](const Model& m, const Params& p,
                             const PolicyContext&) -> std::unique_ptr<Policy> {
           const TieBreak t =
               p.has("ties") ? parse_tie_break("ties", p.text("ties")) : TieBreak::kIndex;
           std::vector<std::size_t> rank;
           if (ranks) rank = ranks(*m.queueing());
           return std::make_unique<QueueingRule>(m, kind, t, std::move(rank), name, p.texts());
         }});
}

// LBFS / FBFS: classes ranked by route depth, deeper first for LBFS.
std::vector<std::size_t> depth_ranks(const QueueingModel& q, bool last_first) {
  std::vector<std::size_t> depth = route_depths(q), order(q.num_classes()), rank(q.num_classes());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return last_first ? depth[a] > depth[b] : depth[a] < depth[b];
  });
  for (std::size_t i = 0; i < order.size(); ++i) rank[order[i]] = i;
  return rank;
}

void add_priority(PolicyRegistry& r) {
  r.add({"priority",
         "static preemptive priority: each server serves the first nonempty class of ORDER "
         "(priority:2,1)",
         ParamSchema{ParamDef("order", ParamType::kIntList)
                         .derived()
                         .doc("the classes 1..K from highest to lowest priority (required)")},
         "order",
         needs_queueing,
         {},
         [](const Model& m, const Params& p, const PolicyContext&) -> std::unique_ptr<Policy> {
           const std::size_t n = m.queueing()->num_classes();
           const std::vector<std::int64_t> order =
               p.has("order") ? p.int_list("order") : std::vector<std::int64_t>{};
           std::vector<std::size_t> rank(n, n);
           bool ok = order.size() == n;
           for (std::size_t i = 0; i < order.size() && ok; ++i) {
             const std::int64_t k = order[i];
             ok = k >= 1 && k <= static_cast<std::int64_t>(n) &&
                  rank[static_cast<std::size_t>(k - 1)] == n;
             if (ok) rank[static_cast<std::size_t>(k - 1)] = i;
           }
           const std::string text = p.has("order") ? p.texts().at("order") : "";
           if (!ok) {
             throw Error("priority order", text,
                         fmt::format("a permutation of the classes 1..{}, e.g. priority:{}", n,
                                     n == 2 ? "2,1" : "2,1,3"));
           }
           return std::make_unique<QueueingRule>(m, Kind::kPriority, TieBreak::kIndex,
                                                 std::move(rank), "priority:" + text, p.texts());
         }});
}

void add_rules(PolicyRegistry& r) {
  add_rule(r, "maxweight", Kind::kMaxWeight, TieBreak::kIndex,
           "each server serves the nonempty class with the largest q_k mu[s][k]");
  add_rule(r, "cost-maxweight", Kind::kCostMaxWeight, TieBreak::kIndex,
           "each server serves the nonempty class with the largest c_k q_k mu[s][k] (MaxWeight "
           "weighted by holding cost; the same as maxweight when all costs are equal)");
  add_rule(r, "backpressure", Kind::kBackpressure, TieBreak::kIndex,
           "each server serves the class with the largest positive (q_k - sum_j R_kj q_j) "
           "mu[s][k], else idles");
  add_rule(r, "cmu", Kind::kCMu, TieBreak::kIndex,
           "each server serves the nonempty class with the largest c_k mu[s][k]");
  add_rule(r, "longest-queue", Kind::kLongestQueue, TieBreak::kRandom,
           "each server serves its longest nonempty class");
  add_priority(r);
  add_rule(r, "lbfs", Kind::kPriority, std::nullopt,
           "last buffer first served: priority to the classes deepest along the routes",
           [](const QueueingModel& q) { return depth_ranks(q, true); });
  add_rule(r, "fbfs", Kind::kPriority, std::nullopt,
           "first buffer first served: priority to the classes nearest the arrivals",
           [](const QueueingModel& q) { return depth_ranks(q, false); });
  add_rule(r, "work-conserving-random", Kind::kRandomNonempty, std::nullopt,
           "each server serves a uniformly random nonempty class");
  r.add({"random",
         "a uniformly random action (may serve an empty queue or idle)",
         {},
         "",
         {},
         {},
         [](const Model& m, const Params&, const PolicyContext&) -> std::unique_ptr<Policy> {
           return std::make_unique<UniformRandomPolicy>(m.num_actions());
         }});
}

void add_value_iteration(PolicyRegistry& r) {
  r.add({"value-iteration",
         "the exact optimum of the model truncated to {0..cap}^d, at the nearest box state",
         ParamSchema{ParamDef("cap", ParamType::kInt)
                         .def(std::int64_t{50})
                         .at_least(1)
                         .doc("queue cap M of value-iteration: the box {0..M}^d"),
                     gamma_param(),
                     ParamDef("average", ParamType::kBool)
                         .def(false)
                         .doc("value-iteration: optimise the average reward (relative value "
                              "iteration) instead of the discounted one"),
                     ParamDef("lost_jobs", ParamType::kChoice)
                         .choices({"auto", "block", "charge"})
                         .def(std::string("auto"))
                         .doc("value-iteration: what a job turned away at the cap costs: "
                              "nothing (block), or its least holding cost in the untruncated "
                              "system (charge); auto charges for linear rewards on queueing "
                              "models"),
                     ParamDef("non_idling", ParamType::kChoice)
                         .choices({"auto", "edge", "everywhere", "off"})
                         .def(std::string("auto"))
                         .doc("value-iteration: where an action that leaves a server without "
                              "work while its classes hold jobs is replaced by the best one "
                              "that does not (edge: on the box edge and outside it; auto: edge "
                              "on queueing models, else off)"),
                     ParamDef("outside", ParamType::kString)
                         .def(std::string("auto"))
                         .policy_spec({"auto", "nearest"})
                         .doc("value-iteration: the policy at states outside the box: nearest "
                              "(the nearest box state's action) or any policy spec; auto: "
                              "maxweight on queueing models, else nearest")},
         "",
         needs_truncation,
         {},
         [](const Model& m, const Params& p, const PolicyContext& c) -> std::unique_ptr<Policy> {
           const std::int64_t cap = p.integer("cap");
           std::shared_ptr<const Model> box = truncate(m, cap);
           const std::string lost = p.text("lost_jobs");
           const LostJobs lost_jobs =
               lost == "charge" || (lost == "auto" && box->queueing() != nullptr &&
                                    !box->reward_bounds().bounded())
                   ? LostJobs::kCharge
                   : LostJobs::kBlock;
           std::shared_ptr<const ValueIterationSolution> solution;
           if (p.flag("average")) {
             AverageConfig c{cap};
             // The policy needs the optimal actions, not the gain's ninth digit.
             c.tolerance = 1e-6;
             c.lost_jobs = lost_jobs;
             solution = std::make_shared<const ValueIterationSolution>(solve_average(*box, c));
           } else {
             ValueIterationConfig c{p.real("gamma"), cap};
             c.lost_jobs = lost_jobs;
             solution = std::make_shared<const ValueIterationSolution>(solve_discounted(*box, c));
           }
           const std::string idle = p.text("non_idling");
           const NonIdling non_idling =
               idle == "everywhere" ? NonIdling::kEverywhere
               : idle == "edge" || (idle == "auto" && box->queueing() != nullptr) ? NonIdling::kEdge
                                                                                  : NonIdling::kOff;
           auto policy =
               std::make_unique<ValueIterationPolicy>(std::move(solution), box, non_idling);
           std::string outside = p.text("outside");
           if (outside == "auto") outside = box->queueing() ? "maxweight" : "nearest";
           if (outside == "value-iteration" || outside.rfind("value-iteration(", 0) == 0) {
             throw Error("outside", outside, "nearest or a policy other than value-iteration");
           }
           if (outside != "nearest") {
             policy->set_outside(policy_registry().create(m, outside, {}, c));
           }
           return policy;
         },
         [](const Model& m, const Params& p, const PolicyContext&) {
           return MemoryEstimate{box_memory_bound(*truncate(m, p.integer("cap")), p.integer("cap")),
                                 0};
         }});
}

}  // namespace

void register_builtin_policies(PolicyRegistry& registry) {
  add_planners(registry);
  add_rules(registry);
  add_value_iteration(registry);
  detail::add_tabular_learners(registry);
  detail::add_rollout_policies(registry);
  detail::add_quadratic_policies(registry);
}

PolicyRegistry& policy_registry() {
  static PolicyRegistry registry = [] {
    PolicyRegistry r;
    register_builtin_policies(r);
    return r;
  }();
  return registry;
}

const PolicyRegistry& builtin_policies() {
  return policy_registry();
}

}  // namespace stablerl
