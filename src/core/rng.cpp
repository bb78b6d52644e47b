#include "stablerl/core/rng.hpp"

#include <cmath>

namespace stablerl {

std::uint64_t bernoulli_threshold(double p) {
  if (!(p > 0)) return 0;
  if (p >= 1) return std::uint64_t{1} << 53;
  return static_cast<std::uint64_t>(std::ceil(p * 0x1.0p53));  // p 2^53 is exact in a double
}

Rng::Rng(const RngPrefix& prefix, std::uint64_t step, Task task) {
  // Four words from the key, each depending on all four key parts: chaining the bijective mixer
  // makes distinct keys give distinct (state, stream) pairs except with negligible probability.
  // The chain's first two links (seed, replication) are the prefix's.
  std::uint64_t h = prefix.h_;
  h = splitmix64(h ^ splitmix64(step + 0x85157af5ULL));
  h = splitmix64(h ^ splitmix64(static_cast<std::uint64_t>(task) + 0x1ed5a1a7ULL));
  const std::uint64_t w0 = splitmix64(h ^ 1), w1 = splitmix64(h ^ 2), w2 = splitmix64(h ^ 3),
                      w3 = splitmix64(h ^ 4);
  const detail::u128 state = (static_cast<detail::u128>(w0) << 64) | w1;
  const detail::u128 stream = (static_cast<detail::u128>(w2) << 64) | w3;
  // pcg64(state, stream): the increment is the stream shifted in with a low bit of one, and
  // the first state one step past state + increment.
  increment_ = (stream << 1) | 1;
  state_ = (state + increment_) * detail::kPcgMultiplier + increment_;
}

std::uint64_t Rng::below(std::uint64_t n) {
  // Lemire's multiply-and-reject: unbiased, one 128-bit product in the common case.
  std::uint64_t x = next_u64();
  detail::u128 m = static_cast<detail::u128>(x) * n;
  std::uint64_t low = static_cast<std::uint64_t>(m);
  if (low < n) {
    std::uint64_t threshold = (0 - n) % n;
    while (low < threshold) {
      x = next_u64();
      m = static_cast<detail::u128>(x) * n;
      low = static_cast<std::uint64_t>(m);
    }
  }
  return static_cast<std::uint64_t>(m >> 64);
}

}  // namespace stablerl
