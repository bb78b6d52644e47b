#pragma once
// The Sparse Sampling Monte Carlo oracle of Section 3.1 (Kearns, Mansour, Ng 2002): from the
// root s, for every action draw C next states; repeat at every node down to depth H; leaves
// have V^H = 0; Q^h(x, a) = R_xa + gamma (1/C) sum_{children} V^{h+1}; V^h(x) = max_a Q^h(x, a).
//
// The tree is never stored: a depth-first walk keeps one C-sample buffer per level. R_xa is the
// mean of the C sampled edge rewards (for a deterministic reward, R(x, a) itself). Because
// V^H = 0, the next states drawn at level H - 1 are never used: for a model with a
// deterministic reward the oracle skips drawing them unless draw_leaves is set, which gives the
// same estimate for |A| C times fewer samples.

#include <cstdint>
#include <memory>
#include <vector>

#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/oracle.hpp"

namespace stablerl {

namespace detail {
class OutcomeCounts;
}

/// The oracle's parameters.
struct SparseSamplingConfig {
  std::int64_t width = 4;    ///< C, samples per (node, action), >= 1
  std::int64_t depth = 5;    ///< H, look-ahead depth, >= 1
  double gamma = 0.9;        ///< discount factor in (0, 1)
  bool draw_leaves = false;  ///< draw the unused last level anyway (the paper's sample count)
  /// V^H = leaf(s) at the leaves (nullptr: 0, the paper's experiments); each oracle clones it.
  std::shared_ptr<const LeafValue> leaf = nullptr;
  /// Common random numbers: the C samples of every action at a node (and the leaf values of
  /// the i-th child of every action) use the same stream, so Q(s, a) - Q(s, b) has far less
  /// variance than either Q.
  bool crn = false;
  /// Both cores inside one decision: the subtree below each of the root's |A| C children runs
  /// as a TBB task on its own stream, keyed by one draw from the caller's rng and the child's
  /// index, so an estimate is identical for any thread count. The same distribution as the
  /// sequential walk, a different use of the stream.
  bool parallel = false;
  /// Outcome counts: draw the C samples of every (node, action) as counts over the model's
  /// explicit transitions (a model with transitions and a deterministic reward) and expand
  /// each next state as often as it was drawn. The same law as C model samples; cheaper where
  /// C exceeds the outcomes of a (state, action) (two_queue, 8 outcomes: 2.4 to 2.8x faster
  /// at C = 50, 1.25x slower at C = 8), most of all one level above the leaves, where a child's
  /// value is max_a R and an outcome drawn k times is evaluated once.
  bool counts = false;
  /// One uniform per sample: draw each sample by Model::sample_one_uniform, the inverse CDF of
  /// the model's explicit transitions (a model with transitions and a deterministic reward),
  /// instead of the model's own draws. The same law, another use of the stream, and one
  /// generator output per sample where two_queue's own draws take three. Not with counts,
  /// which already draws per outcome.
  bool one_uniform = false;
  /// Throws stablerl::Error naming C, H or gamma when out of range.
  void validate() const;
};

/// The vanilla sparse-sampling oracle bound to one model; owns its scratch, not thread-safe.
class SparseSamplingOracle final : public Oracle {
 public:
  /// Throws stablerl::Error naming the field of a bad config, counts (one_uniform) for a model
  /// without explicit transitions and a deterministic reward, or one_uniform with counts.
  SparseSamplingOracle(const Model& model, SparseSamplingConfig config);
  ~SparseSamplingOracle() override;

  /// Estimates Q^0(s, .) drawing every sample from rng.
  const OracleEstimate& estimate(State s, Rng& rng) override;
  std::string kind() const override { return "vanilla"; }
  ParamMap params() const override;
  std::unique_ptr<Oracle> clone() const override;

  /// Samples one call draws: sum_{h=1}^{L} (|A| C)^h with L = H, or H - 1 when the leaf level
  /// is skipped. +inf when that overflows a double; see log10_samples_per_call.
  double samples_per_call() const override;
  double log10_samples_per_call() const;
  /// samples_per_call() for any parameters, without building an oracle (the cost guard).
  static double sample_count(const Model& model, std::int64_t width, std::int64_t depth,
                             bool draw_leaves, bool leaf = false, double leaf_samples = 0);
  /// Bytes one oracle holds at most: a C-sample buffer and |A| Q values per level, and with
  /// counts the binomial tables (one set, and one per thread of the default arena in
  /// parallel), with one_uniform a list of the model's outcomes per walker.
  static double memory_bound(const Model& model, std::int64_t width, std::int64_t depth,
                             bool counts, bool parallel, bool one_uniform = false);
  /// Whether the last level's draws are skipped (deterministic reward and !draw_leaves).
  bool skips_leaves() const { return skip_leaves_; }

  const SparseSamplingConfig& config() const { return config_; }
  const Model& model() const override { return model_; }

 private:
  // One depth-first walk's scratch and counters: the oracle's own, and one per worker thread
  // for the parallel root.
  struct Walker {
    std::vector<std::vector<double>> next;     // per level: C next states
    std::vector<std::vector<double>> rewards;  // per level: C rewards
    std::vector<std::vector<double>> q;        // per level: |A| Q values
    std::unique_ptr<LeafValue> leaf;
    // Counts: the tables, and per level the transitions drawn and their counts.
    std::unique_ptr<detail::OutcomeCounts> counts;
    std::vector<Transitions> outcomes;
    std::vector<std::vector<std::uint32_t>> hits;
    std::vector<double> values;  // max_a R of the outcomes one level above the leaves
    Transitions scratch;         // one_uniform: sample_one_uniform's scratch
    ValueMemo memo;              // the model's values of next states above the leaves
    Rng* rng = nullptr;
    std::uint64_t samples = 0, nodes = 0;
  };
  std::unique_ptr<Walker> make_walker() const;
  double node_value(Walker& w, std::size_t level, State s);
  void expand(Walker& w, std::size_t level, State s, double* q);
  // expand's sum over the C children of action a's values (V^{level+1}, or the leaf's), on the
  // counts path; draws from `rng`.
  double counted_children(Walker& w, std::size_t level, State s, std::size_t a, Rng& rng,
                          std::uint64_t key, double& reward_sum);
  // The root expanded here, the subtrees below its children as parallel tasks.
  void parallel_root(State s, Rng& rng);

  const Model& model_;
  SparseSamplingConfig config_;
  std::size_t dim_, actions_, width_, depth_;
  bool skip_leaves_;
  std::unique_ptr<Walker> main_;
  std::vector<std::unique_ptr<Walker>> workers_;  // parallel: one per arena thread slot
  std::vector<double> root_next_, root_rewards_, child_values_;
  OracleEstimate result_;
};

}  // namespace stablerl
