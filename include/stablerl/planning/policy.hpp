#pragma once
// A policy maps the current state to an action, possibly by planning with the generative model.
// Each replication of a run owns its own clone, so policies may keep mutable scratch space.
// What is particular to one policy (the adaptive planner's delta schedule, say) travels in
// generic form: named per-step columns and an end-of-replication report, so the simulator and
// the reports never need to know which policy ran.

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

/// The action taken at one step and what choosing it cost.
/// How far a policy that trains before the run has got, for a progress line.
struct TrainingProgress {
  double fraction = 0;  ///< of the training's work done, in [0, 1]
  std::string stage;    ///< what it is doing, in words ("restart 1/2, round 3/12")
  double best = NAN;    ///< the best score so far (reward per step), NaN before the first
};
/// Called by a training policy after each unit of its work, on the thread that builds it.
using TrainingCallback = std::function<void(const TrainingProgress&)>;

struct Decision {
  /// At most this many per-step columns (Policy::step_columns).
  static constexpr std::size_t kMaxColumns = 8;
  std::size_t action = 0;
  std::uint64_t samples = 0;  ///< generative-model samples drawn to decide
  std::uint64_t states = 0;   ///< distinct states the planner evaluated below the root
  /// The values of the policy's step_columns() at this step, in order.
  std::array<double, kMaxColumns> columns{};
};

/// What a policy reports about one finished replication, beyond the figures every run has.
struct PolicyReport {
  /// The summary section the report goes to (e.g. "adaptive"); empty: nothing to report.
  std::string section;
  /// Named figures, e.g. {"final_delta", 0.0156}; summaries average them over replications.
  std::vector<std::pair<std::string, double>> figures;
  /// Named lists of steps, e.g. {"halved_at", {1, 7, 19}}.
  std::vector<std::pair<std::string, std::vector<std::uint64_t>>> events;
};

/// A (possibly randomised, possibly planning) policy.
class Policy {
 public:
  virtual ~Policy() = default;
  /// The policy's spec as the CLI names it, e.g. "priority:2,1".
  virtual std::string name() const = 0;
  /// Every parameter in use (defaults included), for summaries.
  virtual ParamMap params() const { return {}; }
  /// Chooses the action at state s. plan_rng feeds the planner's generative-model samples,
  /// action_rng the randomisation of the choice itself.
  virtual Decision decide(State s, Rng& plan_rng, Rng& action_rng) = 0;
  /// An independent copy with its own scratch space and fresh state (as before step 0).
  virtual std::unique_ptr<Policy> clone() const = 0;
  /// Generative-model samples one decision is expected to draw (for the cost guard).
  virtual double expected_samples_per_decision() const { return 0.0; }
  /// Names of the values each Decision carries in `columns` (at most Decision::kMaxColumns);
  /// they become extra columns of trajectory.csv.
  virtual std::vector<std::string> step_columns() const { return {}; }
  /// The report on the replication this instance decided, read after its last step.
  virtual PolicyReport report() const { return {}; }
  /// Planning policies poll `stop` inside a decision and throw Interrupted once it is set.
  virtual void set_stop_flag(const std::atomic<bool>*) {}
};

}  // namespace stablerl
