#pragma once
// The sample-efficient epsilon-grid oracle of Section 3.2 (Lemma 2).
//
// The root s is not snapped. Every sampled next state s' is mapped to the nearest point
// S_eps(s') of eps Z^d, coordinate by coordinate, ties rounded up (toward +infinity):
// k_i = floor(s'_i / eps + 1/2). Nodes at levels 1..H are grid states. For each grid state x
// and action a the oracle samples C next states once and reuses them wherever x appears again,
// at any level ("if a state has been visited before, use previously sampled next states").
// Values are per level, computed level by level over the grid states reached at that level:
//   V^H = 0,  Q^{h-1}(x, a) = R_xa + gamma (1/C) sum_{stored s'} V^h(S_eps(s')),
//   V^{h-1}(x) = max_a Q^{h-1}(x, a).
// The C stored samples of (x, a) are kept as distinct grid children with multiplicities, which
// gives the same sum with far fewer terms when outcomes repeat (integer models).
//
// For integer-valued models and eps = 1 the snapping is exact and the sampling tree collapses to
// a DAG over the distinct states within H steps of the root: samples per call grow
// polynomially in H instead of as (|A| C)^H. As in the vanilla oracle, the last level's next
// states are never drawn when the reward is deterministic (V^H = 0), unless draw_leaves is set.
//
// Option reuse_across_steps (a step beyond the paper) keeps the stored samples between the
// calls of one oracle instance, i.e. between consecutive decisions of one replication: the
// same sampled futures then serve several decisions, so the estimation errors of successive
// decisions are no longer independent (the paper's per-step analysis assumes they are).

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/oracle.hpp"

namespace stablerl {

namespace detail {
class GridSampler;
struct GridDraw;
}  // namespace detail

/// The grid oracle's parameters.
struct GridOracleConfig {
  std::int64_t width = 4;    ///< C, samples per (grid state, action), >= 1
  std::int64_t depth = 5;    ///< H >= 1
  double gamma = 0.9;        ///< in (0, 1)
  double eps = 1.0;          ///< grid spacing > 0 (1 is exact for integer models)
  bool draw_leaves = false;  ///< draw the unused last level anyway
  bool reuse_across_steps = false;
  /// V^H = leaf(x) at the grid states of level H (nullptr: 0); one value per distinct leaf
  /// state and call. Each oracle clones it.
  std::shared_ptr<const LeafValue> leaf = nullptr;
  /// Common random numbers: the C samples of every action at a grid state use one stream.
  bool crn = false;
  /// Outcome counts: draw the C samples of (x, a) as counts over the model's explicit next-state
  /// distribution (one uniform each, by inverse CDF, then one snap and lookup per distinct
  /// outcome) instead of C model samples. The same distribution, a different use of the
  /// stream; needs Model::has_transitions and a deterministic reward.
  bool counts = false;
  /// Both cores inside one decision: each level's (grid state, action) draws run as TBB tasks,
  /// each on a stream keyed by one draw from the caller's rng, the node and the action, and
  /// the backward values per level in parallel; node ids are assigned in a fixed order, so an
  /// estimate is identical for any thread count. The same distribution as the sequential
  /// oracle, a different use of the stream.
  bool parallel = false;
  /// parallel: a level of fewer draws than parallel_min_samples (samples, C per (x, a)) or
  /// fewer (x, a) pairs to draw than parallel_min_pairs runs as one task on the calling
  /// thread, as handing part of it to another core costs more than it saves (measured on
  /// two_queue and lu_kumar, see kMinParallelBackups in grid_oracle.cpp). The estimate does
  /// not depend on them.
  std::uint64_t parallel_min_samples = 16384;
  std::uint64_t parallel_min_pairs = 256;
  std::uint64_t max_nodes = std::uint64_t{1} << 24;  ///< memory guard on stored grid states
  void validate() const;
};

/// Points of eps Z^d within `steps` steps of any state, by Model::step_bounds (+inf without
/// them): the box of per-coordinate ranges cut by the range of the total.
double reachable_grid_points(const Model& model, std::int64_t steps, double eps);

/// Maps s to the integer coordinates k of its nearest grid point eps k (ties up). Throws
/// stablerl::Error when a coordinate is not finite or |s_i / eps| >= 2^62.
void snap_to_grid(State s, double eps, std::int64_t* key);

/// The epsilon-grid oracle bound to one model; owns its tables, not thread-safe.
class GridOracle final : public Oracle {
 public:
  GridOracle(const Model& model, GridOracleConfig config);
  ~GridOracle() override;
  GridOracle(const GridOracle&) = delete;
  GridOracle& operator=(const GridOracle&) = delete;

