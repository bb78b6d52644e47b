#pragma once
// Multinomial(n, p) counts at a cost per outcome rather than per draw: the counts are a tree of
// binomials (the draws that reach a set of outcomes split between its two halves as
// Binomial(m, p_left / (p_left + p_right))), each drawn by one uniform through the inverse CDF
// of that binomial, tabulated once with a guide table and kept for as long as the sampler
// lives. The counts paths of the grid and vanilla oracles draw the C samples of (x, a) this
// way (through OutcomeCounts): a model's outcome probabilities take few distinct values (on a
// single server one vector per action), so the tables are built once and reused for every
// state.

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
  /// Whether a sampler for n draws can be built (n in [1, kMaxDraws]).
  static bool tabulates(std::size_t n) { return n >= 1 && n <= kMaxDraws; }
  /// The most bytes the tables hold, allocated as they are (fixed blocks): before a draw that
  /// could pass it the cache starts over (the counts keep their law, only tables are rebuilt).
  static constexpr double kMaxBytes = 8 * 1024 * 1024;
  /// Whether to use the tree for `positive` outcomes of positive mass out of `outcomes`: it
  /// beats one uniform per draw (2 positive <= n + 1), and every table one distribution can need
  /// fits half the byte bound, so that drawing from it never thrashes the cache.
  bool worthwhile(std::size_t positive, std::size_t outcomes) const;
  /// hits[j] for every j: counts summing to n with probabilities prob / sum(prob). prob has
  /// finite entries >= 0 and a finite positive sum (the caller checks).
  void draw(std::span<const double> prob, Rng& rng, std::uint32_t* hits);
  /// The bytes the tables and trees hold now (at most kMaxBytes).
  double bytes() const { return bytes_; }
  /// How often the cache started over (for tests).
  std::size_t resets() const { return resets_; }

 private:
  // One distribution's tree: its probabilities (the cache key) and, over the outcomes of
  // positive mass, a balanced binary tree of splits in breadth-first order. Node i sends
  // Binomial(m, q) of the m draws that reach it to its left half and the rest to its right, so
  // that the splits of one depth are independent: the dependent table lookups a draw waits on
  // are log2 of the outcomes deep rather than one per outcome, as a chain of binomials is.
  struct Table {
    const double* cdf = nullptr;  // nullptr: not built yet
    const std::uint32_t* guide = nullptr;
  };
  struct Node {
    double q = 0;                       // the left half's share of the node's mass
    std::uint32_t left = 0, right = 0;  // a child node's index, or kLeaf + the outcome
  };
  static constexpr std::uint32_t kLeaf = 1u << 31;
  struct Chain {
    std::vector<double> prob;
    std::vector<Node> node;    // breadth-first: every node after its parent
    std::vector<Table> table;  // node * (n + 1) + m
    std::uint32_t single = 0;  // with no node (one outcome of mass): that outcome
    double growth = 0;         // the most bytes of blocks one draw from it can add
  };
  void reset();
  Chain* find_chain(std::span<const double> prob);  // nullptr when not cached
  Chain& add_chain(std::span<const double> prob);
  Table build(double q, std::uint32_t m);

  std::uint32_t n_;
  std::vector<double> log_factorial_;  // log k! for k <= n, by summing logs (no lgamma: it
                                       // writes the global signgam, a race between samplers)
  std::vector<Chain> chains_;
  std::size_t last_ = 0;  // the chain used last (the usual hit)
  double bytes_ = 0;      // the blocks and the chains' vectors, as allocated
  std::size_t resets_ = 0;
  // Per table: m + 1 cumulative sums (the last one 2, above any uniform), a pad of 2 after them
  // and kBuckets (m + 1) guide entries, the first k with cdf[k] > (i - 1) / (kBuckets (m + 1)).
  // With four buckets per outcome most buckets hold at most one boundary, so the search after
  // the guide takes its first two steps without a branch and rarely walks further.
  static constexpr std::uint32_t kBuckets = 4;
  // Tables live in blocks of kBlock sums and kBuckets kBlock guide entries (192 KiB), a table
  // never across two, so the bytes held are the blocks' and stay put while tables are added.
  static constexpr std::size_t kBlock = 8192;
  static constexpr double kBlockBytes = kBlock * (8.0 + 4.0 * kBuckets);
  struct Block {
    std::vector<double> cdf;
    std::vector<std::uint32_t> guide;
    std::size_t used = 0;  // sums in use (guide entries: kBuckets times as many)
  };
  std::vector<Block> blocks_;
  std::vector<double> uniforms_;
  std::vector<std::uint32_t> reach_;  // per node the draws that reach it, during a draw
};

}  // namespace stablerl::detail
