#pragma once
// Multinomial(n, p) counts at a cost per outcome rather than per draw: the counts are a chain of
// binomials (outcome j takes Binomial(m, p_j / (p_j + ... + p_K)) of the m draws left), each
// drawn by one uniform through the inverse CDF of that binomial, tabulated once with a guide
// table and kept for as long as the sampler lives. The grid oracle's counts path draws the C
// samples of (x, a) this way: a model's outcome probabilities take few distinct values (on a
// single server one vector per action), so the tables are built once and reused for every
// grid state.

#include <cstdint>
#include <span>
#include <vector>

#include "stablerl/core/rng.hpp"

namespace stablerl::detail {

/// Draws the counts of n draws over a finite distribution; owns its tables, one per thread.
class MultinomialCounts {
 public:
  /// n: the draws per call, in [1, kMaxDraws] (throws stablerl::Error otherwise).
  explicit MultinomialCounts(std::uint32_t n);
  /// The largest n the tables serve (beyond it the per-draw inverse CDF is as cheap per draw).
  static constexpr std::uint32_t kMaxDraws = 1024;
  /// The most bytes the tables hold: before a draw that could pass it the cache starts over
  /// (the counts keep their law, only tables are rebuilt).
  static constexpr double kMaxBytes = 8 * 1024 * 1024;
  /// Whether the chain beats one uniform per draw for `positive` outcomes of positive mass out
  /// of `outcomes`, and one draw's tables fit the byte bound with room to spare.
  bool worthwhile(std::size_t positive, std::size_t outcomes) const;
  /// hits[j] for every j: counts summing to n with probabilities prob / sum(prob). prob has
  /// finite entries >= 0 and a positive sum (the caller checks).
  void draw(std::span<const double> prob, Rng& rng, std::uint32_t* hits);
  /// The bytes the tables hold now (at most kMaxBytes).
  double bytes() const { return bytes_; }

 private:
  static constexpr std::uint32_t kUnbuilt = 0xffffffffu;
  // One distribution's chain: its probabilities (the cache key), the binomial parameter of each
  // link, and per link and remaining count m the offset of Binomial(m, q) in the pools.
  struct Table {
    std::uint32_t cdf = kUnbuilt, guide = 0;  // offsets into the pools
  };
  struct Chain {
    std::vector<double> prob, q;
    std::vector<Table> table;       // outcome * (n + 1) + m
    std::vector<std::size_t> link;  // the outcomes with q in (0, 1) before rest, in order
    std::size_t rest = 0;           // the outcome with q = 1, which takes what is left
  };
  void reset();
  Chain& chain(std::span<const double> prob);
  Table build(double q, std::uint32_t m);

  std::uint32_t n_;
  std::vector<Chain> chains_;
  std::size_t last_ = 0;  // the chain used last (the usual hit)
  double bytes_ = 0;      // counted as tables and chains are built
  // Per table: m + 1 cumulative sums (the last one 2, above any uniform) and kBuckets (m + 1)
  // guide entries, the first k with cdf[k] > (i - 1) / (kBuckets (m + 1)). With four buckets per
  // outcome most buckets hold no boundary, so the search after the guide rarely steps and its
  // branch is predicted (one bucket per outcome mispredicted about once per draw).
  static constexpr std::uint32_t kBuckets = 4;
  std::vector<double> cdf_, uniforms_;
  std::vector<std::uint32_t> guide_;
};

}  // namespace stablerl::detail