  std::string kind() const override { return "grid"; }
  const OracleEstimate& estimate(State s, Rng& rng) override;
  /// An upper bound: C |A| (1 + the grid states expanded below the root), those bounded by
  /// state_bound (the vanilla tree, and the lattice points within reach by the model's step
  /// bounds when it declares them).
  double samples_per_call() const override;
  /// The same bound for any parameters, without building an oracle.
  /// `leaf`: a leaf value is set (the last level is drawn), each costing `leaf_samples`.
  static double sample_bound(const Model& model, std::int64_t width, std::int64_t depth, double eps,
                             bool draw_leaves, bool leaf = false, double leaf_samples = 0);
  /// An upper bound on the grid states one call stores: the vanilla tree's nodes, and the
  /// lattice points within reach by the model's step bounds.
  static double state_bound(const Model& model, std::int64_t width, std::int64_t depth, double eps,
                            bool draw_leaves);
  /// An upper bound on the bytes an oracle with these parameters holds (tables and buffers;
  /// with `counts` the binomial tables, one set per thread of the default arena when
  /// `parallel`; at run time the oracle charges one set per sampler it has).
  static double memory_bound(const Model& model, std::int64_t width, std::int64_t depth, double eps,
                             bool draw_leaves, std::uint64_t max_nodes, bool counts = false,
                             bool parallel = false);
  ParamMap params() const override;
  std::unique_ptr<Oracle> clone() const override;
  const Model& model() const override { return model_; }
  const GridOracleConfig& config() const { return config_; }
  /// Stops a call whose tables would outgrow `bytes` with a stablerl::Error naming memory.
  void set_memory_limit(double bytes) override { memory_limit_ = bytes; }
  /// The most cells of the dense index (8 bytes each) an oracle uses; larger boxes use the hash.
  static constexpr std::size_t kDenseCells = std::size_t{1} << 21;
  /// Whether the last call looked node ids up in the dense index (for tests).
  bool used_dense_index() const { return dense_; }
  /// Grid states stored right now (across calls when reuse_across_steps).
  std::size_t stored_states() const { return points_.size() / dim_; }

 private:
  struct Edge {
    std::uint32_t child;
    std::uint32_t count;
  };
  // Edges are written in place: growing the list must not zero what the parallel expansion
  // overwrites anyway (a default-initialising allocator).
  template <class T>
  struct DefaultInit : std::allocator<T> {
    template <class U>
    struct rebind {
      using other = DefaultInit<U>;
    };
    using std::allocator<T>::allocator;
    template <class U>
    void construct(U* p) noexcept {
      ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
      ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
  };
  using EdgeList = std::vector<Edge, DefaultInit<Edge>>;
  struct KeyView {
    const std::int64_t* key;
  };
  struct Index;  // the hash set from grid keys to node ids (abseil), kept out of this header

