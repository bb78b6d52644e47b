#include "stablerl/models/network.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "branch_free.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {

using detail::one_if_less;
using detail::one_unless_at_most;

Network::Network(NetworkSpec spec, std::string registry_name, ParamMap registry_params,
                 std::int64_t buffer)
    : spec_(std::move(spec)),
      registry_name_(std::move(registry_name)),
      registry_params_(std::move(registry_params)),
      cap_(buffer) {
  spec_.validate();
  if (cap_ < 0) throw Error("buffer", std::to_string(cap_), "0 (unbounded) or an integer >= 1");
  k_ = spec_.num_classes();
  const std::size_t servers = spec_.num_servers();
  servable_.resize(servers);
  actions_ = 1;
  for (std::size_t s = 0; s < servers; ++s) {
    for (std::size_t c = 0; c < k_; ++c) {
      if (spec_.servers[s].mu[c] > 0) servable_[s].push_back(static_cast<int>(c));
    }
    actions_ *= servable_[s].size() + 1;
    if (actions_ > kMaxActions) {
      throw Error("server", spec_.servers[s].name,
                  fmt::format("a network with at most {} actions (product over servers of "
                              "servable classes + idle)",
                              kMaxActions));
    }
  }
  // Mixed radix, server 1 slowest; digit 0 = idle, digit i = the i-th servable class. Actions
  // that serve two classes of one exclusive group are dropped; compact_ maps the mixed-radix
  // index to the action index (or -1).
  const std::size_t full = actions_;
  compact_.assign(full, -1);
  actions_ = 0;
  std::vector<int> per(servers);
  for (std::size_t a = 0; a < full; ++a) {
    std::size_t rest = a;
    for (std::size_t s = servers; s-- > 0;) {
      const std::size_t radix = servable_[s].size() + 1, digit = rest % radix;
      rest /= radix;
      per[s] = digit == 0 ? -1 : servable_[s][digit - 1];
    }
    bool ok = true;
    for (const auto& group : spec_.exclusive) {
      int served = 0;
      for (int c : per)
        served += c >= 0 &&
                  std::find(group.begin(), group.end(), static_cast<std::size_t>(c)) != group.end();
      ok &= served <= 1;
    }
    if (!ok) continue;
    compact_[a] = static_cast<long>(actions_++);
    choices_.insert(choices_.end(), per.begin(), per.end());
    for (std::size_t s = 0; s < servers; ++s) {
      ahead_.push_back(static_cast<int>(std::count(per.begin(), per.begin() + s, per[s])));
    }
  }
  for (const auto& c : spec_.classes) cost_.push_back(c.cost);
  for (const auto& c : spec_.classes) {
    int fixed = -1;
    int nonzero = 0;
    for (std::size_t j = 0; j < k_; ++j) {
      if (c.route[j] > 0) {
        ++nonzero;
        fixed = static_cast<int>(j);
      }
    }
    if (nonzero == 0) {
      fixed_next_.push_back(-1);
    } else if (nonzero == 1 && c.route[static_cast<std::size_t>(fixed)] == 1.0) {
      fixed_next_.push_back(fixed);
    } else {
      fixed_next_.push_back(-2);
    }
  }
  if (spec_.time == TimeModel::kUniformized) {
    const double b = spec_.event_rate();
    double acc = 0;
    for (const auto& c : spec_.classes) event_cumulative_.push_back(acc += c.lambda / b);
    for (const auto& sv : spec_.servers) {
      for (double m : sv.mu) event_cumulative_.push_back(acc += m / b);
    }
    // The explicit distribution's entries, in the order and with the probabilities the
    // per-state enumeration used to compute them: every event with a positive rate (a service
    // token once per route target), then "nothing happens" with the rest.
    double used = 0;
    for (std::size_t e = 0; e < k_ + spec_.num_servers() * k_; ++e) {
      const double rate =
          e < k_ ? spec_.classes[e].lambda : spec_.servers[(e - k_) / k_].mu[(e - k_) % k_];
      if (rate <= 0) continue;
      used += rate / b;
      if (e < k_) {
        events_.push_back({rate / b, static_cast<int>(e), -1});
        continue;
      }
      const auto& route = spec_.classes[(e - k_) % k_].route;
      double rest = 1;
      for (std::size_t j = 0; j < k_; ++j) {
        if (route[j] > 0) {
          events_.push_back({rate / b * route[j], static_cast<int>(e), static_cast<int>(j)});
          rest -= route[j];
        }
      }
      if (rest > 1e-15) events_.push_back({rate / b * rest, static_cast<int>(e), -1});
    }
    events_.push_back({1.0 - used, -1, -1});
    const std::size_t kinds = event_cumulative_.size();
    const int none = static_cast<int>(k_);
    for (std::size_t a = 0; a < actions_; ++a) {
      for (std::size_t e = 0; e < kinds; ++e) {
        if (e < k_) {
          event_moves_.push_back({none, -INFINITY, static_cast<int>(e), -1});
          continue;
        }
        const std::size_t server = (e - k_) / k_, k = (e - k_) % k_;
        const int route = fixed_next_[k] == -2 ? static_cast<int>(k) : -1;
        if (choice(a, server) != static_cast<int>(k)) {
          event_moves_.push_back({none, INFINITY, none, route});
          continue;
        }
        const int next = fixed_next_[k] >= 0 ? fixed_next_[k] : none;
        event_moves_.push_back({static_cast<int>(k),
                                static_cast<double>(ahead_[a * spec_.num_servers() + server]), next,
                                route});
      }
      event_moves_.push_back({none, INFINITY, none, -1});
    }
    for (const UniformEvent& e : events_) {
      if (e.prob <= 0) continue;
      live_prob_.push_back(e.prob);
      if (e.event < 0) {
        live_events_.push_back({-1, -1, -1});
      } else if (e.event < static_cast<int>(k_)) {
        live_events_.push_back({e.event, -1, -1});
      } else {
        const auto token = static_cast<std::size_t>(e.event) - k_;
        live_events_.push_back(
            {e.target, static_cast<int>(token % k_), static_cast<int>(token / k_)});
      }
    }
  } else {
    tabulate_slot_outcomes();
    for (std::size_t a = 0; a < actions_; ++a) {
      serve_first_.push_back(serve_draws_.size());
      for (std::size_t sv = 0; sv < servers; ++sv) {
        const int k = choice(a, sv);
        if (k < 0) continue;
        const auto kk = static_cast<std::size_t>(k);
        serve_draws_.push_back({k,
                                static_cast<double>(bernoulli_threshold(spec_.servers[sv].mu[kk])),
                                fixed_next_[kk]});
      }
    }
    serve_first_.push_back(serve_draws_.size());
    for (std::size_t k = 0; k < k_; ++k) {
      const double lambda = spec_.classes[k].lambda;
      if (lambda > 0) {
        arrival_draws_.push_back(
            {static_cast<int>(k), static_cast<double>(bernoulli_threshold(lambda))});
      }
    }
  }
  for (double x : initial_state()) {
    if (cap_ > 0 && x > static_cast<double>(cap_)) {
      throw Error("init", format_double(x), fmt::format("at most the buffer size {}", cap_));
    }
  }
}

