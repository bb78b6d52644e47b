#include "stablerl/models/single_server.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <numeric>

#include "branch_free.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/inverse_cdf.hpp"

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
  // At most this many outcomes over all actions are kept (24 bytes each): up to 10 queues;
  // more enumerate their outcomes per call.
  constexpr std::size_t kMaxTabulated = std::size_t{1} << 15;
  if (has_transitions() && k_ * (std::size_t{2} << k_) <= kMaxTabulated) {
    outcomes_.resize(k_);
    outcome_prob_.resize(k_);
    outcome_arrivals_.resize(k_);
    outcome_completes_.resize(k_);
    for (std::size_t a = 0; a < k_; ++a) {
      for_each_slot_outcome(a, [&](const SlotOutcome& e) {
        outcomes_[a].push_back(e);
        outcome_prob_[a].push_back(e.prob);
        for (std::size_t k = 0; k < k_; ++k) {
          outcome_arrivals_[a].push_back(static_cast<double>((e.arrivals >> k) & 1));
        }
        outcome_completes_[a].push_back(e.completes ? 1.0 : 0.0);
      });
    }
    if (k_ <= 4) {
      // sample_one_uniform's tables: the running sums accumulated as the default
      // Model::sample_one_uniform accumulates them (so both pick the same outcome for every
      // uniform), padded with 2 to the 2^(K+1) - 1 sums of the most outcomes, and their guide.
      // The pick never passes the last real outcome, so the arrivals and completions above
      // serve as they are.
      const std::size_t most = std::size_t{2} << k_;
      picks_.resize(k_);
      for (std::size_t a = 0; a < k_; ++a) {
        OutcomePick& t = picks_[a];
        t.sums.assign(most - 1, 2.0);
        double acc = 0;
        const std::size_t n = outcome_prob_[a].size();
        for (std::size_t j = 0; j + 1 < n; ++j) t.sums[j] = acc += outcome_prob_[a][j];
        t.guide.resize(std::size_t{1} << kGuideBits);
        build_guide(t.sums.data(), n, t.guide.data());
      }
    }
  }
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

