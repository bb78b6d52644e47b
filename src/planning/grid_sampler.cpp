#include "grid_sampler.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/planning/grid_oracle.hpp"

namespace stablerl::detail {
GridSampler::GridSampler(const Model& model, std::size_t width, double eps, bool counts)
    : model_(model),
      dim_(model.dim()),
      width_(width),
      eps_(eps),
      counts_(counts),
      integer_grid_(model.integer_states() && eps == 1.0) {
  states_.resize(width_ * dim_);
  rewards_.resize(width_);
  keys_.resize(width_ * dim_);
  if (counts_ && MultinomialCounts::tabulates(width_)) {
    multinomial_.emplace(static_cast<std::uint32_t>(width_));
  }
}

void GridSampler::draw(State from, std::size_t a, Rng& rng, GridDraw& out) {
  out.keys.clear();
  out.counts.clear();
  out.overflow.clear();
  if (counts_) {
    draw_counts(from, a, rng, out);
  } else {
    draw_samples(from, a, rng, out);
  }
}

void GridSampler::draw_samples(State from, std::size_t a, Rng& rng, GridDraw& out) {
  model_.sample(from, a, width_, rng, states_, rewards_);
  double reward = 0;
  for (double r : rewards_) reward += r;
  out.reward = reward / static_cast<double>(width_);
  if (integer_grid_) {
    // Integer states on the unit grid are their own keys: floor(x + 1/2) = x.
    for (std::size_t i = 0; i < width_ * dim_; ++i) {
      const double x = states_[i];
      if (!(std::fabs(x) < 0x1.0p62)) snap_to_grid(State(&x, 1), 1.0, &keys_[i]);  // throws
      keys_[i] = static_cast<std::int64_t>(x);
    }
  } else {
    for (std::size_t i = 0; i < width_; ++i) {
      snap_to_grid(State(states_.data() + i * dim_, dim_), eps_, keys_.data() + i * dim_);
    }
  }
  // Distinct keys of this batch through a small direct-mapped cache keyed by a cheap
  // fingerprint (a wrapping linear form of the coordinates), confirmed on the full key. Integer
  // models have a handful of outcomes per batch, so almost every sample is a cache hit; a slot
  // taken by another key makes the sample an overflow entry of its own, merged when linked.
  ++batch_;
  for (std::size_t i = 0; i < width_; ++i) {
    const std::int64_t* key = keys_.data() + i * dim_;
    std::uint64_t fp = 0;
    for (std::size_t c = 0; c < dim_; ++c) {
      fp = fp * 0x9e3779b97f4a7c15ULL + static_cast<std::uint64_t>(key[c]);
    }
    Slot& slot = cache_[fp & (kCacheSlots - 1)];
    const bool taken = slot.batch == batch_;
    if (taken && slot.fp == fp && keys_equal(key, out.keys.data() + slot.entry * dim_, dim_)) {
      ++out.counts[slot.entry];
      continue;
    }
    if (!taken) slot = {batch_, fp, out.size()};
    out.keys.insert(out.keys.end(), key, key + dim_);
    out.counts.push_back(1);
    out.overflow.push_back(taken ? 1 : 0);
  }
}

void GridSampler::draw_counts(State from, std::size_t a, Rng& rng, GridDraw& out) {
  model_.transitions(from, a, transitions_);
  const std::size_t n = transitions_.size();
  hits_.assign(n, 0);
  // The outcomes up to the last with mass, how many have mass, the first value that is not a
  // probability.
  std::size_t last = 0, positive = 0, bad = n;
  for (std::size_t j = 0; j < n; ++j) {
    const double p = transitions_.prob[j];
    if (!(std::isfinite(p) && p >= 0) && bad == n) bad = j;
    if (p > 0) {
      last = j + 1;
      ++positive;
    }
  }
  if (last == 0) {
    throw Error("transitions", model_.name(), "a next-state distribution with positive mass");
  }
  if (bad < n) {
    throw Error("transitions",
                model_.name() + " probability " + format_double(transitions_.prob[bad]),
                "finite probabilities >= 0");
  }
  if (multinomial_ && multinomial_->worthwhile(positive, n)) {
    // One uniform per outcome (a chain of tabulated binomials) instead of one per sample.
    multinomial_->draw(transitions_.prob, rng, hits_.data());
  } else {
    draw_each(rng, last);
  }
  out.reward = transitions_.reward;
  for (std::size_t j = 0; j < n; ++j) {
    if (!hits_[j]) continue;
    out.keys.resize(out.keys.size() + dim_);
    std::int64_t* key = out.keys.data() + out.keys.size() - dim_;
    const double* x = transitions_.states.data() + j * dim_;
    if (integer_grid_) {
      // Integer states on the unit grid are their own keys, as on the sample path.
      for (std::size_t i = 0; i < dim_; ++i) {
        if (!(std::fabs(x[i]) < 0x1.0p62)) snap_to_grid(State(x + i, 1), 1.0, key + i);  // throws
        key[i] = static_cast<std::int64_t>(x[i]);
      }
    } else {
      snap_to_grid(State(x, dim_), eps_, key);
    }
    out.counts.push_back(hits_[j]);
    out.overflow.push_back(0);
  }
}

void GridSampler::draw_each(Rng& rng, std::size_t last) {
  // Inverse CDF; a uniform above the last running sum (rounding) goes to the last outcome with
  // positive probability.
  cumulative_.resize(transitions_.size());
  double acc = 0;
  for (std::size_t j = 0; j < cumulative_.size(); ++j) cumulative_[j] = acc += transitions_.prob[j];
  // The outcome of a uniform is the number of running sums at or below it (at most last - 1),
  // counted without a branch: an unpredictable branch per sample cost more than the draw, and
  // so did a Walker alias table (its two dependent loads), measured on two_queue.
  const double* cum = cumulative_.data();
  const std::size_t bounds = last - 1;
  if (bounds <= 16) {
    for (std::size_t i = 0; i < width_; ++i) {
      const double u = rng.uniform();
      std::size_t j = 0;
      for (std::size_t k = 0; k < bounds; ++k) j += static_cast<std::size_t>(u >= cum[k]);
      ++hits_[j];
    }
  } else {
    for (std::size_t i = 0; i < width_; ++i) {
      const double u = rng.uniform();
      ++hits_[static_cast<std::size_t>(std::upper_bound(cum, cum + bounds, u) - cum)];
    }
  }
}

}  // namespace stablerl::detail