std::string Network::action_name(std::size_t a) const {
  std::string out;
  for (std::size_t s = 0; s < spec_.num_servers(); ++s) {
    if (s) out += ',';
    int c = choice(a, s);
    out += spec_.servers[s].name + ":" + (c < 0 ? std::string("idle") : spec_.classes[c].name);
  }
  return out;
}

std::size_t Network::action_for(std::span<const int> per_server) const {
  std::size_t a = 0;
  if (per_server.size() != spec_.num_servers()) {
    throw Error("action", std::to_string(per_server.size()) + " choices",
                std::to_string(spec_.num_servers()) + " (one per server)");
  }
  for (std::size_t s = 0; s < spec_.num_servers(); ++s) {
    const auto& sv = servable_[s];
    std::size_t digit = 0;
    if (per_server[s] >= 0) {
      auto it = std::find(sv.begin(), sv.end(), per_server[s]);
      if (it == sv.end()) {
        throw Error("action", fmt::format("server {} on class {}", s + 1, per_server[s] + 1),
                    "a class the server can serve");
      }
      digit = static_cast<std::size_t>(it - sv.begin()) + 1;
    }
    a = a * (sv.size() + 1) + digit;
  }
  if (compact_[a] < 0) {
    throw Error("action", fmt::format("{}", fmt::join(per_server, ",")),
                "choices that serve at most one class of each exclusive group");
  }
  return static_cast<std::size_t>(compact_[a]);
}

RewardBounds Network::reward_bounds() const {
  if (spec_.reward == RewardKind::kBounded) return {0.0, 1.0};
  return {-INFINITY, 0.0};
}

double Network::reward(State s, std::size_t) const {
  return queue_reward(spec_.reward, cost_, s);
}

int Network::draw_route(std::size_t k, Rng& rng) const {
  if (fixed_next_[k] != -2) return fixed_next_[k];
  double u = rng.uniform(), acc = 0;
  for (std::size_t j = 0; j < k_; ++j) {
    acc += spec_.classes[k].route[j];
    if (u < acc) return static_cast<int>(j);
  }
  return -1;
}