namespace {

using detail::one_if_less;

// One next-state coordinate q' of queue k, for sample_fixed, sample_one_fixed and the values of
// their outcomes: service first, q - completes [q_a > 0] then the arrival if the queue has room;
// arrivals first, the arrival if there is room, then the completion if the queue holds a job.
template <bool ServiceFirst>
double moved(double q, double completes, double busy, double served, double arrives, double room,
             double cap) {
  if constexpr (ServiceFirst) {
    const double x = q - completes * busy * served;
    return x + arrives * one_if_less(x, cap);
  } else {
    const double x = q + arrives * room;
    return x - completes * served * one_if_less(0, x);
  }
}

// One batch of samples of (s, a) for a fixed number K of queues, bit-identical to the general
// loop in SingleServer::sample: the same uniforms in the same order (the service, then one per
// queue) and the same double operations on every coordinate. What changes is what the compiler
// is left to do. The generator is a local block copy that steps a sample's K + 1 outputs at once
// (independent multiplies instead of a chain of them), and each Bernoulli outcome compares its
// 53 bits with the threshold as doubles (integers up to 2^53, exact in a double, so the outcome
// is bernoulli_below's): that leaves the integer registers to the generator, whose state then
// stays in registers over the batch (spilled, every draw waits on a store and a load). The
// served queue is picked by a 0/1 factor instead of an index (x - 0 * y is x), so nothing is
// copied or branched on per sample.
template <std::size_t K, bool ServiceFirst>
void sample_fixed(const double* s, std::size_t a, std::size_t n, Rng& rng, double* next, double cap,
                  std::uint64_t mu_bits, const std::uint64_t* lambda_bits) {
  std::array<double, K> q, served, room, lambda;
  for (std::size_t k = 0; k < K; ++k) {
    q[k] = s[k];
    served[k] = static_cast<double>(k == a);
    room[k] = static_cast<double>(q[k] < cap);
    lambda[k] = static_cast<double>(lambda_bits[k]);
  }
  const double mu = static_cast<double>(mu_bits);
  const double busy = static_cast<double>(q[a] > 0);
  RngBlock<K + 1> g(rng);  // a sample's K + 1 outputs at once
  const auto below = [](std::uint64_t bits, double threshold) {
    return one_if_less(static_cast<double>(static_cast<std::int64_t>(bits >> 11)), threshold);
  };
  for (double* out = next; out != next + n * K; out += K) {
    const std::array<std::uint64_t, K + 1> bits = g.next();
    const double completes = below(bits[0], mu);
    for (std::size_t k = 0; k < K; ++k) {
      const double arrives = below(bits[k + 1], lambda[k]);
      out[k] = moved<ServiceFirst>(q[k], completes, busy, served[k], arrives, room[k], cap);
    }
  }
  g.store(rng);
}

template <std::size_t K>
void sample_fixed(const double* s, std::size_t a, std::size_t n, Rng& rng, double* next, double cap,
                  bool service_first, std::uint64_t mu_a, const std::uint64_t* lambda_bits) {
  if (service_first) {
    sample_fixed<K, true>(s, a, n, rng, next, cap, mu_a, lambda_bits);
  } else {
    sample_fixed<K, false>(s, a, n, rng, next, cap, mu_a, lambda_bits);
  }
}

// queue_reward for n states of K queues: the weighted sum in the same order (0 + c_0 q_0 +
// c_1 q_1 + ...), then the same 1 / (1 + w) or -w, so each value is queue_reward's bit for bit.
template <std::size_t K>
void rewards_fixed(const double* states, std::size_t n, const double* cost, bool bounded,
                   double* out) {
  std::array<double, K> c;
  for (std::size_t k = 0; k < K; ++k) c[k] = cost[k];
  for (std::size_t i = 0; i < n; ++i) {
    const double* x = states + i * K;
    double weighted = 0;
    for (std::size_t k = 0; k < K; ++k) weighted += c[k] * x[k];
    out[i] = bounded ? 1.0 / (1.0 + weighted) : -weighted;
  }
}

// sample_fixed's next states from one uniform per sample: the outcome picked by inverse CDF
// over the action's running sums, its arrivals and completion looked up instead of drawn; the
// same double operations as sample_fixed, so a next state is that outcome's transitions()
// state (integers, exact in a double). The pick is guided_pick (stablerl/core/inverse_cdf.hpp)
// over the sums padded to the 2^(K+1) - 1 of the most outcomes K queues have: a guide-table
// lookup, and in the few cells that straddle a sum a branch-free binary search, the index of
// Model::sample_one_uniform's pick either way.
template <std::size_t K, bool ServiceFirst>
void sample_one_fixed(const double* s, std::size_t a, std::size_t n, Rng& rng, double* next,
                      double cap, const double* sums, const std::uint8_t* guide,
                      const double* arrivals, const double* completions) {
  constexpr std::size_t kMost = std::size_t{2} << K;
  std::array<double, K> q, served, room;
  for (std::size_t k = 0; k < K; ++k) {
    q[k] = s[k];
    served[k] = static_cast<double>(k == a);
    room[k] = static_cast<double>(q[k] < cap);
  }
  const double busy = static_cast<double>(q[a] > 0);
  const auto write = [&](std::uint64_t bits, double* out) {
    const std::size_t j = guided_pick<kMost>(bits, guide, sums);
    const double completes = completions[j];
    const double* arrives = arrivals + j * K;
    for (std::size_t k = 0; k < K; ++k) {
      out[k] = moved<ServiceFirst>(q[k], completes, busy, served[k], arrives[k], room[k], cap);
    }
  };
  // Four outputs at a time (independent multiplies), the same bits as one by one.
  RngBlock<4> g(rng);
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const std::array<std::uint64_t, 4> bits = g.next();
    for (std::size_t m = 0; m < 4; ++m) write(bits[m], next + (i + m) * K);
  }
  g.store(rng);
  for (; i < n; ++i) write(rng.next_u64(), next + i * K);
}

