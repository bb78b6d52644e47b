#pragma once
// Drawing one outcome of a finite distribution from one uniform, by its inverse CDF: what the
// outcome-count paths, Model::sample_one_uniform and SingleServer's tables share.

#include <algorithm>
#include <cstddef>
#include <cstdint>

namespace stablerl {

/// The outcome a uniform u in [0, 1) picks from the running sums cum[0, bounds) of a
/// distribution's probabilities (bounds = the index of its last outcome of positive mass): the
/// number of sums at or below u, so a u above the last sum (rounding) goes to that last
/// outcome. Counted without a branch up to 16 sums (the outcome of a uniform is unpredictable,
/// and a mispredicted branch per draw cost more than the draw), by binary search above.
inline std::size_t inverse_cdf_pick(double u, const double* cum, std::size_t bounds) {
  if (bounds > 16) return static_cast<std::size_t>(std::upper_bound(cum, cum + bounds, u) - cum);
  std::size_t j = 0;
  for (std::size_t k = 0; k < bounds; ++k) j += static_cast<std::size_t>(u >= cum[k]);
  return j;
}

/// A guided inverse CDF (Chen and Asau's guide table): the outcome of every generator output
/// whose top kGuideBits bits are c, or kStraddles where a running sum lies inside that cell of
/// [0, 1) (a sum on its lower edge leaves the cell to one outcome).
inline constexpr int kGuideBits = 10;
inline constexpr std::uint8_t kStraddles = 255;

/// Writes the 2^kGuideBits cells of the guide for the running sums cum[0, n - 1) of n <= 255
/// outcomes (the total left out, as for inverse_cdf_pick). A cell names an outcome where the
/// pick is the same at its first and last uniform: the pick does not decrease in u.
inline void build_guide(const double* cum, std::size_t n, std::uint8_t* guide) {
  const double cell = 0x1.0p-10;
  static_assert(kGuideBits == 10);
  for (std::size_t c = 0; c < (std::size_t{1} << kGuideBits); ++c) {
    const double first = static_cast<double>(c) * cell;
    const double last = static_cast<double>(c + 1) * cell - 0x1.0p-53;  // the cell's last u
    const std::size_t j = inverse_cdf_pick(first, cum, n - 1);
    guide[c] = j == inverse_cdf_pick(last, cum, n - 1) ? static_cast<std::uint8_t>(j) : kStraddles;
  }
}

/// inverse_cdf_pick of the uniform (bits >> 11) 2^-53, by the guide, and where its cell holds
/// a sum by a branch-free binary search over the sums padded with 2 (above every uniform) to
/// Padded - 1 entries (Padded a power of two, at least the outcome count): the index is the
/// number of sums at or below u either way.
template <std::size_t Padded>
inline std::size_t guided_pick(std::uint64_t bits, const std::uint8_t* guide,
                               const double* padded_sums) {
  static_assert(Padded >= 2 && (Padded & (Padded - 1)) == 0, "a power of two");
  std::size_t j = guide[bits >> (64 - kGuideBits)];
  if (j == kStraddles) [[unlikely]] {
    const double u = static_cast<double>(bits >> 11) * 0x1.0p-53;
    j = 0;
    for (std::size_t step = Padded / 2; step > 0; step /= 2) {
      j += step * static_cast<std::size_t>(u >= padded_sums[j + step - 1]);
    }
  }
  return j;
}

}  // namespace stablerl
