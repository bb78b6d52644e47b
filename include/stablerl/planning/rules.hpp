#pragma once
// The classic scheduling rules, one family for every queueing model (single-server systems,
// workload queues and networks alike, through the QueueingModel interface). Each server picks a
// class it can serve from the current queue lengths q; none draws generative-model samples.
//   maxweight     max q_k mu[s][k] over nonempty classes
//   backpressure  max (q_k - sum_j R_kj q_j) mu[s][k], only if positive (else idle)
//   cmu           max c_k mu[s][k] over nonempty classes
//   priority:ORD  the first nonempty class in the 1-based class order ORD (preemptive, non-idling)
//   lbfs, fbfs    priority to the last (first) buffers along the routes: classes ranked by their
//                 breadth-first depth from the arrival classes, deeper first for LBFS
//   longest-queue max q_k over nonempty classes
//   work-conserving-random  a uniformly random nonempty class
// Ties among the best classes are broken by the rule's `ties` parameter, the same on every
// model: `index` (lowest class index), `random` (uniformly, one draw from the action stream) or
// `longest` (the longest queue, then the lowest index). A server with no eligible class idles.
// When servers cannot choose independently (the exclusive groups of an input-queued switch) the
// rule takes the allowed action with the largest sum over servers of the same per-server scores
// (for maxweight: the maximum-weight matching); `longest` then compares the summed queue lengths.
//
// `random` (a uniformly random action, which may serve an empty queue) applies to every model.

#include <string>
#include <vector>

#include "stablerl/models/queueing.hpp"
#include "stablerl/planning/policy.hpp"

namespace stablerl {

/// How a rule chooses among equally good classes.
enum class TieBreak { kIndex, kRandom, kLongest };
TieBreak parse_tie_break(std::string_view field, std::string_view text);
std::string to_string(TieBreak ties);

/// Breadth-first depth of each class from the classes with external arrivals (0 for those).
std::vector<std::size_t> route_depths(const QueueingModel& q);

/// One of the queueing rules above.
class QueueingRule final : public Policy {
 public:
  enum class Kind {
    kMaxWeight,
    kCostMaxWeight,  ///< c_k q_k mu[s][k]: MaxWeight weighted by holding cost
    kBackpressure,
    kCMu,
    kPriority,
    kLongestQueue,
    kRandomNonempty
  };
  /// `model` must offer queueing() and outlive the rule. rank[k]: priority rank of class k for
  /// kPriority (lower first). `name` and `params` are what name() and params() report.
  QueueingRule(const Model& model, Kind kind, TieBreak ties, std::vector<std::size_t> rank,
               std::string name, ParamMap params);
  std::string name() const override { return name_; }
  ParamMap params() const override { return params_; }
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;

 private:
  /// The rule's score of server s working on class k at queues q; -inf when not eligible.
  double score(State q, std::size_t s, std::size_t k) const;
  std::size_t decide_constrained(State q, Rng& action_rng) const;

  const QueueingModel* q_;
  std::size_t classes_, servers_, actions_;
  Kind kind_;
  TieBreak ties_;
  std::vector<std::size_t> rank_;
  std::string name_;
  ParamMap params_;
  std::vector<int> choice_;
  std::vector<double> mu_, cost_;  // service_rate(s, k) at [s * classes + k]; holding costs
  std::vector<std::vector<std::size_t>> serves_;  // per server, the classes it can serve
};

/// A uniformly random action; may serve an empty queue (so it can be unstable at loads < 1).
class UniformRandomPolicy final : public Policy {
 public:
  explicit UniformRandomPolicy(std::size_t num_actions) : actions_(num_actions) {}
  std::string name() const override { return "random"; }
  Decision decide(State s, Rng& plan_rng, Rng& action_rng) override;
  std::unique_ptr<Policy> clone() const override;

 private:
  std::size_t actions_;
};

}  // namespace stablerl