template <std::size_t K>
void sample_one_fixed(const double* s, std::size_t a, std::size_t n, Rng& rng, double* next,
                      double cap, bool service_first, const double* sums, const std::uint8_t* guide,
                      const double* arrivals, const double* completions) {
  if (service_first) {
    sample_one_fixed<K, true>(s, a, n, rng, next, cap, sums, guide, arrivals, completions);
  } else {
    sample_one_fixed<K, false>(s, a, n, rng, next, cap, sums, guide, arrivals, completions);
  }
}

// The values of the 2^(K+1) next states of (s, a) under sample_fixed's draws, indexed by their
// pattern (bit 0 the service completes, bit k + 1 an arrival to queue k): the states sample_fixed
// writes, valued as rewards_fixed values them.
template <std::size_t K, bool ServiceFirst>
void pattern_values(const double* s, std::size_t a, double cap, const double* cost, bool bounded,
                    double* value) {
  constexpr std::size_t kPatterns = std::size_t{2} << K;
  const double busy = static_cast<double>(s[a] > 0);
  std::array<double, kPatterns * K> states;
  for (std::size_t p = 0; p < kPatterns; ++p) {
    const double completes = static_cast<double>(p & 1);
    for (std::size_t k = 0; k < K; ++k) {
      states[p * K + k] = moved<ServiceFirst>(s[k], completes, busy, static_cast<double>(k == a),
                                              static_cast<double>((p >> (k + 1)) & 1),
                                              static_cast<double>(s[k] < cap), cap);
    }
  }
  rewards_fixed<K>(states.data(), kPatterns, cost, bounded, value);
}

// The sum, in draw order, of the values of n of sample_fixed's draws, each read as its pattern
// (the same K + 1 outputs a sample, the same Bernoulli outcomes).
template <std::size_t K>
double pattern_sum(std::size_t n, Rng& rng, std::uint64_t mu_bits, const std::uint64_t* lambda_bits,
                   const double* value) {
  std::array<std::uint64_t, K> lambda;
  std::copy_n(lambda_bits, K, lambda.begin());
  RngBlock<K + 1> g(rng);
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::array<std::uint64_t, K + 1> bits = g.next();
    // x < t for x, t below 2^53 is the sign bit of x - t: no flag to move into a register.
    std::uint64_t p = ((bits[0] >> 11) - mu_bits) >> 63;
    for (std::size_t k = 0; k < K; ++k) p |= (((bits[k + 1] >> 11) - lambda[k]) >> 63) << (k + 1);
    sum += value[p];
  }
  g.store(rng);
  return sum;
}

// The values of (s, a)'s outcomes under sample_one_fixed's draws: outcome j's state as
// sample_one_fixed writes it, valued as rewards_fixed values it. Entries from `outcomes` to
// 2^(K+1) are left as they are (never picked).
template <std::size_t K, bool ServiceFirst>
void outcome_values(const double* s, std::size_t a, double cap, const double* arrivals,
                    const double* completions, std::size_t outcomes, const double* cost,
                    bool bounded, double* value) {
  const double busy = static_cast<double>(s[a] > 0);
  for (std::size_t j = 0; j < outcomes; ++j) {
    double weighted = 0;
    for (std::size_t k = 0; k < K; ++k) {
      weighted +=
          cost[k] * moved<ServiceFirst>(s[k], completions[j], busy, static_cast<double>(k == a),
                                        arrivals[j * K + k], static_cast<double>(s[k] < cap), cap);
    }
    value[j] = bounded ? 1.0 / (1.0 + weighted) : -weighted;
  }
}

