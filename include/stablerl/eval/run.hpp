#pragma once
// A run as one library call (DESIGN.md section 4b): a RunSpec (model, policy, simulation,
// budget) goes in, a RunResult (typed aggregates, diagnostics, theory figures, per-step records)
// comes out. The cost guard and every default live here, so the CLI, experiment files, sweeps and
// the Python module are thin callers that cannot disagree.
//
//   stablerl::RunSpec spec;
//   spec.model = "two_queue(lambda=[0.7,0.155])";
//   spec.policy = "greedy-grid-sparse-sampling(C=20,H=10)";
//   spec.simulation.steps = 20000;
//   stablerl::RunResult r = stablerl::run(spec);
//   std::cout << r.stability->verdict << " " << r.aggregate.time_avg_l1.mean << "\n";

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/core/theory.hpp"
#include "stablerl/eval/aggregate.hpp"
#include "stablerl/eval/simulate.hpp"
#include "stablerl/eval/stability.hpp"
#include "stablerl/planning/policy.hpp"
#include "stablerl/planning/policy_registry.hpp"

namespace stablerl {

/// Everything a run needs, as data.
struct RunSpec {
  /// A model spec, "two_queue" or "two_queue(lambda=[0.7,0.155])".
  std::string model = "two_queue";
  /// More model parameters; a key also set in `model` is an error.
  ParamMap model_params;
  /// A policy spec, "cmu", "priority:2,1" or "sparse-sampling(C=8,H=6)".
  std::string policy = "sparse-sampling";
  /// More policy parameters; a key also set in `policy` is an error.
  ParamMap policy_params;
  SimulationConfig simulation;
  /// Samples per decision a planner may be expected to draw (the cost guard), >= 1.
  double budget = 1e8;
  /// delta of the theory figures (Lemma 1); default tau^2 (Theorem 1) for a policy with a
  /// temperature in (0, 1), none otherwise.
  std::optional<double> delta;
  /// Bytes the run may hold (stored rows, planner tables, value-iteration boxes); default half
  /// the physical memory. Checked from the parameters before anything is allocated.
  std::optional<double> memory;
  /// The command that asked for the run, recorded verbatim in summary.json.
  std::string command;
};

/// The run-level parameters, typed: steps, reps, seed, threads, every, levels, budget, delta,
/// memory.
const ParamSchema& run_schema();
/// Resolves run-level parameters against run_schema() into `spec`; errors name fields by namer.
void apply_run_params(RunSpec& spec, const ParamMap& params, const FieldNamer& namer = {});

/// Every run-level setting of `spec` as run_schema() formats it (the inverse of
/// apply_run_params); the derived ones (delta, memory) only where set.
ParamMap run_param_texts(const RunSpec& spec);
/// Whether a run setting can change a run's results (all but threads and memory): the sweep's
/// cell key holds exactly these.
bool run_setting_changes_results(std::string_view name);

/// The paper's figures next to the practical ones.
struct TheoryFigures {
  double gamma = 0;  ///< the policy's discount; NaN for a policy without one
  std::int64_t actions = 0;
  double r_max = 0;                          ///< NaN for an unbounded reward
  double v_max = 0;                          ///< NaN when gamma or R_max is undefined
  std::string policy;                        ///< the policy's name
  std::optional<std::int64_t> width, depth;  ///< C and H, for planners that have them
  double samples_per_decision = 0;           ///< the cost guard's estimate
  std::optional<theory::Lemma1> lemma1;      ///< at RunSpec::delta (or tau^2)
  double memory_bytes = 0;                   ///< the memory guard's estimate
  double memory_limit = 0;                   ///< and the limit it was checked against
};

/// What a run produced. Move-only: it owns the model and policy it ran.
struct RunResult {
  RunSpec spec;
  std::unique_ptr<Model> model;
  std::unique_ptr<Policy> policy;
  TheoryFigures theory;
  SimulationResult simulation;
  Aggregate aggregate;
  /// Diagnostics (tails, return times, drift, growth, verdict); nullopt with fewer than 4 steps.
  std::optional<StabilityReport> stability;
  /// Seconds spent building the policy (a training policy's training), beside the simulation's
  /// wall_seconds.
  double build_seconds = 0;
};

/// Long runs poll `stop` every step and count finished steps in `progress`.
struct RunControl {
  const std::atomic<bool>* stop = nullptr;
  std::atomic<std::uint64_t>* progress = nullptr;
};

/// Validates the spec, builds the model, resolves the policy and applies the cost guard
/// (before anything large is allocated), then builds the policy; simulates nothing. Throws
/// stablerl::Error naming the field (by namer) for any bad input.
/// `stop`, when given, is lent to the policy (PolicyContext::stop): one that trains before the
/// run throws stablerl::Interrupted once it is set.
/// `training`, when given, receives the progress of a policy that trains before the run.
RunResult prepare_run(const RunSpec& spec, const FieldNamer& namer = {},
                      const std::atomic<bool>* stop = nullptr,
                      const TrainingCallback& training = {});
/// The checks of prepare_run without building the policy (value iteration, say, would solve
/// its box): what an experiment runs on every spec before the first run starts.
void validate_run(const RunSpec& spec, const FieldNamer& namer = {});
/// What validate_run learns about a run without simulating it.
struct RunEstimate {
  double samples_per_decision = 0;  ///< the cost guard's estimate
  double memory_bytes = 0;          ///< the memory guard's estimate
  double decisions = 0;             ///< steps x reps
  /// Every value that determines the results, canonical (model and policy with all their
  /// resolved parameters, every run setting for which run_setting_changes_results holds, the
  /// initial state and the version), so that equal texts mean equal results: sweeps key cells
  /// by its hash.
  std::string fingerprint;
};
/// validate_run, returning the estimates and the fingerprint.
RunEstimate estimate_run(const RunSpec& spec, const FieldNamer& namer = {});

/// Simulates a prepared run and fills simulation, aggregate and stability.
void simulate_run(RunResult& run, const RunControl& control = {});
/// prepare_run then simulate_run.
RunResult run(const RunSpec& spec, const RunControl& control = {}, const FieldNamer& namer = {});

}  // namespace stablerl
