// The guided inverse CDF against the plain count of running sums, at the places where they
// could part: every running sum and every guide-cell edge, a few uniforms either side, for
// sums that fall inside cells, on cell edges, close together in one cell, with zero-mass
// outcomes and with fewer outcomes than the padding holds.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "stablerl/core/inverse_cdf.hpp"
#include "stablerl/core/rng.hpp"

namespace stablerl {
namespace {

// The generator output whose uniform is m 2^-53 (its low 11 bits set, which the pick ignores).
std::uint64_t output_of(std::int64_t m) {
  return (static_cast<std::uint64_t>(m) << 11) | 0x7ff;
}

template <std::size_t Padded>
void expect_the_plain_pick(const std::vector<double>& prob) {
  const std::size_t n = prob.size();
  ASSERT_LE(n, Padded);
  std::vector<double> cum;
  double acc = 0;
  for (std::size_t j = 0; j + 1 < n; ++j) cum.push_back(acc += prob[j]);
  std::array<double, Padded - 1> padded;
  padded.fill(2.0);
  std::copy(cum.begin(), cum.end(), padded.begin());
  std::array<std::uint8_t, std::size_t{1} << kGuideBits> guide{};
  build_guide(cum.data(), n, guide.data());
  std::vector<std::int64_t> places;
  for (double c : cum) places.push_back(std::llround(c * 0x1.0p53));
  for (std::int64_t c = 0; c <= 1024; ++c) places.push_back(c << 43);  // the cell edges
  std::size_t straddling = 0;
  for (std::int64_t place : places) {
    for (std::int64_t d = -3; d <= 3; ++d) {
      const std::int64_t m = place + d;
      if (m < 0 || m >= (std::int64_t{1} << 53)) continue;
      const std::uint64_t bits = output_of(m);
      const double u = static_cast<double>(bits >> 11) * 0x1.0p-53;
      ASSERT_EQ(guided_pick<Padded>(bits, guide.data(), padded.data()),
                inverse_cdf_pick(u, cum.data(), n - 1))
          << "u = " << u << " (" << m << " 2^-53), " << n << " outcomes";
      straddling += guide[bits >> (64 - kGuideBits)] == kStraddles;
    }
  }
  // Random outputs as well, the way a sampler draws them.
  Rng rng(n);
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t bits = rng.next_u64();
    const double u = static_cast<double>(bits >> 11) * 0x1.0p-53;
    ASSERT_EQ(guided_pick<Padded>(bits, guide.data(), padded.data()),
              inverse_cdf_pick(u, cum.data(), n - 1));
  }
  // A sum inside a cell marks it, so the fallback search was exercised above.
  bool inside = false;
  for (double c : cum) inside |= c * 1024 != std::floor(c * 1024);
  if (inside) {
    EXPECT_GT(straddling, 0u);
  }
}

TEST(GuidedInverseCdf, PicksAsTheCountOfRunningSumsAtEveryBoundary) {
  expect_the_plain_pick<2>({0.3, 0.7});
  expect_the_plain_pick<4>({0.25, 0.25, 0.25, 0.25});  // every sum on a cell edge
  expect_the_plain_pick<8>({0.1, 0.2, 0.05, 0.15, 0.3, 0.1, 0.06, 0.04});
  expect_the_plain_pick<8>({0.0001, 0.0002, 0.0003, 0.9994});           // three sums in one cell
  expect_the_plain_pick<8>({0.2, 0.0, 0.5, 0.3, 0.0});                  // zero-mass outcomes
  expect_the_plain_pick<32>({0.063, 0.027, 0.567, 0.243, 0.07, 0.03});  // padding to 31
  std::vector<double> many(32, 1.0 / 32);
  many[5] = 0.0;
  many[6] = 2.0 / 32;
  expect_the_plain_pick<32>(many);
}

}  // namespace
}  // namespace stablerl
