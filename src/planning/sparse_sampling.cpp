#include "stablerl/planning/sparse_sampling.hpp"

#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "arena_slot.hpp"
#include "outcome_counts.hpp"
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
  skip_leaves_ = model.deterministic_reward() && !config_.draw_leaves && !config_.leaf;
  if (config_.counts) detail::OutcomeCounts::require(model);
  if (config_.one_uniform) {
    if (config_.counts) {
      throw Error("one_uniform", "true",
                  "false with counts=true (outcome counts already draw per outcome)");
    }
    model.require_explicit_transitions("one_uniform");
  }
  main_ = make_walker();
  result_.q.assign(actions_, 0.0);
}

std::unique_ptr<SparseSamplingOracle::Walker> SparseSamplingOracle::make_walker() const {
  auto w = std::make_unique<Walker>();
  w->next.assign(depth_, std::vector<double>(width_ * dim_));
  w->rewards.assign(depth_, std::vector<double>(width_));
  w->q.assign(depth_, std::vector<double>(actions_));
  if (config_.leaf) w->leaf = config_.leaf->clone();
  if (config_.counts) {
    w->counts = std::make_unique<detail::OutcomeCounts>(model_, width_);
    w->outcomes.resize(depth_);
    w->hits.resize(depth_);
  }
  return w;
}

SparseSamplingOracle::~SparseSamplingOracle() = default;

const OracleEstimate& SparseSamplingOracle::estimate(State s, Rng& rng) {
  if (s.size() != dim_)
    throw Error("state", std::to_string(s.size()) + " coordinates",
                std::to_string(dim_) + " coordinates");
  Walker& w = *main_;
  w.samples = 0;
  w.nodes = 0;
  // Below the root there is a subtree to walk unless the root's children are leaves (V = 0) or
  // sit one level above them (their values are one batched max_rewards call).
  const bool subtrees = depth_ >= 2 ? !(skip_leaves_ && depth_ == 2) : w.leaf != nullptr;
  if (config_.parallel && subtrees) {
    parallel_root(s, rng);
  } else {
    w.rng = &rng;
    expand(w, 0, s, result_.q.data());
    w.rng = nullptr;
  }
  result_.samples = w.samples;
  result_.nodes = w.nodes;
  // The tree's shape is fixed: (|A| C)^h nodes at level h.
  result_.nodes_per_level.assign(depth_, 1);
  for (std::size_t h = 1; h < depth_; ++h) {
    result_.nodes_per_level[h] = result_.nodes_per_level[h - 1] * actions_ * width_;
  }
  result_.distinct_states = result_.nodes - 1;
  return result_;
}

void SparseSamplingOracle::parallel_root(State s, Rng& rng) {
  Walker& root = *main_;
  ++root.nodes;
  poll_stop();
  const bool crn = config_.crn;
  const std::uint64_t key = rng.next_u64();
  const std::size_t tasks = actions_ * width_;
  root_next_.resize(tasks * dim_);
  root_rewards_.resize(tasks);
  child_values_.resize(tasks);
  // The root's C samples of each action: on one stream for every action with common random
  // numbers, else one per action.
  for (std::size_t a = 0; a < actions_; ++a) {
    Rng stream(key, crn ? 0 : a + 1, 0, Task::kPlanning);
    double* next = root_next_.data() + a * width_ * dim_;
    double* rewards = root_rewards_.data() + a * width_;
    if (config_.counts) {
      // The children in outcome order, each as often as it was drawn.
      const Transitions& t = root.outcomes[0];
      root.counts->draw(s, a, stream, root.outcomes[0], root.hits[0]);
      for (std::size_t j = 0, i = 0; j < t.size(); ++j) {
        for (std::uint32_t k = 0; k < root.hits[0][j]; ++k, ++i) {
          std::copy_n(t.states.data() + j * dim_, dim_, next + i * dim_);
          rewards[i] = t.reward;
        }
      }
    } else {
      const std::span<double> out(next, width_ * dim_), out_rewards(rewards, width_);
      if (config_.one_uniform) {
        model_.sample_one_uniform(s, a, width_, stream, out, out_rewards, root.scratch);
        // The default draws list the outcomes per call: past the counts' limit that is no
        // longer one uniform's work.
        detail::OutcomeCounts::check_count(model_, root.scratch.size(), "one_uniform");
      } else {
        model_.sample(s, a, width_, stream, out, out_rewards);
      }
    }
    root.samples += width_;
  }
  while (workers_.size() < detail::arena_slots()) workers_.push_back(make_walker());
  for (auto& w : workers_) w->samples = w->nodes = 0;
  const bool leaf_children = depth_ == 1;  // the root's children are leaves with V-hat
  // Task t = a C + i walks the subtree below child i of action a on the stream keyed by
  // (key, i) under common random numbers (the i-th child of every action sees the same
  // uniforms, as in the sequential walk) and by (key, t) without. Isolated, so that a thread
  // waiting here runs only this call's tasks.
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, tasks, 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        Walker& w = *workers_[detail::arena_slot(workers_.size())];
                        for (std::size_t t = range.begin(); t < range.end(); ++t) {
                          Rng stream(key, (crn ? t % width_ : t) + 1, 1, Task::kPlanning);
                          const State child(root_next_.data() + t * dim_, dim_);
                          if (leaf_children) {
                            child_values_[t] = w.leaf->value(child, stream);
                            w.samples += static_cast<std::uint64_t>(w.leaf->samples_per_value());
                          } else {
                            w.rng = &stream;
                            child_values_[t] = node_value(w, 1, child);
                            w.rng = nullptr;
                          }
                        }
                      });
  });
  for (const auto& w : workers_) {
    root.samples += w->samples;
    root.nodes += w->nodes;
  }
  const double inv_c = 1.0 / static_cast<double>(width_);
  for (std::size_t a = 0; a < actions_; ++a) {
    double reward_sum = 0, value_sum = 0;
    for (std::size_t i = 0; i < width_; ++i) {
      reward_sum += root_rewards_[a * width_ + i];
      value_sum += child_values_[a * width_ + i];
    }
    result_.q[a] = reward_sum * inv_c + config_.gamma * value_sum * inv_c;
  }
}