void Network::apply(State s, std::size_t a, const Outcome& o, double* out, double* lost) const {
  const double cap = cap_ > 0 ? static_cast<double>(cap_) : INFINITY;
  std::copy(s.begin(), s.end(), out);
  auto add = [&](int k) {
    if (k < 0) return;
    if (out[k] < cap) {
      out[k] += 1;
    } else if (lost) {
      lost[k] += 1;
    }
  };
  if (spec_.time == TimeModel::kUniformized) {
    if (o.event < 0) return;
    const auto e = static_cast<std::size_t>(o.event);
    if (e < k_) {
      add(static_cast<int>(e));
      return;
    }
    const std::size_t server = (e - k_) / k_, k = (e - k_) % k_;
    // Each server works on its own job: the token moves one only if the class holds more jobs
    // than the servers before this one on it are already serving.
    if (choice(a, server) == static_cast<int>(k) &&
        out[k] > ahead_[a * spec_.num_servers() + server]) {
      out[k] -= 1;
      add(o.target[0]);
    }
    return;
  }
  const bool arrivals_first = spec_.slot_order == SlotOrder::kArrivalsFirst;
  if (arrivals_first) {
    for (std::size_t k = 0; k < k_; ++k) {
      if (o.arrival[k]) add(static_cast<int>(k));
    }
  }
  // Serve from the counts at this point; routed jobs join at the end of the slot.
  int routed[64];
  std::vector<int> routed_heap;
  std::size_t n_routed = 0;
  for (std::size_t sv = 0; sv < spec_.num_servers(); ++sv) {
    const int k = choice(a, sv);
    if (k < 0 || !o.success[sv] || out[k] <= 0) continue;
    out[k] -= 1;
    if (o.target[sv] < 0) continue;
    if (n_routed < 64) {
      routed[n_routed++] = o.target[sv];
    } else {
      routed_heap.push_back(o.target[sv]);
    }
  }
  if (!arrivals_first) {
    for (std::size_t k = 0; k < k_; ++k) {
      if (o.arrival[k]) add(static_cast<int>(k));
    }
  }
  for (std::size_t i = 0; i < n_routed; ++i) add(routed[i]);
  for (int k : routed_heap) add(k);
}

inline void Network::apply_slot(State s, const ServeDraw* serve, std::size_t serving, double* done,
                                const int* target, const double* arrived, double cap,
                                bool arrivals_first, double* out) const {
  // apply()'s slot without a branch on an outcome (x - 0 is x, -0.0 included): arrivals (first,
  // or after service), service from the counts at that point, routed jobs joining at the end in
  // server order, each arrival or routed job only below the buffer.
  std::copy(s.begin(), s.end(), out);
  // A job joins as x - (0 - f) for f in {0, 1}: x + 0 would turn a -0.0 count into +0.0, and
  // x - (+0.0) leaves it as it is, as the branch did.
  const auto arrive = [&] {
    for (std::size_t j = 0; j < arrival_draws_.size(); ++j) {
      double& x = out[arrival_draws_[j].first];
      x -= 0.0 - arrived[j] * one_if_less(x, cap);
    }
  };
  if (arrivals_first) arrive();
  for (std::size_t j = 0; j < serving; ++j) {
    // Served unless the class holds at most 0 jobs (a NaN count is served, as in apply()).
    double& x = out[serve[j].k];
    done[j] *= one_unless_at_most(x, 0);
    x -= done[j];
  }
  if (!arrivals_first) arrive();
  for (std::size_t j = 0; j < serving; ++j) {
    if (target[j] < 0) continue;  // fixed per action unless the route is drawn
    double& x = out[target[j]];
    x -= 0.0 - done[j] * one_if_less(x, cap);
  }
}

void Network::sample_slotted(State s, std::size_t a, std::size_t n, Rng& rng, double* next) const {
  const double cap = cap_ > 0 ? static_cast<double>(cap_) : INFINITY;
  const bool arrivals_first = spec_.slot_order == SlotOrder::kArrivalsFirst;
  const ServeDraw* const serve = serve_draws_.data() + serve_first_[a];
  const std::size_t serving = serve_first_[a + 1] - serve_first_[a];
  const std::size_t arrivals = arrival_draws_.size();
  std::array<double, kFastDraws> arrived;
  // A uniform's 53 bits as a double (through int64: an exact, cheaper conversion).
  const auto bits53 = [](Rng& g) {
    return static_cast<double>(static_cast<std::int64_t>(g.next_u64() >> 11));
  };
  std::array<double, kFastDraws> done;
  std::array<int, kFastDraws> target;
  for (std::size_t i = 0; i < n; ++i) {
    double* out = next + i * k_;
    // The draws in Outcome's order: each working server's completion, then its route, then
    // each class's arrival (the Bernoulli compares of Rng::bernoulli_below, uniform() < p, as
    // doubles: integers below 2^53 are exact).
    for (std::size_t j = 0; j < serving; ++j) {
      done[j] = one_if_less(bits53(rng), serve[j].success);
      target[j] = serve[j].next == -2 ? draw_route(static_cast<std::size_t>(serve[j].k), rng)
                                      : serve[j].next;
    }
    for (std::size_t j = 0; j < arrivals; ++j) {
      arrived[j] = one_if_less(bits53(rng), arrival_draws_[j].second);
    }
    apply_slot(s, serve, serving, done.data(), target.data(), arrived.data(), cap, arrivals_first,
               out);
  }
}

namespace {

// The uniformized event a uniform u picks: upper_bound's index over the running sums cum[0,
// kinds), the number at or below u, counted without a branch where they are few.
std::size_t event_of(double u, const double* cum, std::size_t kinds) {
  if (kinds > 32) return static_cast<std::size_t>(std::upper_bound(cum, cum + kinds, u) - cum);
  std::size_t e = 0;
  for (std::size_t j = 0; j < kinds; ++j) e += static_cast<std::size_t>(cum[j] <= u);
  return e;
}

}  // namespace

