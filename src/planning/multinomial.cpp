#include "multinomial.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl::detail {
namespace {

// At most this many chains are searched (built-in models have one per action or fewer).
constexpr std::size_t kMaxChains = 64;

// A tree's own bytes over k outcomes: its tables' locations (16 bytes per node, at most k - 1,
// and count reaching it) and its vectors.
double chain_bytes(std::size_t k, std::uint32_t n) {
  return static_cast<double>(k) * (16 * (static_cast<double>(n) + 1) + 32);
}

// Blocks holding `entries` sums of tables of at most n + 2 each (n + 1 sums and a pad): a table
// that does not fit the rest of a block starts the next, wasting less than n + 2 sums of each.
double block_bytes(double entries, std::uint32_t n, std::size_t block, double bytes_per_block) {
  return (std::floor(entries / static_cast<double>(block - n - 2)) + 1) * bytes_per_block;
}

}  // namespace

// One distribution's working set: per node of its tree the tables of the counts that reach it,
// which lie within a few standard deviations (at most sqrt(n) / 2) of their mean, 1 + 6 sqrt(n)
// of them, or all n + 1 for small n. A distribution whose tables would not fit half the bound is
// drawn one uniform per sample instead, so that a draw sequence cannot keep rebuilding them.
bool MultinomialCounts::worthwhile(std::size_t positive, std::size_t outcomes) const {
  const double per = static_cast<double>(n_) + 1;
  const double reach = std::min(per, 1 + 6 * std::sqrt(static_cast<double>(n_)));
  const double entries = static_cast<double>(positive) * reach * (per + 1);  // with the pad
  return 2 * positive <= n_ + 1 &&
         chain_bytes(outcomes, n_) + block_bytes(entries, n_, kBlock, kBlockBytes) <= kMaxBytes / 2;
}

MultinomialCounts::MultinomialCounts(std::uint32_t n) : n_(n) {
  if (!tabulates(n)) {
    throw Error("draws", std::to_string(n), "an integer in [1, " + std::to_string(kMaxDraws) + "]");
  }
  log_factorial_.assign(n + 1, 0.0);
  for (std::uint32_t k = 2; k <= n; ++k) {
    log_factorial_[k] = log_factorial_[k - 1] + std::log(static_cast<double>(k));
  }
}

MultinomialCounts::Chain* MultinomialCounts::find_chain(std::span<const double> prob) {
  auto same = [&](const Chain& c) {
    return c.prob.size() == prob.size() && std::equal(prob.begin(), prob.end(), c.prob.begin());
  };
  if (last_ < chains_.size() && same(chains_[last_])) return &chains_[last_];
  for (std::size_t i = 0; i < chains_.size(); ++i) {
    if (same(chains_[i])) {
      last_ = i;
      return &chains_[i];
    }
  }
  return nullptr;
}

MultinomialCounts::Chain& MultinomialCounts::add_chain(std::span<const double> prob) {
  if (chains_.size() >= kMaxChains) reset();
  Chain c;
  bytes_ += chain_bytes(prob.size(), n_);
  c.prob.assign(prob.begin(), prob.end());
  std::vector<std::uint32_t> positive;
  for (std::size_t j = 0; j < prob.size(); ++j) {
    if (prob[j] > 0) positive.push_back(static_cast<std::uint32_t>(j));
  }
  if (positive.empty()) throw Error("probabilities", "no positive mass", "a positive sum");
  c.single = positive.front();
  // The tree over positive[lo, hi), breadth first: a queue of ranges, each split in the middle
  // (balanced depth), a range of one outcome a leaf. Each half's mass is summed in the order of
  // the outcomes.
  struct Range {
    std::size_t lo, hi, parent;
    bool left;
  };
  std::vector<Range> queue;
  if (positive.size() > 1) queue.push_back({0, positive.size(), 0, false});
  for (std::size_t at = 0; at < queue.size(); ++at) {
    const Range r = queue[at];
    const std::size_t mid = r.lo + (r.hi - r.lo) / 2;
    double left = 0, right = 0;
    for (std::size_t k = r.lo; k < mid; ++k) left += prob[positive[k]];
    for (std::size_t k = mid; k < r.hi; ++k) right += prob[positive[k]];
    const auto index = static_cast<std::uint32_t>(c.node.size());
    Node node;
    node.q = left / (left + right);
    c.node.push_back(node);
    if (at > 0) {
      Node& parent = c.node[r.parent];
      (r.left ? parent.left : parent.right) = index;
    }
    // A half of one outcome is a leaf, else a node further down the queue.
    if (mid - r.lo == 1) {
      c.node[index].left = kLeaf + positive[r.lo];
    } else {
      queue.push_back({r.lo, mid, index, true});
    }
    if (r.hi - mid == 1) {
      c.node[index].right = kLeaf + positive[mid];
    } else {
      queue.push_back({mid, r.hi, index, false});
    }
  }
  c.table.assign(c.node.size() * (static_cast<std::size_t>(n_) + 1), Table{});
  c.growth = block_bytes(static_cast<double>(c.node.size()) * (n_ + 2.0), n_, kBlock, kBlockBytes);
  chains_.push_back(std::move(c));
  last_ = chains_.size() - 1;
  return chains_.back();
}

