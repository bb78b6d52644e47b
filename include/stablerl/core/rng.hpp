#pragma once
// Random streams. The generator is PCG64 (pcg-cpp's setseq_xsl_rr_128_64: 128-bit LCG state, a
// selectable stream, 64-bit XSL-RR output; O'Neill 2014), written out here so that its state
// can be stepped several outputs at a time (RngBlock); its outputs are pcg-cpp's bit for bit
// (tested against pcg64 itself). Every stream is derived from a key (seed, replication, step,
// task) by a SplitMix64 hash into both the 128-bit state and the 128-bit stream selector, so
// the random numbers a replication sees at a step depend only on that key: results are
// identical whatever the number of threads or the order of work.
//
// Variates are built from raw bits (a 53-bit uniform, Lemire's bounded integers), never from
// std::*_distribution, whose outputs differ between standard libraries.

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>

namespace stablerl {

/// What a stream is used for; part of the key so that the uses of one step never overlap.
enum class Task : std::uint64_t {
  kEnvironment = 1,  ///< the real system's transition at a step
  kPlanning = 2,     ///< the oracle's generative-model samples at a step
  kAction = 3,       ///< sampling the action from the policy's distribution
  kTest = 100,       ///< free for tests and benchmarks
};

namespace detail {

using u128 = __uint128_t;

/// PCG64's LCG multiplier (pcg-cpp's default_multiplier for 128 bits).
inline constexpr u128 kPcgMultiplier =
    (static_cast<u128>(2549297995355413924ULL) << 64) | 4865540595714422341ULL;

/// PCG's XSL-RR output: the state's halves xor-ed, rotated right by its top six bits.
inline std::uint64_t pcg_output(u128 state) {
  return std::rotr(static_cast<std::uint64_t>(state ^ (state >> 64)),
                   static_cast<int>(state >> 122));
}

}  // namespace detail

/// SplitMix64 finaliser: a bijective 64-bit mixer (Steele, Lea, Flood 2014).
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

template <std::size_t N>
class RngBlock;

/// The first two parts of a stream key (seed, replication) hashed once, for the many streams
/// that share them (a planner keying one stream per node and action hashes the node once).
class RngPrefix {
 public:
  RngPrefix(std::uint64_t seed, std::uint64_t replication)
      : h_(splitmix64(splitmix64(seed) ^ splitmix64(replication + 0x632be59bd9b4e019ULL))) {}

 private:
  friend class Rng;
  std::uint64_t h_;
};

/// One independent random stream.
class Rng {
 public:
  /// The stream for key (seed, replication, step, task).
  explicit Rng(std::uint64_t seed, std::uint64_t replication = 0, std::uint64_t step = 0,
               Task task = Task::kTest)
      : Rng(RngPrefix(seed, replication), step, task) {}
  /// The stream for key (seed, replication, step, task), the prefix's seed and replication:
  /// the same stream bit for bit.
  Rng(const RngPrefix& prefix, std::uint64_t step, Task task);

  /// 64 uniformly random bits.
  std::uint64_t next_u64() {
    state_ = state_ * detail::kPcgMultiplier + increment_;
    return detail::pcg_output(state_);
  }
  /// Uniform on [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  /// True with probability p (exactly p for every p that is a multiple of 2^-53).
  bool bernoulli(double p) { return uniform() < p; }
  /// bernoulli(p) for a precomputed bernoulli_threshold(p): the same outcome from the same
  /// bits, with an integer compare instead of a conversion to double.
  bool bernoulli_below(std::uint64_t threshold) { return (next_u64() >> 11) < threshold; }
  /// Uniform integer in [0, n), n >= 1, unbiased (Lemire 2019).
  std::uint64_t below(std::uint64_t n);

 private:
  template <std::size_t N>
  friend class RngBlock;

  detail::u128 state_;
  detail::u128 increment_;  // odd: the stream selector shifted left, plus one
};

/// A copy of an Rng that draws its next N outputs at once, the same bits as N calls of
/// next_u64 in order. Each of the N states is an affine function of the state before the
/// block (s_k = a^k s + c (1 + a + ... + a^(k-1))), so the N multiplies are independent: one
/// output no longer waits on the one before, and a loop that consumes N outputs per item runs
/// at the multiplier's throughput instead of its latency (about 1.6x on this machine for N = 3).
/// Use it in a hot loop over a local copy, then store() the state back.
template <std::size_t N>
class RngBlock {
  static_assert(N >= 1 && N <= 16, "a block of 1 to 16 outputs");

 public:
  explicit RngBlock(const Rng& rng) : state_(rng.state_) {
    for (std::size_t k = 0; k < N; ++k) plus_[k] = rng.increment_ * kSums[k];
  }
  /// The next N outputs, in stream order.
  std::array<std::uint64_t, N> next() {
    std::array<std::uint64_t, N> out;
    for (std::size_t k = 0; k < N; ++k) {
      out[k] = detail::pcg_output(state_ * kPowers[k] + plus_[k]);
    }
    state_ = state_ * kPowers[N - 1] + plus_[N - 1];
    return out;
  }
  /// Hands the stream back to rng, advanced by the outputs drawn here.
  void store(Rng& rng) const { rng.state_ = state_; }

 private:
  // kPowers[k] = a^(k+1), kSums[k] = 1 + a + ... + a^k (mod 2^128).
  static constexpr std::array<detail::u128, N> kPowers = [] {
    std::array<detail::u128, N> p{};
    detail::u128 x = 1;
    for (std::size_t k = 0; k < N; ++k) p[k] = x *= detail::kPcgMultiplier;
    return p;
  }();
  static constexpr std::array<detail::u128, N> kSums = [] {
    std::array<detail::u128, N> s{};
    detail::u128 sum = 0, x = 1;
    for (std::size_t k = 0; k < N; ++k) {
      sum += x;
      s[k] = sum;
      x *= detail::kPcgMultiplier;
    }
    return s;
  }();

  detail::u128 state_;
  std::array<detail::u128, N> plus_;
};

/// ceil(p 2^53): uniform() < p exactly when the 53 drawn bits are below it (p in [0, 1]).
std::uint64_t bernoulli_threshold(double p);

}  // namespace stablerl