inline void Network::move_event(State s, const EventMove& m, int joins, double cap,
                                double* q) const {
  std::copy(s.begin(), s.end(), q);
  q[k_] = 0;
  // A job leaves if its class holds more than `above` (a NaN count does not, as in apply()),
  // then joins below the buffer; x - (0 - f) keeps a -0.0 count's sign where f is 0.
  const double moved = one_if_less(m.above, q[static_cast<std::size_t>(m.leaves)]);
  q[static_cast<std::size_t>(m.leaves)] -= moved;
  double& x = q[static_cast<std::size_t>(joins)];
  x -= 0.0 - moved * one_if_less(x, cap);
}

void Network::sample_uniformized(State s, std::size_t a, std::size_t n, Rng& rng,
                                 double* next) const {
  const double cap = cap_ > 0 ? static_cast<double>(cap_) : INFINITY;
  const std::size_t kinds = event_cumulative_.size();
  const EventMove* moves = event_moves_.data() + a * (kinds + 1);
  const double* cum = event_cumulative_.data();
  const int none = static_cast<int>(k_);
  std::array<double, kFastDraws + 1> q;  // the classes, then a scratch slot
  for (std::size_t i = 0; i < n; ++i) {
    const EventMove& m = moves[event_of(rng.uniform(), cum, kinds)];
    int joins = m.joins;
    if (m.route >= 0) {
      const int t = draw_route(static_cast<std::size_t>(m.route), rng);
      if (m.leaves != none) joins = t >= 0 ? t : none;
    }
    move_event(s, m, joins, cap, q.data());
    std::copy(q.begin(), q.begin() + static_cast<std::ptrdiff_t>(k_), next + i * k_);
  }
}

bool Network::event_values(State s, std::size_t a, double* value) const {
  const double cap = cap_ > 0 ? static_cast<double>(cap_) : INFINITY;
  const std::size_t kinds = event_cumulative_.size();
  const EventMove* moves = event_moves_.data() + a * (kinds + 1);
  std::array<double, kFastDraws + 1> q;
  for (std::size_t e = 0; e <= kinds; ++e) {
    // sample_uniformized's move for event e.
    const EventMove& m = moves[e];
    // A route is set only where it is drawn: one more uniform, so the next state is not a
    // function of the event.
    if (m.route >= 0) return false;
    move_event(s, m, m.joins, cap, q.data());
    value[e] = max_reward(State(q.data(), k_));
  }
  return true;
}

bool Network::slot_values(State s, std::size_t a, double* value) const {
  const double cap = cap_ > 0 ? static_cast<double>(cap_) : INFINITY;
  const bool arrivals_first = spec_.slot_order == SlotOrder::kArrivalsFirst;
  const ServeDraw* const serve = serve_draws_.data() + serve_first_[a];
  const std::size_t serving = serve_first_[a + 1] - serve_first_[a];
  const std::size_t arrivals = arrival_draws_.size();
  for (std::size_t j = 0; j < serving; ++j) {
    if (serve[j].next == -2) return false;  // a drawn route: one more uniform per sample
  }
  // At most 6 draws (a slot's 64 values): the routes are the fixed ones.
  std::array<int, 6> target;
  for (std::size_t j = 0; j < serving; ++j) target[j] = serve[j].next;
  std::array<double, kFastDraws> out;
  std::array<double, 6> done, arrived;
  for (std::size_t p = 0; p < (std::size_t{1} << (serving + arrivals)); ++p) {
    // sample_slotted's slot for the outcome whose completions are bits 0 to serving - 1 of p
    // and whose arrivals are the bits above.
    for (std::size_t j = 0; j < serving; ++j) done[j] = static_cast<double>((p >> j) & 1);
    for (std::size_t j = 0; j < arrivals; ++j) {
      arrived[j] = static_cast<double>((p >> (serving + j)) & 1);
    }
    apply_slot(s, serve, serving, done.data(), target.data(), arrived.data(), cap, arrivals_first,
               out.data());
    value[p] = max_reward(State(out.data(), k_));
  }
  return true;
}

SampleSums Network::slotted_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                       const SampleWork& work) const {
  const ServeDraw* const serve = serve_draws_.data() + serve_first_[a];
  const std::size_t serving = serve_first_[a + 1] - serve_first_[a];
  const std::size_t arrivals = arrival_draws_.size();
  // 2^(servers + arrivals) outcomes are formed once per (s, a): only with a memo, and only as
  // many as a slot holds.
  if (!work.memo || k_ > ValueMemo::kMaxDim ||
      (std::size_t{1} << std::min<std::size_t>(serving + arrivals, 63)) > ValueMemo::kMaxValues) {
    return Model::sample_value_sums(s, a, n, rng, false, work);
  }
  const double* value = work.memo->find(s, a);
  if (!value) {
    std::array<double, ValueMemo::kMaxValues> local;  // not cleared: only formed entries are read
    if (!slot_values(s, a, local.data()))
      return Model::sample_value_sums(s, a, n, rng, false, work);
    double* out = work.memo->claim(s, a);
    std::copy_n(local.data(), std::size_t{1} << (serving + arrivals), out);
    value = out;
  }
  SampleSums sums;
  sums.reward = SampleSums::repeated(reward(s, a), n);
  const auto bits53 = [](Rng& g) {
    return static_cast<double>(static_cast<std::int64_t>(g.next_u64() >> 11));
  };
  for (std::size_t i = 0; i < n; ++i) {
    // sample_slotted's draws in its order: each working server's completion, then each arrival.
    std::size_t p = 0;
    for (std::size_t j = 0; j < serving; ++j) {
      p |= static_cast<std::size_t>(bits53(rng) < serve[j].success) << j;
    }
    for (std::size_t j = 0; j < arrivals; ++j) {
      p |= static_cast<std::size_t>(bits53(rng) < arrival_draws_[j].second) << (serving + j);
    }
    sums.value += value[p];
  }
  return sums;
}

