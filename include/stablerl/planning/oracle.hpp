#pragma once
// What every Monte Carlo oracle provides: Q estimates for all actions at a root state, and what
// producing them cost. The vanilla sparse-sampling oracle (Section 3.1) and the epsilon-grid
// oracle (Section 3.2) implement it; the Boltzmann planner works with either.

#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stablerl/core/interrupted.hpp"
#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl {

class LeafValue;

/// Q estimates at the root and what they cost.
struct OracleEstimate {
  std::vector<double> q;                       ///< Q^0(s, a) for every action a
  std::uint64_t samples = 0;                   ///< generative-model samples drawn by this call
  std::uint64_t nodes = 0;                     ///< state nodes expanded (the root included)
  std::uint64_t distinct_states = 0;           ///< distinct states below the root (grid: grid
                                               ///< states at levels 1..H-1; vanilla: = nodes - 1)
  std::vector<std::uint64_t> nodes_per_level;  ///< level 0 (the root) .. H - 1
};

/// The typed parameters the oracles share (the only place their defaults and ranges live):
/// C >= 1 (default 4), H >= 1 (default 5), gamma in (0, 1) (default 0.9), draw_leaves, and the
/// grid's eps > 0 (default 1) and reuse_across_steps.
ParamDef width_param();
ParamDef depth_param();
ParamDef gamma_param();
ParamDef draw_leaves_param();
ParamDef eps_param();
ParamDef reuse_across_steps_param();

/// Throws stablerl::Error naming C, H or gamma unless C >= 1, H >= 1 and gamma in (0, 1).
void validate_oracle_shape(std::int64_t width, std::int64_t depth, double gamma);

/// A Monte Carlo estimator of Q*(s, .); owns its scratch, not thread-safe.
class Oracle {
 public:
  virtual ~Oracle() = default;
  /// "vanilla" or "grid".
  virtual std::string kind() const = 0;
  /// Estimates Q^0(s, .) drawing every sample from rng.
  virtual const OracleEstimate& estimate(State s, Rng& rng) = 0;
  /// Samples one call is expected to draw at most (for the cost guard); +inf if unknown.
  virtual double samples_per_call() const = 0;
  /// Every parameter in use, for summaries.
  virtual ParamMap params() const = 0;
  /// A fresh oracle with the same parameters and empty scratch.
  virtual std::unique_ptr<Oracle> clone() const = 0;
  virtual const Model& model() const = 0;

  /// Later estimates poll `stop` as they expand nodes and throw Interrupted once it is set, so
  /// that a long decision does not hold up Ctrl-C (nullptr: never).
  void set_stop_flag(const std::atomic<bool>* stop) { stop_ = stop; }
  /// A call that has drawn more than `limit` samples throws stablerl::Error naming the budget
  /// (the cost guard's estimate is an upper bound; this catches a model that breaks it).
  void set_sample_limit(double limit) { sample_limit_ = limit; }
  double sample_limit() const { return sample_limit_; }
  /// Oracles that grow tables during a call stop it with an Error naming memory once they
  /// would hold more than `bytes` (the vanilla oracle's scratch is fixed at construction).
  virtual void set_memory_limit(double) {}
  /// Parameter texts params() reports beside the oracle's own (the rollout settings a registry
  /// resolved while the leaf is zero, so a summary records every value given); clones keep them.
  void set_recorded_params(ParamMap texts) { recorded_ = std::move(texts); }

 protected:
  void poll_stop() const {
    if (stop_ && stop_->load(std::memory_order_relaxed)) throw Interrupted();
  }
  /// Throws when `drawn` exceeds the sample limit.
  void check_samples(std::uint64_t drawn) const;
  const ParamMap& recorded_params() const { return recorded_; }
  /// `own` (an oracle's parameters) with what every oracle adds: the recorded texts, then the
  /// leaf's parameters (or leaf = zero when there is none).
  ParamMap with_leaf_params(ParamMap own, const LeafValue* leaf) const;

 private:
  const std::atomic<bool>* stop_ = nullptr;
  double sample_limit_ = std::numeric_limits<double>::infinity();
  ParamMap recorded_;
};

}  // namespace stablerl
