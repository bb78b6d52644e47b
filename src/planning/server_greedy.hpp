#pragma once
// The greedy action in a quadratic h without enumerating outcomes, on queueing models whose
// steps are single events (QueueingModel::one_event_per_step). With U the upper triangle of h's
// quadratic part and g = a + (U + U^T) s its gradient at s, a move D changes h by
// g . D + D^T U D; one event happens per step, so E[h(s') | s, a] - h(s) is the arrivals' term
// (the same for every action) plus one term per server that depends on that server's choice
// alone: (mu_sk / B) sum_j P_kj (h(s - e_k + e_j) - h(s)), or 0 when it idles or k is empty.
// Where every class has one server the greedy action is therefore each server's own argmin:
// O(d^2) for g and O(routes) per server, against enumerating every joint action's outcomes.

#include <cstddef>
#include <optional>
#include <utility>
#include <vector>

#include "stablerl/core/model.hpp"

namespace stablerl {

class QueueingModel;
class WorkConservingModel;
struct QuadraticValue;

class ServerGreedy {
 public:
  /// The decomposition for `model`, or nullopt where it is not exact: the model is not a
  /// queueing model with one event per step, a class can be served by two servers (their
  /// tokens then interact through its job count), or some per-server choices are not actions.
  static std::optional<ServerGreedy> make(const Model& model);

  /// argmin_a E[h(s') | s, a], ties as the enumeration breaks them: the lowest action index
  /// (per server: idle, then its classes in order). Through `view` (work-conserving), a server
  /// with work chooses among its nonempty classes, the view's own choice first among ties.
  std::size_t act(const QuadraticValue& h, State s, const WorkConservingModel* view);

  /// h(s') - h(s) evaluations one decision costs, in units of one evaluation of h.
  double cost_per_decision() const;

 private:
  ServerGreedy() = default;
  // sum_j P_kj (h(s - e_k + e_j) - h(s)) + exit_k (h(s - e_k) - h(s)) from the gradient g.
  double service_change(const QuadraticValue& h, std::size_t k) const;

  const QueueingModel* q_ = nullptr;
  std::size_t d_ = 0;
  std::vector<std::vector<int>> servable_;                           // per server, in class order
  std::vector<std::vector<double>> rate_;                            // per server, beside servable_
  std::vector<std::vector<std::pair<std::size_t, double>>> routes_;  // per class: (j, P_kj > 0)
  std::vector<double> exit_;                                         // per class: 1 - sum_j P_kj
  std::vector<std::size_t> diag_;                                    // index of U_kk in h.quadratic
  std::vector<double> g_;
  std::vector<int> choice_;
};

}  // namespace stablerl