SampleSums Network::sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                      bool one_uniform, const SampleWork& work) const {
  const std::size_t kinds = event_cumulative_.size();
  if (!one_uniform && spec_.time == TimeModel::kSlotted && spec_.num_servers() <= kFastDraws &&
      arrival_draws_.size() <= kFastDraws) {
    return slotted_value_sums(s, a, n, rng, work);
  }
  if (one_uniform || spec_.time != TimeModel::kUniformized || k_ > kFastDraws ||
      k_ > ValueMemo::kMaxDim || kinds + 1 > ValueMemo::kMaxValues) {
    return Model::sample_value_sums(s, a, n, rng, one_uniform, work);
  }
  const double* value = work.memo ? work.memo->find(s, a) : nullptr;
  std::array<double, ValueMemo::kMaxValues> local;  // not cleared: only formed entries are read
  if (!value) {
    // A miss claims nothing until the values are known to exist, so a drawn route never leaves
    // a claimed slot unfilled.
    if (!event_values(s, a, local.data())) {
      return Model::sample_value_sums(s, a, n, rng, one_uniform, work);
    }
    if (work.memo) std::copy_n(local.data(), kinds + 1, work.memo->claim(s, a));
    value = local.data();
  }
  SampleSums sums;
  sums.reward = SampleSums::repeated(reward(s, a), n);
  // sample_uniformized's event from the same uniform.
  const double* cum = event_cumulative_.data();
  for (std::size_t i = 0; i < n; ++i) sums.value += value[event_of(rng.uniform(), cum, kinds)];
  return sums;
}

void Network::sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                     std::span<double> rewards) const {
  const double r = reward(s, a);
  if (spec_.time == TimeModel::kUniformized && k_ <= kFastDraws) {
    std::fill(rewards.begin(), rewards.begin() + static_cast<std::ptrdiff_t>(n), r);
    return sample_uniformized(s, a, n, rng, next.data());
  }
  if (spec_.time == TimeModel::kSlotted && spec_.num_servers() <= kFastDraws &&
      arrival_draws_.size() <= kFastDraws) {
    std::fill(rewards.begin(), rewards.begin() + static_cast<std::ptrdiff_t>(n), r);
    return sample_slotted(s, a, n, rng, next.data());
  }
  const std::size_t servers = spec_.num_servers();
  // Every field apply() reads is set below for each sample, so the buffers only need their
  // size (a rollout calls this once per step: refilling them cost more than the sample).
  thread_local Outcome o;
  o.success.resize(servers);
  o.target.resize(std::max<std::size_t>(servers, 1));
  o.arrival.resize(k_);
  for (std::size_t i = 0; i < n; ++i) {
    if (spec_.time == TimeModel::kUniformized) {
      const double u = rng.uniform();
      auto it = std::upper_bound(event_cumulative_.begin(), event_cumulative_.end(), u);
      o.event =
          it == event_cumulative_.end() ? -1 : static_cast<int>(it - event_cumulative_.begin());
      o.target[0] = -1;
      if (o.event >= static_cast<int>(k_)) {
        o.target[0] =
            draw_route(static_cast<std::size_t>(o.event - static_cast<int>(k_)) % k_, rng);
      }
    } else {
      for (std::size_t sv = 0; sv < servers; ++sv) {
        const int k = choice(a, sv);
        o.success[sv] = 0;
        o.target[sv] = -1;
        if (k < 0) continue;
        o.success[sv] = rng.uniform() < spec_.servers[sv].mu[static_cast<std::size_t>(k)];
        o.target[sv] = draw_route(static_cast<std::size_t>(k), rng);
      }
      for (std::size_t k = 0; k < k_; ++k) {
        o.arrival[k] = spec_.classes[k].lambda > 0 && rng.uniform() < spec_.classes[k].lambda;
      }
    }
    apply(s, a, o, next.data() + i * k_);
    rewards[i] = r;
  }
}