// The sum, in draw order, of the values of n of sample_one_fixed's draws (the same outputs, in
// blocks of four, the same picks).
template <std::size_t Most>
double pick_sum(std::size_t n, Rng& rng, const double* sums, const std::uint8_t* guide,
                const double* value) {
  RngBlock<4> g(rng);
  double sum = 0;
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    const std::array<std::uint64_t, 4> bits = g.next();
    for (std::size_t m = 0; m < 4; ++m) sum += value[guided_pick<Most>(bits[m], guide, sums)];
  }
  g.store(rng);
  for (; i < n; ++i) sum += value[guided_pick<Most>(rng.next_u64(), guide, sums)];
  return sum;
}

}  // namespace

void SingleServer::next_values(State s, std::size_t a, bool one_uniform, double* value) const {
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool first = p_.slot_order == SlotOrder::kServiceFirst;
  const bool bounded = p_.reward == RewardKind::kBounded;
  const double *c = cost_.data(), *q = s.data();
  if (!one_uniform) {
    switch (k_ * 2 + (first ? 1 : 0)) {
      case 2:
        return pattern_values<1, false>(q, a, cap, c, bounded, value);
      case 3:
        return pattern_values<1, true>(q, a, cap, c, bounded, value);
      case 4:
        return pattern_values<2, false>(q, a, cap, c, bounded, value);
      case 5:
        return pattern_values<2, true>(q, a, cap, c, bounded, value);
      case 6:
        return pattern_values<3, false>(q, a, cap, c, bounded, value);
      default:
        return pattern_values<3, true>(q, a, cap, c, bounded, value);
    }
  }
  const double *arr = outcome_arrivals_[a].data(), *done = outcome_completes_[a].data();
  const std::size_t m = outcome_prob_[a].size();
  switch (k_ * 2 + (first ? 1 : 0)) {
    case 2:
      return outcome_values<1, false>(q, a, cap, arr, done, m, c, bounded, value);
    case 3:
      return outcome_values<1, true>(q, a, cap, arr, done, m, c, bounded, value);
    case 4:
      return outcome_values<2, false>(q, a, cap, arr, done, m, c, bounded, value);
    case 5:
      return outcome_values<2, true>(q, a, cap, arr, done, m, c, bounded, value);
    case 6:
      return outcome_values<3, false>(q, a, cap, arr, done, m, c, bounded, value);
    case 7:
      return outcome_values<3, true>(q, a, cap, arr, done, m, c, bounded, value);
    case 8:
      return outcome_values<4, false>(q, a, cap, arr, done, m, c, bounded, value);
    default:
      return outcome_values<4, true>(q, a, cap, arr, done, m, c, bounded, value);
  }
}

SampleSums SingleServer::sample_value_sums(State s, std::size_t a, std::size_t n, Rng& rng,
                                           bool one_uniform, const SampleWork& work) const {
  if (one_uniform ? picks_.empty() : k_ > 3) {
    return Model::sample_value_sums(s, a, n, rng, one_uniform, work);
  }
  SampleSums sums;
  sums.reward = SampleSums::repeated(reward(s, a), n);
  // The values of (s, a)'s outcomes: from the memo where it holds them, else formed (there).
  static_assert(ValueMemo::kMaxDim >= 4 && ValueMemo::kMaxValues >= (std::size_t{2} << 4));
  const std::uint64_t tag = a * 2 + (one_uniform ? 1 : 0);
  const double* value = work.memo ? work.memo->find(s, tag) : nullptr;
  std::array<double, ValueMemo::kMaxValues> local;  // not cleared: only formed entries are read
  if (!value) {
    double* out = work.memo ? work.memo->claim(s, tag) : local.data();
    next_values(s, a, one_uniform, out);
    value = out;
  }
  if (!one_uniform) {
    const std::uint64_t mu = mu_bits_[a];
    const std::uint64_t* l = lambda_bits_.data();
    switch (k_) {
      case 1:
        sums.value = pattern_sum<1>(n, rng, mu, l, value);
        break;
      case 2:
        sums.value = pattern_sum<2>(n, rng, mu, l, value);
        break;
      default:
        sums.value = pattern_sum<3>(n, rng, mu, l, value);
        break;
    }
    return sums;
  }
  const double* sum = picks_[a].sums.data();
  const std::uint8_t* guide = picks_[a].guide.data();
  switch (k_) {
    case 1:
      sums.value = pick_sum<4>(n, rng, sum, guide, value);
      break;
    case 2:
      sums.value = pick_sum<8>(n, rng, sum, guide, value);
      break;
    case 3:
      sums.value = pick_sum<16>(n, rng, sum, guide, value);
      break;
    default:
      sums.value = pick_sum<32>(n, rng, sum, guide, value);
      break;
  }
  return sums;
}