  void reset_tables();
  const OracleEstimate& estimate_tables(State s, Rng& rng);  // estimate() less its cleanup
  // Sets up the dense index for this call's root (see dense_).
  void prepare_dense(State root);
  std::size_t hash_key(const std::int64_t* key) const;
  std::uint32_t find_or_add(const std::int64_t* key);
  static constexpr std::uint32_t kNoNode = 0xffffffffu;
  std::uint32_t find(const std::int64_t* key) const;  // kNoNode when not stored; no writes
  static constexpr std::size_t kNoCell = ~std::size_t{0};
  // The key's cell of the dense index, kNoCell when it is off or the key lies outside its box.
  std::size_t dense_cell(const std::int64_t* key) const {
    return dense_ ? box_cell(key, box_lo_.data(), box_span_.data(), box_stride_.data(), dim_)
                  : kNoCell;
  }
  // The key's cell of a box (its lowest corner, spans and strides), kNoCell outside it. A
  // coordinate is inside when its offset from the corner, taken modulo 2^64, is at most the
  // span: one compare per coordinate, and no branch until the end.
  static std::size_t box_cell(const std::int64_t* key, const std::int64_t* lo,
                              const std::uint64_t* span, const std::size_t* stride,
                              std::size_t dim) {
    std::size_t cell = 0;
    bool outside = false;
    for (std::size_t i = 0; i < dim; ++i) {
      const std::uint64_t off =
          static_cast<std::uint64_t>(key[i]) - static_cast<std::uint64_t>(lo[i]);
      outside |= off > span[i];
      cell += off * stride[i];
    }
    return outside ? kNoCell : cell;
  }
  std::uint32_t add_node(const std::int64_t* key);  // appends a new node (the memory guard)
  // The memory guard for a node numbered id: refuses when it does not fit.
  void check_room(std::size_t id) const;
  // Appends n nodes whose keys and points the caller writes (the guard for each).
  void add_nodes(std::size_t n);
  void write_key(std::size_t id, const std::int64_t* key);  // a node's key and grid point
  // Numbers a dense cell (logged for the workers' copies of the index in parallel).
  void store_cell(std::size_t cell, std::uint32_t id);
  // Samples C next states of (from, a), snaps them and appends the distinct children with
  // their counts to edges_; returns the mean sampled reward.
  double sample_children(State from, std::size_t a, EdgeList& edges, Rng& rng);
  // Appends a draw's distinct children to edges (node ids by find_or_add, in the draw's order)
  // and counts its samples; returns its mean reward.
  double link(const detail::GridDraw& d, EdgeList& edges);
  // Expands every (node, a) of level h not expanded yet and, with `collect`, lists level h + 1
  // by walking the children of all of level h; then tests whether level h lies in level h + 1.
  void expand_level(std::size_t h, bool collect);
  // The same once the levels are nested (level h - 1 within level h, so every level within the
  // next): only the states new to level h have unexpanded pairs, and only their children can be
  // new to level h + 1, so the walk covers them alone. The states are expanded, and get their
  // ids, in the order the full walk gives.
  void expand_level_nested(std::size_t h, bool collect);
  // After a full walk listed level h + 1: sets nested_from_ when level h lies within it.
  void check_nesting(std::size_t h);
  // Parallel: expands every (node, a) of level h not expanded yet and, with `collect`, lists
  // level h + 1 in id order (walking only the new states' children once the levels nest).
  void expand_level_parallel(std::size_t h, std::uint64_t call_key, bool collect);
  struct Worker;
  // One parallel level: its nodes (level h, or the states new to it once the levels nest),
  // the call's stream key, the stamp from which a state is on the nested chain, the states
  // stored before it, and whether it lists the next level.
  struct ParallelLevel {
    const std::vector<std::uint32_t>* nodes;
    std::uint64_t call_key, chain;
    std::size_t stored_before;
    bool collect, nested;
  };
  // A split level's task's first node and first entries in its worker's buffers.
  struct SplitStart {
    std::size_t first_node, first_pair, first_edge;
  };
  struct SplitTask {
    SplitStart start;
    std::size_t worker, end_pair, end_edge, to;
  };
  // A split level's work (grid_split_level.cpp): a task's draws over nodes [begin, end) of the
  // level, and the calling thread's linking of all of them.
  void draw_split_task(const ParallelLevel& level, std::size_t begin, std::size_t end);
  void link_split_level(const ParallelLevel& level);
  void ensure_workers();
  // Brings a worker's copy of the dense index up to this level (see Worker::cells).
  void sync_cells(Worker& w) const;
  Worker& worker();  // the calling thread's, made on its first use
  // crn_key: the node's common stream (0: draw from rng_).
  void expand(std::uint32_t node, std::size_t a, std::uint64_t crn_key);
  void visit(std::uint32_t node, std::size_t level);

