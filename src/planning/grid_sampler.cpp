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
  if (counts_) outcomes_.emplace(model, width_);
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
  outcomes_->draw(from, a, rng, transitions_, hits_);
  const std::size_t n = transitions_.size();
  out.reward = transitions_.reward;
  // Sized once for every outcome and cut to those drawn: no growth check per entry.
  out.keys.resize(n * dim_);
  out.counts.resize(n);
  std::size_t e = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (!hits_[j]) continue;
    std::int64_t* key = out.keys.data() + e * dim_;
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
    out.counts[e++] = hits_[j];
  }
  out.keys.resize(e * dim_);
  out.counts.resize(e);
  out.overflow.assign(e, 0);
}

}  // namespace stablerl::detail
