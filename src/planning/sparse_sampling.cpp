#include "stablerl/planning/sparse_sampling.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "stablerl/core/error.hpp"
#include "stablerl/core/theory.hpp"

namespace stablerl {

void SparseSamplingConfig::validate() const {
  validate_oracle_shape(width, depth, gamma);
}

SparseSamplingOracle::SparseSamplingOracle(const Model& model, SparseSamplingConfig config)
    : model_(model), config_(config) {
  config_.validate();
  dim_ = model.dim();
  actions_ = model.num_actions();
  width_ = static_cast<std::size_t>(config_.width);
  depth_ = static_cast<std::size_t>(config_.depth);
  if (config_.leaf) leaf_ = config_.leaf->clone();
  skip_leaves_ = model.deterministic_reward() && !config_.draw_leaves && !leaf_;
  next_.assign(depth_, std::vector<double>(width_ * dim_));
  rewards_.assign(depth_, std::vector<double>(width_));
  q_.assign(depth_, std::vector<double>(actions_));
  result_.q.assign(actions_, 0.0);
}

const OracleEstimate& SparseSamplingOracle::estimate(State s, Rng& rng) {
  if (s.size() != dim_)
    throw Error("state", std::to_string(s.size()) + " coordinates",
                std::to_string(dim_) + " coordinates");
  rng_ = &rng;
  result_.samples = 0;
  result_.nodes = 0;
  expand(0, s, result_.q.data());
  rng_ = nullptr;
  // The tree's shape is fixed: (|A| C)^h nodes at level h.
  result_.nodes_per_level.assign(depth_, 1);
  for (std::size_t h = 1; h < depth_; ++h) {
    result_.nodes_per_level[h] = result_.nodes_per_level[h - 1] * actions_ * width_;
  }
  result_.distinct_states = result_.nodes - 1;
  return result_;
}

double SparseSamplingOracle::node_value(std::size_t level, State s) {
  double* q = q_[level].data();
  expand(level, s, q);
  return *std::max_element(q, q + actions_);
}

void SparseSamplingOracle::expand(std::size_t level, State s, double* q) {
  ++result_.nodes;
  poll_stop();
  const bool last = level + 1 == depth_;
  const bool crn = config_.crn;
  // With common random numbers every action's samples (and its i-th child's leaf value) come
  // from streams keyed by one draw per node, so the actions see the same uniforms.
  const std::uint64_t key = crn ? rng_->next_u64() : 0;
  if (last && skip_leaves_) {
    // V^H = 0: the C children would only contribute their reward (H = 1; deeper trees stop
    // one level above, below).
    for (std::size_t a = 0; a < actions_; ++a) q[a] = model_.reward(s, a);
    return;
  }
  // Children sit on the last level, where V^{H-1}(x) = max_a R(x, a): no recursion needed.
  const bool above_last = !last && skip_leaves_ && level + 2 == depth_;
  const double inv_c = 1.0 / static_cast<double>(width_);
  const double gamma = config_.gamma;
  const std::span<double> next(next_[level]);
  const std::span<double> rewards(rewards_[level]);
  std::optional<Rng> node_stream;
  if (crn) node_stream.emplace(key, 0, 0, Task::kPlanning);
  for (std::size_t a = 0; a < actions_; ++a) {
    if (crn) {
      Rng stream = *node_stream;  // the same stream for every action
      model_.sample(s, a, width_, stream, next, rewards);
    } else {
      model_.sample(s, a, width_, *rng_, next, rewards);
    }
    result_.samples += width_;
    double reward_sum = 0;
    for (std::size_t i = 0; i < width_; ++i) reward_sum += rewards[i];
    double value_sum = 0;
    if (last && leaf_) {
      for (std::size_t i = 0; i < width_; ++i) {
        const State child(next.data() + i * dim_, dim_);
        if (crn) {
          Rng stream(key, i + 1, 0, Task::kPlanning);
          value_sum += leaf_->value(child, stream);
        } else {
          value_sum += leaf_->value(child, *rng_);
        }
      }
      result_.samples += static_cast<std::uint64_t>(leaf_->samples_per_value()) * width_;
    } else if (above_last) {
      // One batched call for the C children (the values of rewards are used up above).
      model_.max_rewards(next, width_, rewards);
      for (std::size_t i = 0; i < width_; ++i) value_sum += rewards[i];
      result_.nodes += width_;
    } else if (!last) {
      for (std::size_t i = 0; i < width_; ++i) {
        value_sum += node_value(level + 1, State(next.data() + i * dim_, dim_));
      }
    }
    q[a] = reward_sum * inv_c + gamma * value_sum * inv_c;
  }
}

ParamMap SparseSamplingOracle::params() const {
  ParamMap m{{"oracle", "vanilla"},
             {"C", std::to_string(config_.width)},
             {"H", std::to_string(config_.depth)},
             {"gamma", format_double(config_.gamma)},
             {"draw_leaves", config_.draw_leaves ? "true" : "false"},
             {"skips_leaves", skip_leaves_ ? "true" : "false"},
             {"crn", config_.crn ? "true" : "false"}};
  return with_leaf_params(std::move(m), leaf_.get());
}

std::unique_ptr<Oracle> SparseSamplingOracle::clone() const {
  auto copy = std::make_unique<SparseSamplingOracle>(model_, config_);
  copy->set_recorded_params(recorded_params());
  return copy;
}

double SparseSamplingOracle::log10_samples_per_call() const {
  std::int64_t levels = config_.depth - (skip_leaves_ ? 1 : 0);
  const double a = static_cast<double>(actions_), c = static_cast<double>(width_);
  const double tree = theory::vanilla_log10_samples(a, c, levels);
  if (!leaf_ || leaf_->samples_per_value() <= 0) return tree;
  // Plus (|A| C)^H leaf values of samples_per_value each.
  const double leaves = static_cast<double>(config_.depth) * std::log10(a * c) +
                        std::log10(leaf_->samples_per_value());
  const double hi = std::max(tree, leaves);
  return hi + std::log10(std::pow(10.0, tree - hi) + std::pow(10.0, leaves - hi));
}

double SparseSamplingOracle::samples_per_call() const {
  return sample_count(model_, config_.width, config_.depth, config_.draw_leaves, leaf_ != nullptr,
                      leaf_ ? leaf_->samples_per_value() : 0.0);
}

double SparseSamplingOracle::sample_count(const Model& model, std::int64_t width,
                                          std::int64_t depth, bool draw_leaves, bool leaf,
                                          double leaf_samples) {
  const bool skip = model.deterministic_reward() && !draw_leaves && !leaf;
  const double a = static_cast<double>(model.num_actions()), c = static_cast<double>(width);
  const double tree = theory::vanilla_samples(a, c, depth - (skip ? 1 : 0));
  if (!leaf || leaf_samples <= 0) return tree;
  return tree + std::pow(a * c, static_cast<double>(depth)) * leaf_samples;
}

}  // namespace stablerl
