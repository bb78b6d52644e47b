#pragma once
// The queueing structure a model offers (DESIGN.md section 4b: capabilities are interfaces, not
// dynamic_casts). Classes are buffers, servers pick classes to work on; the classic rules (c-mu,
// MaxWeight, static priorities, LBFS, ...) and truncated value iteration need nothing else, so
// any model that implements this gets them. single_server, two_queue, workload and every
// network implement it.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

/// Classes, servers, rates, costs and routing of a queueing model; coordinate k of the state is
/// the content of class k.
class QueueingModel {
 public:
  virtual ~QueueingModel() = default;

  virtual std::size_t num_classes() const = 0;
  virtual std::size_t num_servers() const = 0;
  /// Rate (probability per step, or per unit of work) at which server s completes class-k
  /// work while serving it; 0 when s cannot serve k.
  virtual double service_rate(std::size_t s, std::size_t k) const = 0;
  /// External arrival rate of class k (per step).
  virtual double arrival_rate(std::size_t k) const = 0;
  /// Holding cost c_k of class k.
  virtual double holding_cost(std::size_t k) const = 0;
  /// Probability that a class-k job joins class j after its service (the rest leaves).
  virtual double routing(std::size_t k, std::size_t j) const = 0;

  /// The class server s works on under action a, or -1 when it idles.
  virtual int served_class(std::size_t a, std::size_t s) const = 0;
  /// The action with these per-server choices (-1 = idle). Models without an idle action map
  /// idling to an action that serves an empty class, which has the same effect. Throws
  /// stablerl::Error when the choices are not an action.
  virtual std::size_t action_for(std::span<const int> per_server) const = 0;
  /// False when some combinations of per-server choices are not actions (the exclusive groups
  /// of an input-queued switch): rules must then choose among whole actions.
  virtual bool independent_servers() const { return true; }

  /// The same system with every buffer capped at `cap` (arrivals to a full buffer are lost),
  /// for truncated value iteration; nullptr where the state is not a vector of job counts.
  virtual std::unique_ptr<Model> truncated(std::int64_t cap) const;
  /// Steps per unit of the time in which service_rate and arrival_rate are given: 1 where they
  /// are probabilities per step, the uniformization rate B for a uniformized network.
  virtual double time_scale() const { return 1.0; }
  /// Whether each step is exactly one event of a continuous-time system uniformized at rate
  /// time_scale(), with no buffer caps: an arrival to class k with probability
  /// arrival_rate(k) / time_scale(), or a service token of (s, k) with probability
  /// service_rate(s, k) / time_scale() that moves one class-k job to class j with probability
  /// routing(k, j) (else out) when s serves k and k holds more jobs than the servers before s
  /// that also serve k, or nothing. Policies may then value actions from the rates in closed
  /// form, without the model's transitions.
  virtual bool one_event_per_step() const { return false; }
};

/// The queueing structure of `model`; throws stablerl::Error naming `who` (the policy or
/// solver that needs it) when the model has none.
const QueueingModel& require_queueing(const Model& model, const std::string& who);

/// action_for of a one-server model whose action k serves class k: idling maps to action 0
/// (the rules idle only when nothing they may serve holds work, so that serves an empty queue).
std::size_t one_server_action(std::span<const int> per_server, std::size_t classes);

/// `model` truncated at `cap` (cap >= 1); throws stablerl::Error when the model has no
/// truncation.
std::unique_ptr<Model> truncate(const Model& model, std::int64_t cap);

}  // namespace stablerl
