#include "stablerl/models/workload.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

ParamSchema Workload::schema() {
  const WorkloadParams d;
  return {ParamDef("mean", ParamType::kDoubleList)
              .def(d.mean)
              .range(0, 1, true, false)
              .min_size(2)
              .doc("mean work per slot m_k of each queue, in (0, 1]; work arrives as "
                   "Uniform[0, 2 m_k]"),
          cost_param(), reward_param(to_string(d.reward)),
          init_param(false, "(work in each queue; default all 0)")};
}

Workload::Workload(WorkloadParams p) : p_(std::move(p)), k_(p_.mean.size()) {
  static const ParamSchema ranges = schema();
  if (k_ < 2) {
    throw Error("mean", format_double_list(p_.mean), "at least 2 mean work rates, one per queue");
  }
  ranges["mean"].check(p_.mean);
  cost_ = validated_costs(p_.cost, k_);
  if (!p_.init.empty() && !valid_state(p_.init)) {
    throw Error("init", format_double_list(p_.init),
                fmt::format("{} nonnegative finite amounts of work", k_));
  }
}

ParamMap Workload::params() const {
  return {{"mean", format_double_list(p_.mean)},
          {"cost", format_double_list(cost_)},
          {"reward", to_string(p_.reward)},
          {"init", format_double_list(initial_state())}};
}

std::string Workload::action_name(std::size_t a) const {
  return fmt::format("serve{}", a + 1);
}

RewardBounds Workload::reward_bounds() const {
  if (p_.reward == RewardKind::kBounded) return {0.0, 1.0};
  return {-INFINITY, 0.0};
}

double Workload::reward(State s, std::size_t) const {
  return queue_reward(p_.reward, cost_, s);
}

void Workload::sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                      std::span<double> rewards) const {
  const double r = reward(s, a);
  for (std::size_t i = 0; i < n; ++i) {
    double* out = next.data() + i * k_;
    std::copy(s.begin(), s.end(), out);
    out[a] = std::max(out[a] - 1.0, 0.0);
    for (std::size_t k = 0; k < k_; ++k) out[k] += 2.0 * p_.mean[k] * rng.uniform();
    rewards[i] = r;
  }
}

std::size_t Workload::action_for(std::span<const int> per_server) const {
  return one_server_action(per_server, k_);
}

std::optional<StepBounds> Workload::step_bounds() const {
  StepBounds b;
  for (double m : p_.mean) {
    b.up.push_back(2 * m);
    b.down.push_back(1.0);
    b.total_up += 2 * m;
  }
  b.total_down = 1.0;
  return b;
}

std::optional<double> Workload::increment_bound() const {
  return std::max(1.0, 2.0 * *std::max_element(p_.mean.begin(), p_.mean.end()));
}

std::vector<double> Workload::initial_state() const {
  return p_.init.empty() ? std::vector<double>(k_, 0.0) : p_.init;
}

bool Workload::valid_state(State s) const {
  if (s.size() != k_) return false;
  return std::all_of(s.begin(), s.end(), [](double x) { return std::isfinite(x) && x >= 0; });
}

double Workload::load() const {
  double rho = 0;
  for (double m : p_.mean) rho += m;
  return rho;
}

}  // namespace stablerl