  const Model& model_;
  GridOracleConfig config_;
  std::unique_ptr<LeafValue> leaf_;
  std::size_t dim_, actions_, width_, depth_;
  bool skip_leaves_;
  bool integer_grid_;  // integer-valued model and eps = 1: snapping is the identity

  // Node tables: per node its key and grid point; per (node, action) its stored children.
  std::vector<std::int64_t> keys_;
  std::vector<double> points_;
  std::vector<std::uint64_t> edge_begin_, edge_end_;  // into edges_, per node * |A| + a
  std::vector<double> edge_reward_;                   // R_xa
  std::vector<std::uint8_t> expanded_;
  EdgeList edges_;
  std::unique_ptr<Index> index_;
  // Integer grids whose reach from the root fits a small box (by the model's step bounds) look
  // node ids up in an array over that box instead of the hash set: a cell holds an id when its
  // stamp is this call's, so the array is reused between calls without being cleared. Keys
  // outside the box (a model breaking its bounds) still go to the hash set.
  bool dense_ = false;
  std::optional<StepBounds> step_bounds_;
  std::vector<std::int64_t> box_lo_;     // the box's lowest corner
  std::vector<std::uint64_t> box_span_;  // its highest less its lowest, per coordinate
  std::vector<std::size_t> box_stride_;
  std::vector<std::uint32_t> cell_stamp_, cell_id_;
  std::uint32_t cell_gen_ = 0;
  std::uint64_t dense_epoch_ = 0;  // times cell_gen_ wrapped
  // Parallel: the cells added this call, {cell, id}, in order, for the workers' copies.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cell_log_;
  std::uint64_t split_level_ = 0;  // split levels so far, to sync each copy once per level
  double dense_bytes_ = 0;         // the arrays' bytes, counted against the memory limit
  double counts_bytes_ = 0;        // outcome counts: the samplers' table bounds, counted likewise
  double tables_bytes_ = 0;        // one sampler's bound (0 without tables)

  // Per call.
  std::uint64_t stamp_ = 0;
  std::vector<std::uint64_t> seen_level_;  // stamp_ * (H + 1) + level of the last visit
  std::vector<std::uint64_t> seen_call_;   // stamp_ of the last call that reached the node
  std::vector<std::vector<std::uint32_t>> levels_;
  // The level from which every level lies within the next (0: not found yet this call; the
  // sequential oracle with common random numbers does not look); the states new to the current
  // level, in level order.
  std::size_t nested_from_ = 0;
  std::vector<std::uint32_t> fresh_, next_fresh_;
  std::vector<EdgeList> root_edges_;
  std::vector<double> root_reward_;
  std::vector<double> v_next_, v_cur_;
  std::unique_ptr<detail::GridSampler> sampler_;
  std::unique_ptr<detail::GridDraw> drawn_;
  std::vector<std::uint32_t> overflow_ids_;
  Rng* rng_ = nullptr;
  OracleEstimate result_;
  double bytes_per_state_ = 0;
  double memory_limit_ = std::numeric_limits<double>::infinity();

  // Parallel: per arena thread a sampler, a leaf and its part of a split level (Worker, in
  // src/planning/grid_worker.hpp).
  std::vector<std::unique_ptr<Worker>> workers_;
  // A split level's tasks for the calling thread's pass in level order: where each began in
  // its worker's buffers, its worker, its ends there and its first edge in edges_.
  std::vector<SplitTask> split_tasks_;
  // A split level's misses, each worker's as one run: the ids the calling thread gave them,
  // whether each added its state, and the merge's place in each worker's sorted misses.
  std::vector<std::uint32_t> resolved_;
  std::vector<std::uint8_t> adds_;
  std::vector<std::size_t> merge_heads_;
  static constexpr std::uint32_t kOffBox = 0xffffffffu;     // a miss's cell: off the dense box
  static constexpr std::uint32_t kMissBit = 0x80000000u;    // an edge's child: a miss's number
  static constexpr std::uint32_t kMissStamp = 0x80000000u;  // a copy's cell: a miss marker
  std::vector<std::uint32_t> next_ids_;  // the next level (new children, then all in id order)
  std::vector<std::uint8_t> marked_;     // per stored state: on next_ids_ (zero between levels)
};

}  // namespace stablerl