double SparseSamplingOracle::node_value(Walker& w, std::size_t level, State s) {
  double* q = w.q[level].data();
  expand(w, level, s, q);
  return *std::max_element(q, q + actions_);
}

void SparseSamplingOracle::expand(Walker& w, std::size_t level, State s, double* q) {
  ++w.nodes;
  poll_stop();
  const bool last = level + 1 == depth_;
  const bool crn = config_.crn;
  // With common random numbers every action's samples (and its i-th child's leaf value) come
  // from streams keyed by one draw per node, so the actions see the same uniforms.
  const std::uint64_t key = crn ? w.rng->next_u64() : 0;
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
  // Pointers, not spans: GCC keeps a span local as two 8-byte stores and copies it into a call's
  // arguments as one 16-byte load, which stalls on store forwarding (22% of expand, measured).
  double* const next = w.next[level].data();
  double* const rewards = w.rewards[level].data();
  const std::size_t out_size = width_ * dim_;
  const SampleWork work{next, rewards, &w.scratch, &w.memo};
  std::optional<Rng> node_stream;
  if (crn) node_stream.emplace(key, 0, 0, Task::kPlanning);
  for (std::size_t a = 0; a < actions_; ++a) {
    if (config_.counts) {
      double reward_sum = 0, value_sum = 0;
      if (crn) {
        Rng stream = *node_stream;  // the same stream for every action
        value_sum = counted_children(w, level, s, a, stream, key, reward_sum);
      } else {
        value_sum = counted_children(w, level, s, a, *w.rng, key, reward_sum);
      }
      q[a] = reward_sum * inv_c + gamma * value_sum * inv_c;
      continue;
    }
    // The model's own draws, or one uniform per sample; called here, not through a helper,
    // whose spans passed on the stack cost a store-forwarding stall per call (10% of a call at
    // (C, H) = (8, 6) on two_queue, measured).
    std::optional<Rng> copy;
    if (crn) copy = *node_stream;  // the same stream for every action
    Rng& use = crn ? *copy : *w.rng;
    if (above_last) {
      // The C children's values are max_a R: one model call draws the children and sums their
      // rewards and values (without writing their states where the model can).
      const SampleSums sums =
          model_.sample_value_sums(s, a, width_, use, config_.one_uniform, work);
      if (config_.one_uniform) {
        detail::OutcomeCounts::check_count(model_, w.scratch.size(), "one_uniform");
      }
      w.samples += width_;
      w.nodes += width_;
      q[a] = sums.reward * inv_c + gamma * sums.value * inv_c;
      continue;
    }
    if (config_.one_uniform) {
      model_.sample_one_uniform(s, a, width_, use, {next, out_size}, {rewards, width_}, w.scratch);
      detail::OutcomeCounts::check_count(model_, w.scratch.size(), "one_uniform");
    } else {
      model_.sample(s, a, width_, use, {next, out_size}, {rewards, width_});
    }
    w.samples += width_;
    double reward_sum = 0;
    for (std::size_t i = 0; i < width_; ++i) reward_sum += rewards[i];
    double value_sum = 0;
    if (last && w.leaf) {
      for (std::size_t i = 0; i < width_; ++i) {
        const State child(next + i * dim_, dim_);
        if (crn) {
          Rng stream(key, i + 1, 0, Task::kPlanning);
          value_sum += w.leaf->value(child, stream);
        } else {
          value_sum += w.leaf->value(child, *w.rng);
        }
      }
      w.samples += static_cast<std::uint64_t>(w.leaf->samples_per_value()) * width_;
    } else if (!last) {
      for (std::size_t i = 0; i < width_; ++i) {
        value_sum += node_value(w, level + 1, State(next + i * dim_, dim_));
      }
    }
    q[a] = reward_sum * inv_c + gamma * value_sum * inv_c;
  }
}