void SingleServer::sample_one_uniform(State s, std::size_t a, std::size_t n, Rng& rng,
                                      std::span<double> next, std::span<double> rewards,
                                      Transitions& scratch) const {
  if (picks_.empty()) {
    Model::sample_one_uniform(s, a, n, rng, next, rewards, scratch);
    return;
  }
  const double r = reward(s, a);
  std::fill(rewards.begin(), rewards.begin() + static_cast<std::ptrdiff_t>(n), r);
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
  const double* sums = picks_[a].sums.data();
  const std::uint8_t* guide = picks_[a].guide.data();
  const double *arrivals = outcome_arrivals_[a].data(), *done = outcome_completes_[a].data();
  switch (k_) {
    case 1:
      return sample_one_fixed<1>(s.data(), a, n, rng, next.data(), cap, service_first, sums, guide,
                                 arrivals, done);
    case 2:
      return sample_one_fixed<2>(s.data(), a, n, rng, next.data(), cap, service_first, sums, guide,
                                 arrivals, done);
    case 3:
      return sample_one_fixed<3>(s.data(), a, n, rng, next.data(), cap, service_first, sums, guide,
                                 arrivals, done);
    default:
      return sample_one_fixed<4>(s.data(), a, n, rng, next.data(), cap, service_first, sums, guide,
                                 arrivals, done);
  }
}

void SingleServer::max_rewards(std::span<const double> states, std::size_t n,
                               std::span<double> out) const {
  const bool bounded = p_.reward == RewardKind::kBounded;
  switch (k_) {
    case 1:
      return rewards_fixed<1>(states.data(), n, cost_.data(), bounded, out.data());
    case 2:
      return rewards_fixed<2>(states.data(), n, cost_.data(), bounded, out.data());
    case 3:
      return rewards_fixed<3>(states.data(), n, cost_.data(), bounded, out.data());
    case 4:
      return rewards_fixed<4>(states.data(), n, cost_.data(), bounded, out.data());
    default:
      for (std::size_t i = 0; i < n; ++i) out[i] = reward(states.subspan(i * k_, k_), 0);
  }
}

void SingleServer::sample(State s, std::size_t a, std::size_t n, Rng& rng, std::span<double> next,
                          std::span<double> rewards) const {
  const double r = reward(s, a);
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
  const std::uint64_t mu_a = mu_bits_[a];
  const std::uint64_t* lambda = lambda_bits_.data();
  // The rewards first: the fixed-size loops below then use every register for the draws.
  std::fill(rewards.begin(), rewards.begin() + static_cast<std::ptrdiff_t>(n), r);
  switch (k_) {
    case 1:
      return sample_fixed<1>(s.data(), a, n, rng, next.data(), cap, service_first, mu_a, lambda);
    case 2:
      return sample_fixed<2>(s.data(), a, n, rng, next.data(), cap, service_first, mu_a, lambda);
    case 3:
      return sample_fixed<3>(s.data(), a, n, rng, next.data(), cap, service_first, mu_a, lambda);
    case 4:
      return sample_fixed<4>(s.data(), a, n, rng, next.data(), cap, service_first, mu_a, lambda);
    default:
      break;
  }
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
  }
}

