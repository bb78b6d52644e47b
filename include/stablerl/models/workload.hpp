#pragma once
// A continuous-state single-server system: K >= 2 queues of real-valued work. Each slot the
// server removes up to one unit of work from the chosen queue, then every queue k receives
// i.i.d. work W_k ~ Uniform[0, 2 m_k] (mean m_k, bounded by 2 m_k):
//   s' = max(s - e_a, 0) + W.
// The system is stabilisable iff sum_k m_k < 1 (the server's rate). Coordinates move by at most
// nu' = max(1, 2 max_k m_k) per slot, which bounds the grid oracle's reachable set. The state is
// continuous, so the epsilon-grid oracle's snapping is a genuine approximation here.

#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/models/queue_params.hpp"
#include "stablerl/models/queueing.hpp"

namespace stablerl {

struct WorkloadParams {
  std::vector<double> mean{0.3, 0.3};  ///< mean work per slot m_k > 0 of each queue, m_k <= 1
  std::vector<double> cost{};          ///< holding costs c_k > 0 (default 1 each)
  RewardKind reward = RewardKind::kBounded;
  std::vector<double> init{};  ///< initial work (default zeros), each >= 0
};

/// Real-valued work queues served at rate 1; actions "serve1".."serveK".
class Workload final : public Model, public QueueingModel {
 public:
  explicit Workload(WorkloadParams p);
  /// The typed parameters; defaults from WorkloadParams{}.
  static ParamSchema schema();

  std::string name() const override { return "workload"; }
  ParamMap params() const override;
  std::size_t dim() const override { return k_; }
  std::size_t num_actions() const override { return k_; }
  std::string action_name(std::size_t a) const override;
  RewardBounds reward_bounds() const override;
  void sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
              std::span<double> rewards) const override;
  bool deterministic_reward() const override { return true; }
  double reward(State s, std::size_t a) const override;
  double max_reward(State s) const override { return reward(s, 0); }
  bool reward_ignores_action() const override { return true; }
  const QueueingModel* queueing() const override { return this; }
  std::optional<double> increment_bound() const override;
  /// Queue k gains at most 2 m_k and loses at most 1 (the one served) per slot.
  std::optional<StepBounds> step_bounds() const override;
  std::vector<double> initial_state() const override;
  bool valid_state(State s) const override;

  // QueueingModel: the state is work, served at rate 1 (one unit per slot) under action a.
  std::size_t num_classes() const override { return k_; }
  std::size_t num_servers() const override { return 1; }
  double service_rate(std::size_t, std::size_t) const override { return 1.0; }
  double arrival_rate(std::size_t k) const override { return p_.mean[k]; }
  double holding_cost(std::size_t k) const override { return cost_[k]; }
  double routing(std::size_t, std::size_t) const override { return 0.0; }
  int served_class(std::size_t a, std::size_t) const override { return static_cast<int>(a); }
  std::size_t action_for(std::span<const int> per_server) const override;

  /// sum_k m_k: the server's utilisation.
  double load() const;

 private:
  WorkloadParams p_;
  std::size_t k_;
  std::vector<double> cost_;
};

}  // namespace stablerl