double SparseSamplingOracle::counted_children(Walker& w, std::size_t level, State s, std::size_t a,
                                              Rng& rng, std::uint64_t key, double& reward_sum) {
  Transitions& t = w.outcomes[level];
  const std::vector<std::uint32_t>& hits = w.hits[level];
  w.counts->draw(s, a, rng, t, w.hits[level]);
  w.samples += width_;
  reward_sum = static_cast<double>(width_) * t.reward;
  const std::size_t n = t.size();
  const bool last = level + 1 == depth_;
  if (last && !w.leaf) return 0;  // drawn leaves (draw_leaves), V^H = 0
  double value_sum = 0;
  if (!last && skip_leaves_ && level + 2 == depth_) {
    // The children's values are max_a R: one per outcome, however often it was drawn.
    w.values.resize(n);
    model_.max_rewards(t.states, n, w.values);
    for (std::size_t j = 0; j < n; ++j) value_sum += static_cast<double>(hits[j]) * w.values[j];
    w.nodes += width_;
    return value_sum;
  }
  // Every draw of an outcome is a child of its own: its subtree (or leaf value) is drawn anew.
  std::size_t i = 0;  // the child's index among the C draws, which keys its crn leaf stream
  for (std::size_t j = 0; j < n; ++j) {
    const State child(t.states.data() + j * dim_, dim_);
    for (std::uint32_t k = 0; k < hits[j]; ++k, ++i) {
      if (!last) {
        value_sum += node_value(w, level + 1, child);
      } else if (config_.crn) {
        Rng stream(key, i + 1, 0, Task::kPlanning);
        value_sum += w.leaf->value(child, stream);
      } else {
        value_sum += w.leaf->value(child, *w.rng);
      }
    }
  }
  if (last) w.samples += static_cast<std::uint64_t>(w.leaf->samples_per_value()) * width_;
  return value_sum;
}

double SparseSamplingOracle::memory_bound(const Model& model, std::int64_t width,
                                          std::int64_t depth, bool counts, bool parallel,
                                          bool one_uniform) {
  const double d = static_cast<double>(model.dim()), a = static_cast<double>(model.num_actions());
  const double c = static_cast<double>(width), h = static_cast<double>(depth);
  // One C-sample buffer of states and rewards and |A| Q values per level.
  // Plus the memo of next-state values, where the model keeps one.
  const double walker = h * (c * (d + 1) + a) * 8 + static_cast<double>(ValueMemo::bytes());
  const double walkers =
      1.0 + (parallel ? static_cast<double>(tbb::info::default_concurrency()) : 0.0);
  // One uniform per sample keeps one list of the model's outcomes per walker (at most
  // OutcomeCounts::kMaxOutcomes, refused beyond).
  if (one_uniform) {
    return walkers * (walker + detail::OutcomeCounts::transitions_bound(model.dim())) + 1024;
  }
  if (!counts) return walkers * walker + 1024;
  // With counts each walker also keeps its binomial tables and per level one list of the
  // model's outcomes.
  return walkers * (walker + detail::OutcomeCounts::table_bound(static_cast<std::size_t>(width)) +
                    h * detail::OutcomeCounts::transitions_bound(model.dim())) +
         1024;
}

ParamMap SparseSamplingOracle::params() const {
  ParamMap m{{"oracle", "vanilla"},
             {"C", std::to_string(config_.width)},
             {"H", std::to_string(config_.depth)},
             {"gamma", format_double(config_.gamma)},
             {"draw_leaves", config_.draw_leaves ? "true" : "false"},
             {"skips_leaves", skip_leaves_ ? "true" : "false"},
             {"crn", config_.crn ? "true" : "false"},
             {"counts", config_.counts ? "true" : "false"},
             {"one_uniform", config_.one_uniform ? "true" : "false"},
             {"parallel", config_.parallel ? "true" : "false"}};
  return with_leaf_params(std::move(m), main_->leaf.get());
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
  const LeafValue* leaf = main_->leaf.get();
  if (!leaf || leaf->samples_per_value() <= 0) return tree;
  // Plus (|A| C)^H leaf values of samples_per_value each.
  const double leaves = static_cast<double>(config_.depth) * std::log10(a * c) +
                        std::log10(leaf->samples_per_value());
  const double hi = std::max(tree, leaves);
  return hi + std::log10(std::pow(10.0, tree - hi) + std::pow(10.0, leaves - hi));
}

double SparseSamplingOracle::samples_per_call() const {
  const LeafValue* leaf = main_->leaf.get();
  return sample_count(model_, config_.width, config_.depth, config_.draw_leaves, leaf != nullptr,
                      leaf ? leaf->samples_per_value() : 0.0);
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
