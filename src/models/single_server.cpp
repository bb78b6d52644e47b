#include "stablerl/models/single_server.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "stablerl/core/error.hpp"

namespace stablerl {

namespace {

bool is_count(double x) {
  return std::isfinite(x) && x >= 0 && x == std::floor(x);
}

}  // namespace

ParamSchema SingleServer::schema(const SingleServerParams& d) {
  return {ParamDef("lambda", ParamType::kDoubleList)
              .def(d.lambda)
              .range(0, 1, true, false)
              .min_size(1)
              .doc("Bernoulli arrival probability per slot of each queue, in (0, 1]"),
          ParamDef("mu", ParamType::kDoubleList)
              .def(d.mu)
              .range(0, 1, true, false)
              .min_size(1)
              .doc("completion probability of a served job of each queue, in (0, 1]"),
          cost_param(),
          reward_param(to_string(d.reward)),
          slot_order_param(),
          init_param(true, "(queue lengths; default all 0)"),
          buffer_param(),
          ParamDef("load", ParamType::kDouble)
              .derived()
              .range(0, INFINITY, true, true)
              .doc("scale lambda so that sum_k lambda_k / mu_k is this (default: lambda as "
                   "given)")};
}

SingleServer::SingleServer(SingleServerParams p, std::string registry_name)
    : p_(std::move(p)), name_(std::move(registry_name)), k_(p_.lambda.size()) {
  static const ParamSchema ranges = schema({});
  if (k_ == 0) throw Error("lambda", "", "at least one arrival rate (one per queue)");
  if (p_.mu.size() != k_) {
    throw Error("mu", format_double_list(p_.mu),
                fmt::format("{} service rates, one per queue (lambda has {})", k_, k_));
  }
  ranges["lambda"].check(p_.lambda);
  ranges["mu"].check(p_.mu);
  cost_ = validated_costs(p_.cost, k_);
  for (std::size_t k = 0; k < k_; ++k) {
    lambda_bits_.push_back(bernoulli_threshold(p_.lambda[k]));
    mu_bits_.push_back(bernoulli_threshold(p_.mu[k]));
  }
  ranges["buffer"].check(p_.buffer);
  if (!p_.init.empty()) {
    if (p_.init.size() != k_) {
      throw Error("init", format_double_list(p_.init), fmt::format("{} queue lengths", k_));
    }
    for (double x : p_.init) {
      if (!is_count(x) || (p_.buffer > 0 && x > static_cast<double>(p_.buffer))) {
        throw Error("init", format_double_list(p_.init),
                    p_.buffer > 0 ? fmt::format("integers in [0, {}]", p_.buffer)
                                  : std::string("nonnegative integers"));
      }
    }
  }
}

ParamMap SingleServer::params() const {
  ParamMap m;
  m["lambda"] = format_double_list(p_.lambda);
  m["mu"] = format_double_list(p_.mu);
  m["cost"] = format_double_list(cost_);
  m["reward"] = to_string(p_.reward);
  m["slot_order"] = to_string(p_.slot_order);
  m["init"] = format_double_list(initial_state());
  m["buffer"] = std::to_string(p_.buffer);
  return m;
}

std::string SingleServer::action_name(std::size_t a) const {
  return fmt::format("serve{}", a + 1);
}

RewardBounds SingleServer::reward_bounds() const {
  if (p_.reward == RewardKind::kBounded) return {0.0, 1.0};
  return {-INFINITY, 0.0};
}

double SingleServer::reward(State s, std::size_t) const {
  return queue_reward(p_.reward, cost_, s);
}

void SingleServer::sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                          std::span<double> rewards) const {
  const double r = reward(s, a);
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
  const std::uint64_t mu_a = mu_bits_[a];
  const std::uint64_t* lambda = lambda_bits_.data();
  // Branch-free updates: the Bernoulli outcomes are unpredictable, and mispredicted branches
  // would cost more than the random numbers themselves.
  for (std::size_t i = 0; i < n; ++i) {
    double* out = next.data() + i * k_;
    std::copy(s.begin(), s.end(), out);
    const double completes = static_cast<double>(rng.bernoulli_below(mu_a));
    if (service_first) out[a] -= completes * static_cast<double>(out[a] > 0);
    for (std::size_t k = 0; k < k_; ++k) {
      out[k] +=
          static_cast<double>(rng.bernoulli_below(lambda[k])) * static_cast<double>(out[k] < cap);
    }
    if (!service_first) out[a] -= completes * static_cast<double>(out[a] > 0);
    rewards[i] = r;
  }
}

bool SingleServer::transitions(State s, std::size_t a, Transitions& out) const {
  if (!has_transitions()) return false;
  out.clear();
  out.reward = reward(s, a);
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
  std::vector<double> q(k_);
  out.lost.assign(k_, 0.0);
  for (int completes = 0; completes <= 1; ++completes) {
    const double p_service = completes ? p_.mu[a] : 1.0 - p_.mu[a];
    if (p_service == 0.0) continue;
    for (std::uint64_t mask = 0; mask < (std::uint64_t{1} << k_); ++mask) {
      double prob = p_service;
      for (std::size_t k = 0; k < k_; ++k) {
        prob *= (mask >> k) & 1 ? p_.lambda[k] : 1.0 - p_.lambda[k];
      }
      if (prob == 0.0) continue;
      std::copy(s.begin(), s.end(), q.begin());
      if (service_first && completes && q[a] > 0) q[a] -= 1;
      for (std::size_t k = 0; k < k_; ++k) {
        if (!((mask >> k) & 1)) continue;
        if (q[k] < cap) {
          q[k] += 1;
        } else {
          out.lost[k] += prob;
        }
      }
      if (!service_first && completes && q[a] > 0) q[a] -= 1;
      out.prob.push_back(prob);
      out.states.insert(out.states.end(), q.begin(), q.end());
    }
  }
  return true;
}

std::unique_ptr<Model> SingleServer::truncated(std::int64_t cap) const {
  if (cap < 1) throw Error("cap", std::to_string(cap), "an integer >= 1");
  SingleServerParams p = p_;
  p.buffer = cap;
  if (!p.init.empty()) {
    for (double& x : p.init) x = std::min(x, static_cast<double>(cap));
  }
  return std::make_unique<SingleServer>(std::move(p), name_);
}

std::size_t SingleServer::action_for(std::span<const int> per_server) const {
  return one_server_action(per_server, k_);
}

std::optional<StepBounds> SingleServer::step_bounds() const {
  return StepBounds{std::vector<double>(k_, 1.0), std::vector<double>(k_, 1.0),
                    static_cast<double>(k_), 1.0};
}

std::vector<double> SingleServer::initial_state() const {
  return p_.init.empty() ? std::vector<double>(k_, 0.0) : p_.init;
}

bool SingleServer::valid_state(State s) const {
  if (s.size() != k_) return false;
  for (double x : s) {
    if (!is_count(x) || (p_.buffer > 0 && x > static_cast<double>(p_.buffer))) return false;
  }
  return true;
}

double SingleServer::load() const {
  double rho = 0;
  for (std::size_t k = 0; k < k_; ++k) rho += p_.lambda[k] / p_.mu[k];
  return rho;
}

}  // namespace stablerl