template <class F>
void Network::for_each_slot_outcome(std::size_t a, Outcome& o, F&& emit) const {
  // Every server's success and route, then every class's arrival, enumerated as an odometer
  // over per-digit options (server 1 the slowest digit), each entry's probability the running
  // product in digit order.
  const std::size_t servers = spec_.num_servers();
  struct Option {
    double factor, route;  // probability factor, then the route's (or 1: none)
    bool has_route;
    char flag;  // success of the server, or the arrival
    int target;
  };
  thread_local std::vector<Option> options;
  thread_local std::vector<std::size_t> first, count, pick;
  thread_local std::vector<double> prefix;
  o.event = -1;
  o.success.assign(servers, 0);
  o.target.assign(std::max<std::size_t>(servers, 1), -1);
  o.arrival.assign(k_, 0);
  options.clear();
  first.clear();
  count.clear();
  for (std::size_t sv = 0; sv < servers; ++sv) {
    first.push_back(options.size());
    const int k = choice(a, sv);
    if (k < 0) {
      options.push_back({1.0, 1.0, false, 0, -1});
    } else {
      const auto kk = static_cast<std::size_t>(k);
      const double m = spec_.servers[sv].mu[kk];
      if (m < 1) options.push_back({1 - m, 1.0, false, 0, -1});
      double rest = 1;
      for (std::size_t j = 0; j < k_; ++j) {
        const double q = spec_.classes[kk].route[j];
        if (q > 0) {
          options.push_back({m, q, true, 1, static_cast<int>(j)});
          rest -= q;
        }
      }
      if (rest > 1e-15) options.push_back({m, rest, true, 1, -1});
    }
    count.push_back(options.size() - first.back());
  }
  for (std::size_t k = 0; k < k_; ++k) {
    const double l = spec_.classes[k].lambda;
    if (!(l > 0)) continue;
    first.push_back(options.size());
    options.push_back({l, 1.0, false, 1, static_cast<int>(k)});
    if (l < 1) options.push_back({1 - l, 1.0, false, 0, static_cast<int>(k)});
    count.push_back(options.size() - first.back());
  }
  const std::size_t digits = first.size();
  pick.assign(digits, 0);
  prefix.assign(digits + 1, 1.0);
  std::size_t from = 0;  // digits below this one keep their prefix
  for (;;) {
    for (std::size_t d = from; d < digits; ++d) {
      const Option& op = options[first[d] + pick[d]];
      prefix[d + 1] = op.has_route ? prefix[d] * op.factor * op.route : prefix[d] * op.factor;
      if (d < servers) {
        o.success[d] = op.flag;
        o.target[d] = op.target;
      } else {
        o.arrival[static_cast<std::size_t>(op.target)] = op.flag;
      }
    }
    if (prefix[digits] > 0 && !emit(prefix[digits])) return;
    std::size_t d = digits;
    while (d > 0 && pick[d - 1] + 1 == count[d - 1]) pick[--d] = 0;
    if (d == 0) break;
    ++pick[d - 1];
    from = d - 1;
  }
}

void Network::tabulate_slot_outcomes() {
  // At most this many outcomes over all actions are kept (about 100 bytes each); a larger
  // network enumerates them per call instead.
  constexpr std::size_t kMaxTabulated = std::size_t{1} << 15;
  Outcome o;
  slot_begin_.assign(1, 0);
  for (std::size_t a = 0; a < actions_; ++a) {
    bool fits = true;
    for_each_slot_outcome(a, o, [&](double p) {
      if (slot_prob_.size() >= kMaxTabulated) return fits = false;
      slot_prob_.push_back(p);
      slot_outcomes_.push_back(o);
      return true;
    });
    if (!fits) {
      slot_begin_.clear();
      slot_prob_.clear();
      slot_outcomes_.clear();
      return;
    }
    slot_begin_.push_back(slot_prob_.size());
  }
  if (cap_ > 0 || spec_.num_servers() > kFastDraws) return;
  for (std::size_t a = 0; a < actions_; ++a) {
    for (std::size_t i = slot_begin_[a]; i < slot_begin_[a + 1]; ++i) {
      const Outcome& e = slot_outcomes_[i];
      slot_code_begin_.push_back(slot_code_.size());
      slot_code_.push_back(static_cast<int>(
          std::count_if(e.arrival.begin(), e.arrival.end(), [](char x) { return x != 0; })));
      for (std::size_t k = 0; k < k_; ++k) {
        if (e.arrival[k]) slot_code_.push_back(static_cast<int>(k));
      }
      const std::size_t count_at = slot_code_.size();
      slot_code_.push_back(0);
      for (std::size_t sv = 0; sv < spec_.num_servers(); ++sv) {
        const int k = choice(a, sv);
        if (k < 0 || !e.success[sv]) continue;
        ++slot_code_[count_at];
        slot_code_.push_back(k);
        slot_code_.push_back(e.target[sv]);
      }
    }
  }
}