template <class F>
void SingleServer::for_each_slot_outcome(std::size_t a, F&& f) const {
  // No completion, then a completion, each with every arrival pattern, the outcomes of
  // positive probability in that order.
  for (int completes = 0; completes <= 1; ++completes) {
    const double p_service = completes ? p_.mu[a] : 1.0 - p_.mu[a];
    if (p_service == 0.0) continue;
    for (std::uint64_t mask = 0; mask < (std::uint64_t{1} << k_); ++mask) {
      double prob = p_service;
      for (std::size_t k = 0; k < k_; ++k) {
        prob *= (mask >> k) & 1 ? p_.lambda[k] : 1.0 - p_.lambda[k];
      }
      if (prob != 0.0) f(SlotOutcome{prob, mask, completes == 1});
    }
  }
}

void SingleServer::apply_slot_outcome(State s, std::size_t a, const SlotOutcome& e, double* q,
                                      double* lost) const {
  const double cap = p_.buffer > 0 ? static_cast<double>(p_.buffer) : INFINITY;
  const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
  std::copy(s.begin(), s.end(), q);
  if (service_first && e.completes && q[a] > 0) q[a] -= 1;
  for (std::size_t k = 0; k < k_; ++k) {
    if (!((e.arrivals >> k) & 1)) continue;
    if (q[k] < cap) {
      q[k] += 1;
    } else {
      lost[k] += e.prob;
    }
  }
  if (!service_first && e.completes && q[a] > 0) q[a] -= 1;
}

bool SingleServer::transitions(State s, std::size_t a, Transitions& out) const {
  if (!has_transitions()) return false;
  out.reward = reward(s, a);
  out.lost.assign(k_, 0.0);
  // The outcomes' probabilities do not depend on the state: they are tabulated per action
  // (up to 2^15 outcomes, else enumerated here), and the next states written in place (the
  // grid oracle calls this once per (grid state, action) to draw counts).
  if (outcomes_.empty()) {
    out.prob.clear();
    out.states.clear();
    for_each_slot_outcome(a, [&](const SlotOutcome& e) {
      out.states.resize(out.states.size() + k_);
      apply_slot_outcome(s, a, e, out.states.data() + out.states.size() - k_, out.lost.data());
      out.prob.push_back(e.prob);
    });
    return true;
  }
  const std::vector<SlotOutcome>& outcomes = outcomes_[a];
  if (p_.buffer == 0) {
    // No buffer, no loss: s plus the arrivals, less a completion where the served queue holds
    // a job (before the arrivals or after them, by slot order), without a branch; the vanilla
    // and grid oracles call this once per (state, action) to draw counts.
    const std::size_t n = outcomes.size();
    out.prob.assign(outcome_prob_[a].begin(), outcome_prob_[a].end());
    out.states.resize(n * k_);
    const double* arrivals = outcome_arrivals_[a].data();
    const double* completes = outcome_completes_[a].data();
    const double busy = s[a] > 0 ? 1.0 : 0.0;
    const bool service_first = p_.slot_order == SlotOrder::kServiceFirst;
    double* q = out.states.data();
    for (std::size_t o = 0; o < n; ++o, q += k_, arrivals += k_) {
      for (std::size_t k = 0; k < k_; ++k) q[k] = s[k] + arrivals[k];
      const double can = service_first ? busy : static_cast<double>(q[a] > 0);
      q[a] -= completes[o] * can;
    }
    return true;
  }
  out.prob.resize(outcomes.size());
  out.states.resize(outcomes.size() * k_);
  for (std::size_t o = 0; o < outcomes.size(); ++o) {
    apply_slot_outcome(s, a, outcomes[o], out.states.data() + o * k_, out.lost.data());
    out.prob[o] = outcomes[o].prob;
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
