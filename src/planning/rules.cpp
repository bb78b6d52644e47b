#include "stablerl/planning/rules.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deque>

#include "stablerl/core/error.hpp"

namespace stablerl {

TieBreak parse_tie_break(std::string_view field, std::string_view text) {
  if (text == "index") return TieBreak::kIndex;
  if (text == "random") return TieBreak::kRandom;
  if (text == "longest") return TieBreak::kLongest;
  throw Error(std::string(field), std::string(text), "one of index, random, longest");
}

std::string to_string(TieBreak ties) {
  switch (ties) {
    case TieBreak::kIndex:
      return "index";
    case TieBreak::kRandom:
      return "random";
    case TieBreak::kLongest:
      return "longest";
  }
  return "";
}

std::vector<std::size_t> route_depths(const QueueingModel& q) {
  const std::size_t n = q.num_classes(), none = n + 1;
  std::vector<std::size_t> depth(n, none);
  std::deque<std::size_t> queue;
  for (std::size_t k = 0; k < n; ++k) {
    if (q.arrival_rate(k) > 0) {
      depth[k] = 0;
      queue.push_back(k);
    }
  }
  while (!queue.empty()) {
    const std::size_t k = queue.front();
    queue.pop_front();
    for (std::size_t j = 0; j < n; ++j) {
      if (q.routing(k, j) > 0 && depth[j] == none) {
        depth[j] = depth[k] + 1;
        queue.push_back(j);
      }
    }
  }
  for (auto& d : depth) d = d == none ? 0 : d;  // unreachable classes: treat as entry classes
  return depth;
}

QueueingRule::QueueingRule(const Model& model, Kind kind, TieBreak ties,
                           std::vector<std::size_t> rank, std::string name, ParamMap params)
    : q_(&require_queueing(model, "model")),
      classes_(q_->num_classes()),
      servers_(q_->num_servers()),
      actions_(model.num_actions()),
      kind_(kind),
      ties_(kind == Kind::kRandomNonempty ? TieBreak::kRandom : ties),
      rank_(std::move(rank)),
      name_(std::move(name)),
      params_(std::move(params)) {
  if (rank_.empty()) rank_.assign(classes_, 0);
  choice_.assign(servers_, -1);
  // Rates and costs in flat tables: a rule decides at every step of every rollout, and the
  // virtual calls per (server, class) were a third of a rollout's time.
  mu_.resize(servers_ * classes_);
  for (std::size_t sv = 0; sv < servers_; ++sv) {
    for (std::size_t k = 0; k < classes_; ++k) mu_[sv * classes_ + k] = q_->service_rate(sv, k);
  }
  for (std::size_t k = 0; k < classes_; ++k) cost_.push_back(q_->holding_cost(k));
  // Each server scores only the classes it can serve (in index order, so ties and random
  // draws are the same as over all classes).
  serves_.resize(servers_);
  for (std::size_t sv = 0; sv < servers_; ++sv) {
    for (std::size_t k = 0; k < classes_; ++k) {
      if (mu_[sv * classes_ + k] > 0) serves_[sv].push_back(k);
    }
  }
}

double QueueingRule::score(State q, std::size_t s, std::size_t k) const {
  const double mu = mu_[s * classes_ + k];
  if (mu <= 0 || q[k] <= 0) return -INFINITY;  // cannot serve, or nothing to serve
  switch (kind_) {
    case Kind::kMaxWeight:
      return q[k] * mu;
    case Kind::kCostMaxWeight:
      return cost_[k] * q[k] * mu;
    case Kind::kBackpressure: {
      double downstream = 0;
      for (std::size_t j = 0; j < classes_; ++j) downstream += q_->routing(k, j) * q[j];
      const double w = (q[k] - downstream) * mu;
      return w > 0 ? w : -INFINITY;
    }
    case Kind::kCMu:
      return cost_[k] * mu;
    case Kind::kPriority:
      return static_cast<double>(classes_ - rank_[k]);
    case Kind::kLongestQueue:
      return q[k];
    case Kind::kRandomNonempty:
      return 1.0;
  }
  return -INFINITY;
}

namespace {

// Among the candidates whose score is the best, the one the tie rule picks. `length` gives the
// queue length a candidate serves (for kLongest). Candidates come in index order. Draws from
// rng only when several candidates tie under kRandom, so a rule without ties uses no random
// numbers.
template <class Score, class Length>
long pick_best(std::size_t n, Score score, Length length, TieBreak ties, Rng& rng) {
  double best = -INFINITY;
  std::size_t count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = score(i);
    if (w == -INFINITY) continue;
    if (w > best) {
      best = w;
      count = 1;
    } else if (w == best) {
      ++count;
    }
  }
  if (count == 0) return -1;
  std::uint64_t target = 0;
  if (ties == TieBreak::kRandom && count > 1) target = rng.below(count);
  long chosen = -1;
  double chosen_len = -INFINITY;
  for (std::size_t i = 0; i < n; ++i) {
    if (score(i) != best) continue;
    if (ties == TieBreak::kLongest) {
      const double len = length(i);
      if (len > chosen_len) {
        chosen = static_cast<long>(i);
        chosen_len = len;
      }
      continue;
    }
    if (target-- == 0) return static_cast<long>(i);
  }
  return chosen;
}

}  // namespace

std::size_t QueueingRule::decide_constrained(State q, Rng& action_rng) const {
  // Servers cannot choose independently: score whole actions; idle servers add 0.
  auto total = [&](std::size_t a) {
    double sum = 0;
    for (std::size_t s = 0; s < servers_; ++s) {
      const int k = q_->served_class(a, s);
      if (k < 0) continue;
      sum += score(q, s, static_cast<std::size_t>(k));
      if (sum == -INFINITY) break;
    }
    return sum;
  };
  auto served_length = [&](std::size_t a) {
    double sum = 0;
    for (std::size_t s = 0; s < servers_; ++s) {
      const int k = q_->served_class(a, s);
      if (k >= 0) sum += q[static_cast<std::size_t>(k)];
    }
    return sum;
  };
  const long a = pick_best(actions_, total, served_length, ties_, action_rng);
  return a < 0 ? 0 : static_cast<std::size_t>(a);
}

Decision QueueingRule::decide(State q, Rng&, Rng& action_rng) {
  Decision d;
  if (!q_->independent_servers()) {
    d.action = decide_constrained(q, action_rng);
    return d;
  }
  for (std::size_t s = 0; s < servers_; ++s) {
    const std::vector<std::size_t>& classes = serves_[s];
    const long i = pick_best(
        classes.size(), [&](std::size_t c) { return score(q, s, classes[c]); },
        [&](std::size_t c) { return q[classes[c]]; }, ties_, action_rng);
    choice_[s] = i < 0 ? -1 : static_cast<int>(classes[static_cast<std::size_t>(i)]);
  }
  d.action = q_->action_for(choice_);
  return d;
}

std::unique_ptr<Policy> QueueingRule::clone() const {
  return std::make_unique<QueueingRule>(*this);
}

Decision UniformRandomPolicy::decide(State, Rng&, Rng& action_rng) {
  Decision d;
  d.action = static_cast<std::size_t>(action_rng.below(actions_));
  return d;
}

std::unique_ptr<Policy> UniformRandomPolicy::clone() const {
  return std::make_unique<UniformRandomPolicy>(*this);
}

}  // namespace stablerl