bool Network::transitions(State s, std::size_t a, Transitions& out) const {
  out.reward = reward(s, a);
  out.lost.assign(k_, 0.0);
  // No allocation once the buffers have grown and the next states written in place: the grid
  // oracle calls this once per (grid state, action) when it draws outcome counts. Without a
  // buffer no job is lost, so the per-outcome losses are not collected.
  thread_local std::vector<double> lost;
  lost.resize(k_);
  double* const lost_or_null = cap_ > 0 ? lost.data() : nullptr;
  auto next_state = [&](std::size_t i) {
    if (out.states.size() < (i + 1) * k_) out.states.resize((i + 1) * k_);
    return out.states.data() + i * k_;
  };
  // One entry i: the next state of outcome o, with probability p.
  auto emit = [&](std::size_t i, const Outcome& o, double p) {
    if (lost_or_null) std::fill(lost.begin(), lost.end(), 0.0);
    apply(s, a, o, next_state(i), lost_or_null);
    if (lost_or_null) {
      for (std::size_t k = 0; k < k_; ++k) out.lost[k] += p * lost[k];
    }
  };
  if (spec_.time == TimeModel::kUniformized && cap_ == 0) {
    // apply()'s event without a buffer, from the decoded entries: the state, less the served
    // job where the server works on its class and the class holds more jobs than the servers
    // before it on the class serve, plus the job that joins.
    const std::size_t n = live_events_.size();
    out.prob.assign(live_prob_.begin(), live_prob_.end());
    out.states.resize(n * k_);
    const int* chosen = choices_.data() + a * spec_.num_servers();
    const int* ahead = ahead_.data() + a * spec_.num_servers();
    for (std::size_t i = 0; i < n; ++i) {
      double* q = out.states.data() + i * k_;
      std::copy(s.begin(), s.end(), q);
      const LiveEvent& e = live_events_[i];
      if (e.served >= 0) {
        if (chosen[e.server] != e.served || !(q[e.served] > ahead[e.server])) continue;
        q[e.served] -= 1;
      }
      if (e.joins >= 0) q[e.joins] += 1;
    }
    return true;
  }
  if (spec_.time == TimeModel::kUniformized) {
    thread_local Outcome o;
    o.target.resize(1);
    out.prob.clear();
    for (const UniformEvent& e : events_) {
      if (e.prob <= 0) continue;
      o.event = e.event;
      o.target[0] = e.target;
      emit(out.prob.size(), o, e.prob);
      out.prob.push_back(e.prob);
    }
    out.states.resize(out.prob.size() * k_);
    return true;
  }
  if (!slot_begin_.empty()) {
    // The outcomes and their probabilities do not depend on the state: tabulated per action.
    const std::size_t b = slot_begin_[a], n = slot_begin_[a + 1] - b;
    out.prob.assign(slot_prob_.begin() + static_cast<std::ptrdiff_t>(b),
                    slot_prob_.begin() + static_cast<std::ptrdiff_t>(b + n));
    out.states.resize(n * k_);
    if (slot_code_.empty()) {
      for (std::size_t i = 0; i < n; ++i) emit(i, slot_outcomes_[b + i], out.prob[i]);
      return true;
    }
    // apply()'s slot without a buffer, from each outcome's program.
    const bool arrivals_first = spec_.slot_order == SlotOrder::kArrivalsFirst;
    std::array<int, kFastDraws> routed;
    for (std::size_t i = 0; i < n; ++i) {
      double* q = out.states.data() + i * k_;
      std::copy(s.begin(), s.end(), q);
      const int* code = slot_code_.data() + slot_code_begin_[b + i];
      const int arriving = *code++;
      const int* arrivals = code;
      code += arriving;
      const int completing = *code++;
      if (arrivals_first) {
        for (int j = 0; j < arriving; ++j) q[arrivals[j]] += 1;
      }
      std::size_t moved = 0;
      for (int j = 0; j < completing; ++j, code += 2) {
        if (q[code[0]] <= 0) continue;
        q[code[0]] -= 1;
        if (code[1] >= 0) routed[moved++] = code[1];
      }
      if (!arrivals_first) {
        for (int j = 0; j < arriving; ++j) q[arrivals[j]] += 1;
      }
      for (std::size_t j = 0; j < moved; ++j) q[routed[j]] += 1;
    }
    return true;
  }
  thread_local Outcome o;
  out.prob.clear();
  for_each_slot_outcome(a, o, [&](double p) {
    emit(out.prob.size(), o, p);
    out.prob.push_back(p);
    return true;
  });
  out.states.resize(out.prob.size() * k_);
  return true;
}

double Network::time_scale() const {
  return spec_.time == TimeModel::kUniformized ? spec_.event_rate() : 1.0;
}

int Network::boundary_width() const {
  std::size_t w = 1;
  const auto b = step_bounds();
  for (std::size_t k = 0; k < k_; ++k) {
    if (spec_.time == TimeModel::kSlotted) {
      w = std::max({w, static_cast<std::size_t>(b->up[k]), static_cast<std::size_t>(b->down[k])});
    } else {
      std::size_t serving = 0;
      for (std::size_t s = 0; s < spec_.num_servers(); ++s) serving += spec_.servers[s].mu[k] > 0;
      w = std::max(w, serving);
    }
  }
  return static_cast<int>(w);
}