MultinomialCounts::Table MultinomialCounts::build(double q, std::uint32_t m) {
  if (blocks_.empty() || blocks_.back().used + m + 2 > kBlock) {
    blocks_.push_back({std::vector<double>(kBlock), std::vector<std::uint32_t>(kBuckets * kBlock)});
    bytes_ += kBlockBytes;
  }
  Block& b = blocks_.back();
  double* cdf = b.cdf.data() + b.used;
  std::uint32_t* guide = b.guide.data() + kBuckets * b.used;
  b.used += m + 2;  // m + 1 sums and a pad above every uniform, which the search may read
  const std::uint32_t buckets = kBuckets * (m + 1);
  if (q >= 1.0) {
    std::fill(cdf, cdf + m, 0.0);  // every draw goes left
  } else if (!(q > 0.0)) {
    std::fill(cdf, cdf + m, 1.0);  // none does (a left mass below the rounding of the sum)
  } else {
    // The pmf in log space (no underflow of (1 - q)^m for large m), normalised by its sum.
    const double lq = std::log(q), lp = std::log1p(-q);
    const double* lf = log_factorial_.data();
    double total = 0;
    for (std::uint32_t i = 0; i <= m; ++i) {
      const double x = static_cast<double>(i);
      cdf[i] = std::exp(lf[m] - lf[i] - lf[m - i] + x * lq + (m - x) * lp);
      total += cdf[i];
    }
    double acc = 0;
    for (std::uint32_t i = 0; i <= m; ++i) cdf[i] = acc += cdf[i] / total;
  }
  cdf[m] = cdf[m + 1] = 2.0;  // above every uniform: the search stops at m
  std::uint32_t at = 0;
  // Bucket i starts the search at the first k with cdf[k] > (i - 1) / buckets, one bucket low:
  // a uniform just below i / buckets can round into bucket i (u buckets is rounded), and the
  // search only steps up, so a start from i / buckets could skip its outcome.
  for (std::uint32_t i = 0; i < buckets; ++i) {
    const double level = i == 0 ? 0.0 : static_cast<double>(i - 1) / buckets;
    while (cdf[at] <= level) ++at;
    guide[i] = at;
  }
  return {cdf, guide};
}

void MultinomialCounts::reset() {
  chains_.clear();
  blocks_.clear();  // frees the blocks: bytes_ counts what is allocated
  last_ = 0;
  bytes_ = 0;
  ++resets_;
}

void MultinomialCounts::draw(std::span<const double> prob, Rng& rng, std::uint32_t* hits) {
  // What this draw can add: one table per node of a cached tree, else a tree and one table per
  // node (positive - 1 of them). Past the bound the cache starts over first, so that no table a
  // draw holds is freed under it.
  Chain* found = find_chain(prob);
  double growth = 0;
  if (found) {
    growth = found->growth;
  } else {
    const auto positive = static_cast<double>(
        std::count_if(prob.begin(), prob.end(), [](double p) { return p > 0; }));
    growth = chain_bytes(prob.size(), n_) +
             block_bytes(std::max(0.0, positive - 1) * (n_ + 2.0), n_, kBlock, kBlockBytes);
  }
  if (bytes_ + growth > kMaxBytes) {
    reset();
    found = nullptr;
  }
  Chain& c = found ? *found : add_chain(prob);
  std::fill(hits, hits + prob.size(), 0u);
  const std::size_t nodes = c.node.size();
  if (nodes == 0) {
    hits[c.single] = n_;
    return;
  }
  // The nodes' uniforms first: they do not depend on the counts, so the generator runs ahead
  // of the table lookups (each node's table depends on the draws that reach it).
  uniforms_.resize(nodes);
  for (std::size_t i = 0; i < nodes; ++i) uniforms_[i] = rng.uniform();
  reach_.resize(nodes);
  reach_[0] = n_;
  const std::size_t stride = static_cast<std::size_t>(n_) + 1;
  for (std::size_t i = 0; i < nodes; ++i) {
    const std::uint32_t m = reach_[i];
    const Node& node = c.node[i];
    std::uint32_t x = 0;
    if (m > 0) {
      Table& tab = c.table[i * stride + m];
      if (!tab.cdf) tab = build(node.q, m);
      const double u = uniforms_[i];
      const double* cdf = tab.cdf;
      x = tab.guide[static_cast<std::uint32_t>(u * (kBuckets * (m + 1.0)))];
      // The first two steps of the search without a branch (the sums do not decrease, so the
      // second step implies the first; the pad after cdf[m] makes cdf[x + 1] readable), the
      // rare longer walk after: most buckets hold at most one boundary, and a loop's exit
      // branch mispredicted about once per draw.
      const auto second = static_cast<std::uint32_t>(cdf[x + 1] <= u);
      x += static_cast<std::uint32_t>(cdf[x] <= u) + second;
      if (second) {
        while (cdf[x] <= u) ++x;
      }
    }
    // Breadth-first order puts every child after its parent.
    (node.left >= kLeaf ? hits[node.left - kLeaf] : reach_[node.left]) = x;
    (node.right >= kLeaf ? hits[node.right - kLeaf] : reach_[node.right]) = m - x;
  }
}

}  // namespace stablerl::detail
