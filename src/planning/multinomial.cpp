#include "multinomial.hpp"

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl::detail {
namespace {

// At most this many chains are searched (built-in models have one per action or fewer).
constexpr std::size_t kMaxChains = 64;

// The bytes a draw can add at most: a new chain over k outcomes (its tables' offsets, 8 bytes
// per outcome and remaining count, and its vectors) and a table per outcome (24 bytes per
// entry: the sum and four guide entries).
double growth_bound(std::size_t k, std::uint32_t n) {
  const double per = static_cast<double>(n) + 1;
  return static_cast<double>(k) * (8 * per + 24 * per + 48);
}

}  // namespace

bool MultinomialCounts::worthwhile(std::size_t positive, std::size_t outcomes) const {
  return 2 * positive <= n_ + 1 && growth_bound(outcomes, n_) <= kMaxBytes / 2;
}

MultinomialCounts::MultinomialCounts(std::uint32_t n) : n_(n) {
  if (n < 1 || n > kMaxDraws) {
    throw Error("draws", std::to_string(n), "an integer in [1, " + std::to_string(kMaxDraws) + "]");
  }
}

MultinomialCounts::Chain& MultinomialCounts::chain(std::span<const double> prob) {
  auto same = [&](const Chain& c) {
    return c.prob.size() == prob.size() && std::equal(prob.begin(), prob.end(), c.prob.begin());
  };
  if (last_ < chains_.size() && same(chains_[last_])) return chains_[last_];
  for (std::size_t i = 0; i < chains_.size(); ++i) {
    if (same(chains_[i])) {
      last_ = i;
      return chains_[i];
    }
  }
  if (chains_.size() >= kMaxChains) reset();
  Chain c;
  bytes_ += static_cast<double>(prob.size()) * (8 * (n_ + 1.0) + 48);
  c.prob.assign(prob.begin(), prob.end());
  // Link j splits the draws left between outcome j and those after it; the tail sums run from
  // the end so that the last link with mass gets q = 1 exactly.
  const std::size_t k = prob.size();
  c.q.assign(k, 0.0);
  double tail = 0;
  for (std::size_t j = k; j-- > 0;) {
    tail += prob[j];
    c.q[j] = prob[j] > 0 ? std::min(1.0, prob[j] / tail) : 0.0;
  }
  // The links with a binomial to draw, up to the first outcome that takes all that is left
  // (q = 1: the last with mass, or one whose successors' mass is below its rounding).
  c.rest = 0;
  while (c.rest < k && c.q[c.rest] < 1.0) {
    if (c.q[c.rest] > 0) c.link.push_back(c.rest);
    ++c.rest;
  }
  if (c.rest == k) throw Error("probabilities", "no positive mass", "a positive sum");
  c.table.assign(k * (static_cast<std::size_t>(n_) + 1), Table{});
  chains_.push_back(std::move(c));
  last_ = chains_.size() - 1;
  return chains_.back();
}

MultinomialCounts::Table MultinomialCounts::build(double q, std::uint32_t m) {
  const auto offset = static_cast<std::uint32_t>(cdf_.size());
  const auto guide_offset = static_cast<std::uint32_t>(guide_.size());
  const std::uint32_t buckets = kBuckets * (m + 1);
  bytes_ += 24 * (m + 1.0);
  cdf_.resize(cdf_.size() + m + 1);
  guide_.resize(guide_.size() + buckets);
  double* cdf = cdf_.data() + offset;
  if (q >= 1.0) {
    std::fill(cdf, cdf + m, 0.0);
  } else {
    // The pmf in log space (no underflow of (1 - q)^m for large m), normalised by its sum.
    const double lq = std::log(q), lp = std::log1p(-q), lm = std::lgamma(m + 1.0);
    double total = 0;
    for (std::uint32_t i = 0; i <= m; ++i) {
      const double x = static_cast<double>(i);
      cdf[i] = std::exp(lm - std::lgamma(x + 1) - std::lgamma(m - x + 1) + x * lq + (m - x) * lp);
      total += cdf[i];
    }
    double acc = 0;
    for (std::uint32_t i = 0; i <= m; ++i) cdf[i] = acc += cdf[i] / total;
  }
  cdf[m] = 2.0;  // above every uniform: the search stops at m
  std::uint32_t* guide = guide_.data() + guide_offset;
  std::uint32_t at = 0;
  // Bucket i starts the search at the first k with cdf[k] > (i - 1) / buckets, one bucket low:
  // a uniform just below i / buckets can round into bucket i (u buckets is rounded), and the
  // search only steps up, so a start from i / buckets could skip its outcome.
  for (std::uint32_t i = 0; i < buckets; ++i) {
    const double level = i == 0 ? 0.0 : static_cast<double>(i - 1) / buckets;
    while (cdf[at] <= level) ++at;
    guide[i] = at;
  }
  return {offset, guide_offset};
}

void MultinomialCounts::reset() {
  chains_.clear();
  cdf_.clear();
  guide_.clear();
  last_ = 0;
  bytes_ = 0;
}

void MultinomialCounts::draw(std::span<const double> prob, Rng& rng, std::uint32_t* hits) {
  if (bytes_ + growth_bound(prob.size(), n_) > kMaxBytes) reset();
  Chain& c = chain(prob);
  // The links' uniforms first: they do not depend on the counts, so the generator runs ahead
  // of the chain of table lookups (each link's table depends on the draws left).
  const std::size_t links = c.link.size();
  uniforms_.resize(links);
  for (std::size_t i = 0; i < links; ++i) uniforms_[i] = rng.uniform();
  std::fill(hits, hits + prob.size(), 0u);
  const std::size_t stride = static_cast<std::size_t>(n_) + 1;
  std::uint32_t m = n_;
  for (std::size_t i = 0; i < links && m > 0; ++i) {
    const std::size_t j = c.link[i];
    Table& tab = c.table[j * stride + m];
    if (tab.cdf == kUnbuilt) tab = build(c.q[j], m);
    const double u = uniforms_[i];
    const double* cdf = cdf_.data() + tab.cdf;
    std::uint32_t x = guide_[tab.guide + static_cast<std::uint32_t>(u * (kBuckets * (m + 1.0)))];
    while (cdf[x] <= u) ++x;
    hits[j] = x;
    m -= x;
  }
  hits[c.rest] += m;  // the last outcome with mass takes the rest
}

}  // namespace stablerl::detail