std::unique_ptr<Model> Network::truncated(std::int64_t cap) const {
  if (cap < 1) throw Error("cap", std::to_string(cap), "an integer >= 1");
  NetworkSpec spec = spec_;
  for (auto& c : spec.classes) c.init = std::min(c.init, static_cast<double>(cap));
  ParamMap params = registry_params_;
  params["buffer"] = std::to_string(cap);
  return std::make_unique<Network>(std::move(spec), registry_name_, std::move(params), cap);
}

std::optional<StepBounds> Network::step_bounds() const {
  const std::size_t servers = spec_.num_servers();
  StepBounds b;
  b.up.assign(k_, 0.0);
  b.down.assign(k_, 0.0);
  // feeds[s][k]: server s can move a job into class k (it serves some class routing to k).
  std::vector<std::vector<char>> feeds(servers, std::vector<char>(k_, 0));
  std::vector<char> drains_out(servers, 0);  // server s can complete a job that leaves
  for (std::size_t s = 0; s < servers; ++s) {
    for (std::size_t j = 0; j < k_; ++j) {
      if (spec_.servers[s].mu[j] <= 0) continue;
      double stay = 0;
      for (std::size_t k = 0; k < k_; ++k) {
        stay += spec_.classes[j].route[k];
        if (spec_.classes[j].route[k] > 0) feeds[s][k] = 1;
      }
      if (stay < 1) drains_out[s] = 1;
    }
  }
  std::size_t arrival_classes = 0, exit_servers = 0;
  for (std::size_t s = 0; s < servers; ++s) exit_servers += drains_out[s];
  for (std::size_t k = 0; k < k_; ++k) {
    const bool arrives = spec_.classes[k].lambda > 0;
    arrival_classes += arrives;
    std::size_t feeding = 0, serving = 0;
    for (std::size_t s = 0; s < servers; ++s) {
      feeding += feeds[s][k];
      serving += spec_.servers[s].mu[k] > 0;
    }
    if (spec_.time == TimeModel::kUniformized) {
      // One event per step: an arrival, or one service that moves one job.
      b.up[k] = arrives || feeding ? 1.0 : 0.0;
      b.down[k] = serving ? 1.0 : 0.0;
    } else {
      // Each server serves one class per slot and completes at most one job of it.
      b.up[k] = static_cast<double>(arrives) + static_cast<double>(feeding);
      b.down[k] = static_cast<double>(serving);
    }
  }
  if (spec_.time == TimeModel::kUniformized) {
    b.total_up = arrival_classes ? 1.0 : 0.0;
    b.total_down = exit_servers ? 1.0 : 0.0;
  } else {
    b.total_up = static_cast<double>(arrival_classes);
    b.total_down = static_cast<double>(exit_servers);
  }
  return b;
}

namespace {

// C(n + m, m): the vectors of m counts, each >= 0, summing to at most n.
double compositions(double n, double m) {
  double out = 1;
  for (double i = 1; i <= m; ++i) out *= (n + i) / i;
  return out;
}

}  // namespace

std::optional<double> Network::reachable_states(std::int64_t steps) const {
  if (cap_ > 0 || steps < 0) return std::nullopt;
  const double h = static_cast<double>(steps);
  // Where a served job of class k can go: each next class with route probability > 0, and out.
  std::vector<double> targets(k_, 0.0);
  std::size_t arrival_classes = 0;
  for (std::size_t k = 0; k < k_; ++k) {
    double stay = 0;
    for (double p : spec_.classes[k].route) {
      targets[k] += p > 0;
      stay += p;
    }
    targets[k] += stay < 1;
    arrival_classes += spec_.classes[k].lambda > 0;
  }
  if (spec_.time == TimeModel::kUniformized) {
    // One event per step: count the kinds of move, any server's token on class k alike.
    double kinds = static_cast<double>(arrival_classes);
    for (std::size_t k = 0; k < k_; ++k) {
      bool served = false;
      for (const auto& sv : spec_.servers) served |= sv.mu[k] > 0;
      if (served) kinds += targets[k];
    }
    return compositions(h, kinds);
  }
  // Slotted: each arrival class receives 0..h jobs; each server makes at most h moves over its
  // kinds (class served, where the job went).
  double bound = std::pow(h + 1, static_cast<double>(arrival_classes));
  for (std::size_t s = 0; s < spec_.num_servers(); ++s) {
    double kinds = 0;
    for (int k : servable_[s]) kinds += targets[static_cast<std::size_t>(k)];
    bound *= compositions(h, kinds);
  }
  return bound;
}

std::optional<double> Network::increment_bound() const {
  if (spec_.time == TimeModel::kUniformized) return 1.0;
  // One arrival plus at most one routed job from each server per slot.
  return 1.0 + static_cast<double>(spec_.num_servers());
}

std::vector<double> Network::initial_state() const {
  std::vector<double> x;
  for (const auto& c : spec_.classes) x.push_back(c.init);
  return x;
}

bool Network::valid_state(State s) const {
  if (s.size() != k_) return false;
  for (double x : s) {
    if (!std::isfinite(x) || x < 0 || x != std::floor(x)) return false;
    if (cap_ > 0 && x > static_cast<double>(cap_)) return false;
  }
  return true;
}

}  // namespace stablerl
