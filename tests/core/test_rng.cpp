#include <gtest/gtest.h>

#include <pcg_random.hpp>

#include <cmath>
#include <set>
#include <vector>

#include "stablerl/core/rng.hpp"

namespace stablerl {
namespace {

TEST(Rng, SameKeySameStreamDifferentKeysDiffer) {
  Rng a(7, 1, 2, Task::kPlanning), b(7, 1, 2, Task::kPlanning);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.next_u64(), b.next_u64());
  std::set<std::uint64_t> firsts;
  for (std::uint64_t seed : {1, 2}) {
    for (std::uint64_t rep : {0, 1}) {
      for (std::uint64_t step : {0, 1}) {
        for (Task task : {Task::kEnvironment, Task::kPlanning, Task::kAction}) {
          firsts.insert(Rng(seed, rep, step, task).next_u64());
        }
      }
    }
  }
  EXPECT_EQ(firsts.size(), 24u);
}

// The key derivation documented in rng.hpp, into pcg-cpp's own pcg64: stablerl's generator is
// written out to be stepped in blocks, and must stay this one bit for bit.
pcg64 reference_generator(std::uint64_t seed, std::uint64_t rep, std::uint64_t step, Task task) {
  std::uint64_t h = splitmix64(seed);
  h = splitmix64(h ^ splitmix64(rep + 0x632be59bd9b4e019ULL));
  h = splitmix64(h ^ splitmix64(step + 0x85157af5ULL));
  h = splitmix64(h ^ splitmix64(static_cast<std::uint64_t>(task) + 0x1ed5a1a7ULL));
  const auto word = [h](std::uint64_t i) { return pcg_extras::pcg128_t{splitmix64(h ^ i)}; };
  return pcg64((word(1) << 64) | word(2), (word(3) << 64) | word(4));
}

TEST(Rng, IsPcgCppsPcg64BitForBit) {
  for (std::uint64_t seed : {0ULL, 1ULL, 0xffffffffffffffffULL}) {
    for (Task task : {Task::kEnvironment, Task::kPlanning, Task::kTest}) {
      Rng rng(seed, seed + 3, 2 * seed, task);
      pcg64 ref = reference_generator(seed, seed + 3, 2 * seed, task);
      for (int i = 0; i < 10000; ++i) ASSERT_EQ(rng.next_u64(), ref()) << seed << " " << i;
    }
  }
}

// A prefix hashed once gives each (step, task) the full key's stream, pcg-cpp's bit for bit.
TEST(Rng, APrefixsStreamsAreTheFullKeysStreams) {
  for (std::uint64_t seed : {0ULL, 5ULL, 0xfedcba9876543210ULL}) {
    for (std::uint64_t rep : {0ULL, 1ULL, 1ULL << 40}) {
      const RngPrefix prefix(seed, rep);
      for (std::uint64_t step : {0ULL, 3ULL, 0xffffffffffffffffULL}) {
        for (Task task : {Task::kEnvironment, Task::kPlanning}) {
          Rng rng(prefix, step, task);
          pcg64 ref = reference_generator(seed, rep, step, task);
          for (int i = 0; i < 100; ++i) ASSERT_EQ(rng.next_u64(), ref()) << seed << " " << rep;
        }
      }
    }
  }
}

// Draws `blocks` blocks of N from a copy of rng, then hands the stream back.
template <std::size_t N>
std::vector<std::uint64_t> drawn_in_blocks(Rng& rng, int blocks) {
  RngBlock<N> block(rng);
  std::vector<std::uint64_t> out;
  for (int b = 0; b < blocks; ++b) {
    for (std::uint64_t x : block.next()) out.push_back(x);
  }
  block.store(rng);
  return out;
}

template <std::size_t N>
void expect_blocks_are_the_stream() {
  Rng serial(11, 2, 5, Task::kPlanning), blocked(11, 2, 5, Task::kPlanning);
  const std::vector<std::uint64_t> got = drawn_in_blocks<N>(blocked, 257);
  ASSERT_EQ(got.size(), 257 * N);
  for (std::size_t i = 0; i < got.size(); ++i)
    ASSERT_EQ(got[i], serial.next_u64()) << N << " " << i;
  // store() hands back the stream where the blocks left it.
  for (int i = 0; i < 10; ++i) ASSERT_EQ(blocked.next_u64(), serial.next_u64()) << N;
}

TEST(Rng, BlocksOfOutputsAreTheStreamInOrder) {
  expect_blocks_are_the_stream<1>();
  expect_blocks_are_the_stream<2>();
  expect_blocks_are_the_stream<3>();
  expect_blocks_are_the_stream<4>();
  expect_blocks_are_the_stream<5>();
  expect_blocks_are_the_stream<7>();
  expect_blocks_are_the_stream<16>();
}

TEST(Rng, UniformMeanAndRangeMatchTheory) {
  Rng rng(3);
  const int n = 200000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  // Var(U) = 1/12: the mean is within 4 standard errors of 1/2.
  EXPECT_NEAR(sum / n, 0.5, 4 * std::sqrt(1.0 / 12 / n));
}

TEST(Rng, BernoulliFrequencyWithinBinomialBounds) {
  Rng rng(4);
  const int n = 100000;
  for (double p : {0.01, 0.3, 0.9}) {
    int hits = 0;
    for (int i = 0; i < n; ++i) hits += rng.bernoulli(p);
    EXPECT_NEAR(static_cast<double>(hits) / n, p, 4 * std::sqrt(p * (1 - p) / n)) << p;
  }
  EXPECT_FALSE(Rng(5).bernoulli(0.0));
  EXPECT_TRUE(Rng(5).bernoulli(1.0));
}

TEST(Rng, BelowIsUniformOverItsRange) {
  Rng rng(6);
  const int n = 70000, k = 7;
  std::vector<int> counts(k, 0);
  for (int i = 0; i < n; ++i) {
    auto x = rng.below(k);
    ASSERT_LT(x, static_cast<std::uint64_t>(k));
    ++counts[x];
  }
  // Chi-square with 6 degrees of freedom: 22.46 is its 0.999 quantile.
  double chi2 = 0, e = static_cast<double>(n) / k;
  for (int c : counts) chi2 += (c - e) * (c - e) / e;
  EXPECT_LT(chi2, 22.46);
  EXPECT_EQ(Rng(1).below(1), 0u);
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

TEST(Rng, ThresholdBernoulliIsTheSameOutcomeAsTheUniformCompare) {
  for (double p : {0.0, 1e-17, 0.1, 0.3, 0.5, 0.9, 1.0 - 1e-16, 1.0}) {
    Rng a(9), b(9);
    std::uint64_t t = bernoulli_threshold(p);
    for (int i = 0; i < 20000; ++i) ASSERT_EQ(a.bernoulli(p), b.bernoulli_below(t)) << p;
  }
}

}  // namespace
}  // namespace stablerl
