#pragma once
// Policies by name with typed parameters, beside the model registry. Each entry declares what
// a model must offer to run it (a capability predicate over the model's interfaces, never a
// dynamic_cast), estimates its samples per decision from the parameters alone (so the cost
// guard refuses before anything is built), and builds the policy.
//
// Spec strings: "cmu", "priority:2,1" (the entry's positional parameter), or
// "sparse-sampling(C=8,H=6,tau=0.05)". Adding a policy is one Policy subclass and one
// registry.add({...}) call.

#include <atomic>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// What a run lends the policies it creates.
struct PolicyContext {
  /// Samples per decision the run allows (its cost-guard budget): policies that pick their own
  /// planning parameters (adaptive) never exceed it.
  double budget = 1e8;
  /// Bytes one policy instance may hold; planners whose tables grow during a decision stop it
  /// with an Error naming memory beyond this.
  double memory = std::numeric_limits<double>::infinity();
  /// The run's stop flag (SIGINT in sweeps and experiments): policies that train before the
  /// run (policy-search) poll it and throw stablerl::Interrupted once it is set.
  const std::atomic<bool>* stop = nullptr;
  /// Where a policy that trains before the run reports its progress; empty: nowhere.
  TrainingCallback progress;
};

/// What a policy will hold: `shared` once (a value-iteration table its clones share) and
/// `per_instance` for each replication running at a time (a planner's scratch and tables).
struct MemoryEstimate {
  double shared = 0, per_instance = 0;
};

/// A registered policy.
struct PolicyEntry {
  std::string name;
  std::string description;
  ParamSchema params;
  /// The parameter `name:ARG` sets (e.g. priority's `order`); empty when there is none.
  std::string positional;
  /// Why `model` cannot run this policy, or nullopt when it can.
  std::function<std::optional<std::string>(const Model&)> unsupported;
  /// Samples one decision draws (an upper bound), from the parameters alone; empty: none.
  std::function<double(const Model&, const Params&, const PolicyContext&)> cost;
  std::function<std::unique_ptr<Policy>(const Model&, const Params&, const PolicyContext&)> make;
  /// Bytes it will hold (an upper bound), from the parameters alone; empty: negligible.
  std::function<MemoryEstimate(const Model&, const Params&, const PolicyContext&)> memory = {};
};

/// A policy spec checked against its entry and a model, before anything is built.
struct ResolvedPolicy {
  const PolicyEntry* entry = nullptr;
  Params params;
  double samples_per_decision = 0;  ///< the cost estimate, for the guard
  MemoryEstimate memory;            ///< the memory estimate, for the guard
  /// Builds it; `model` must outlive the policy.
  std::unique_ptr<Policy> build(const Model& model, const PolicyContext& context) const;
};

/// The name -> policy table.
class PolicyRegistry {
 public:
  PolicyRegistry() : table_("policy") {}
  void add(PolicyEntry entry) { table_.add(std::move(entry)); }

  /// Resolves `spec` plus `extra` parameters (e.g. from command-line flags; a key set in both
  /// is an error) for `model`: unknown names and parameters, values out of range and models
  /// without the needed capabilities throw stablerl::Error. Builds nothing.
  ResolvedPolicy resolve(const Model& model, const ComponentSpec& spec, const ParamMap& extra = {},
                         const PolicyContext& context = {}, const FieldNamer& namer = {}) const;
  /// resolve(), the cost and memory guards (context.budget, context.memory), then build().
  std::unique_ptr<Policy> create(const Model& model, const std::string& spec,
                                 const ParamMap& extra = {},
                                 const PolicyContext& context = {}) const;

  const PolicyEntry& entry(const std::string& name) const { return table_.entry(name); }
  const PolicyEntry* find(const std::string& name) const { return table_.find(name); }
  std::vector<std::string> names() const { return table_.names(); }
  const std::vector<PolicyEntry>& entries() const { return table_.entries(); }

 private:
  NamedTable<PolicyEntry> table_;
};

/// Capability predicates for PolicyEntry::unsupported.
std::optional<std::string> needs_queueing(const Model& model);
std::optional<std::string> needs_truncation(const Model& model);

/// Registers the paper's planners (sparse-sampling, grid-sparse-sampling, their greedy
/// versions, adaptive), the queueing rules (maxweight, backpressure, cmu, longest-queue,
/// priority, lbfs, fbfs, work-conserving-random), random and value-iteration.
void register_builtin_policies(PolicyRegistry& registry);
/// The process-wide registry that runs and the CLI create policies from: the built-ins, plus
/// whatever a program adds (add before running; it is not locked).
PolicyRegistry& policy_registry();
/// The same registry, read-only.
const PolicyRegistry& builtin_policies();

}  // namespace stablerl
