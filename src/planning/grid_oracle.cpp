#include "stablerl/planning/grid_oracle.hpp"

#include <absl/container/flat_hash_set.h>
#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "arena_slot.hpp"
#include "grid_sampler.hpp"
#include "grid_worker.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/core/theory.hpp"

namespace stablerl {
namespace {

// Bytes one stored grid state costs at most: key and point (16 d), per action its edge range,
// reward and flag (25) and up to C children of 8 bytes, visit stamps and values (40), the hash
// slot (~16), level lists (4 H). Where levels split over `split` threads, a level holds its
// pairs' edges twice (the workers' buffers, then edges_) with a 24-byte record per pair, and
// each thread at most one miss per new state: its key, its record (position, cell, number),
// its id and flag, and a hash slot off the box (8 d + 49 at most).
double grid_state_bytes(double dim, double actions, double width, double depth, double split) {
  const double split_bytes = split > 0 ? actions * (24 + 8 * width) + split * (8 * dim + 49) : 0.0;
  return 16 * dim + actions * (25 + 8 * width) + 56 + 4 * depth + split_bytes;
}

// The threads among which a parallel call's levels may split (grid_split_level.cpp), each
// with its own copy of the dense index; 0 when none splits (one thread never does).
double split_threads(bool parallel, double threads) {
  return parallel && threads > 1 ? threads : 0.0;
}

// The dense index's arrays at most: two 4-byte words per cell of the box the root's reach
// spans (see GridOracle::prepare_dense), when that box is small enough to be used.
double dense_index_bytes(const Model& model, std::int64_t depth, double eps) {
  if (!model.integer_states() || eps != 1.0) return 0;
  const std::optional<StepBounds> b = model.step_bounds();
  if (!b) return 0;
  double cells = 1;
  for (std::size_t i = 0; i < model.dim(); ++i) {
    cells *= std::floor(static_cast<double>(depth) * b->down[i]) +
             std::floor(static_cast<double>(depth) * b->up[i]) + 1;
  }
  return 8 * std::min(cells, static_cast<double>(GridOracle::kDenseCells));
}

}  // namespace

void GridOracleConfig::validate() const {
  validate_oracle_shape(width, depth, gamma);
  eps_param().check(eps);
  if (max_nodes < 1 || max_nodes > (std::uint64_t{1} << 31)) {
    throw Error("max_nodes", std::to_string(max_nodes), "an integer in [1, 2^31]");
  }
}

void snap_to_grid(State s, double eps, std::int64_t* key) {
  const bool unit = eps == 1.0;  // skip the division on the common exact grid
  for (std::size_t i = 0; i < s.size(); ++i) {
    double k = std::floor((unit ? s[i] : s[i] / eps) + 0.5);
    if (!(std::fabs(k) < 0x1.0p62)) {
      throw Error("state coordinate", format_double(s[i]),
                  fmt::format("a finite value with |x / eps| < 2^62 (eps = {})", eps));
    }
    key[i] = static_cast<std::int64_t>(k);
  }
}

// Node ids in a flat hash set that hashes and compares them through the oracle's key table, so
// a key is stored once; lookups by a key that is not stored yet go through KeyView.
struct GridOracle::Index {
  struct Hash {
    using is_transparent = void;
    const GridOracle* self;
    std::size_t operator()(std::uint32_t id) const {
      return self->hash_key(self->keys_.data() + static_cast<std::size_t>(id) * self->dim_);
    }
    std::size_t operator()(KeyView v) const { return self->hash_key(v.key); }
  };
  struct Eq {
    using is_transparent = void;
    const GridOracle* self;
    bool operator()(std::uint32_t a, std::uint32_t b) const { return a == b; }
    bool operator()(std::uint32_t a, KeyView b) const {
      const std::int64_t* ka = self->keys_.data() + static_cast<std::size_t>(a) * self->dim_;
      return detail::keys_equal(ka, b.key, self->dim_);
    }
    bool operator()(KeyView a, std::uint32_t b) const { return (*this)(b, a); }
  };
  explicit Index(const GridOracle* self) : set(0, Hash{self}, Eq{self}) {}
  absl::flat_hash_set<std::uint32_t, Hash, Eq> set;
};

namespace {
// Below this size a parallel call does a level's backups on the calling thread, and below
// GridOracleConfig::parallel_min_samples (16,384 by default) or parallel_min_pairs (256) its
// draws: measured with `build/bench/stablerl_bench
// --benchmark_filter='BM_GridOracleParallel/.*/2/'` on 2 cores, thresholds from 2,000 to 131,072
// samples and 512 to 65,536 backups (before the split level's rebuild), and 32 to 4,096 pairs after
// it, the values that served two_queue (50, 30) and (200, 40) and lu_kumar (20, 10) and (20, 20)
// together. two_queue's levels (50 to 200 pairs) gain when split while the cores pass a line in ~50
// ns and lose at ~170 ns (README), so 256 keeps them whole.
constexpr std::size_t kMinParallelBackups = 4096;  // (node, action) pairs
}  // namespace

GridOracle::~GridOracle() = default;

GridOracle::GridOracle(const Model& model, GridOracleConfig config)
    : model_(model), config_(config), index_(std::make_unique<Index>(this)) {
  config_.validate();
  dim_ = model.dim();
  actions_ = model.num_actions();
  width_ = static_cast<std::size_t>(config_.width);
  depth_ = static_cast<std::size_t>(config_.depth);
  if (config_.leaf) leaf_ = config_.leaf->clone();
  skip_leaves_ = model.deterministic_reward() && !config_.draw_leaves && !leaf_;
  integer_grid_ = model.integer_states() && config_.eps == 1.0;
  if (integer_grid_) step_bounds_ = model.step_bounds();
  if (config_.counts) detail::OutcomeCounts::require(model);
  levels_.resize(depth_ + 1);  // level H holds the leaves when a leaf value is set
  root_edges_.resize(actions_);
  root_reward_.resize(actions_);
  sampler_ = std::make_unique<detail::GridSampler>(model, width_, config_.eps, config_.counts);
  // The binomial tables, when the sampler keeps them (C small enough to tabulate).
  tables_bytes_ = config_.counts ? detail::OutcomeCounts::table_bound(width_) +
                                       detail::OutcomeCounts::transitions_bound(dim_)
                                 : 0.0;
  counts_bytes_ = tables_bytes_;
  drawn_ = std::make_unique<detail::GridDraw>();
  result_.q.assign(actions_, 0.0);
}

std::size_t GridOracle::hash_key(const std::int64_t* key) const {
  return detail::hash_key(key, dim_);
}

void GridOracle::reset_tables() {
  keys_.clear();
  points_.clear();
  edge_begin_.clear();
  edge_end_.clear();
  edge_reward_.clear();
  expanded_.clear();
  edges_.clear();
  index_->set.clear();
  seen_level_.clear();
  seen_call_.clear();
}

void GridOracle::prepare_dense(State root) {
  dense_ = false;
  // Held whether used or not: the index and the workers' copies of it.
  dense_bytes_ = 8 * static_cast<double>(cell_stamp_.size());
  for (const auto& w : workers_) dense_bytes_ += w ? 8 * static_cast<double>(w->cells.size()) : 0;
  if (!integer_grid_ || config_.reuse_across_steps || !step_bounds_) return;
  const StepBounds& b = *step_bounds_;
  const double h = static_cast<double>(depth_);
  box_lo_.resize(dim_);
  box_span_.resize(dim_);
  box_stride_.resize(dim_);
  double cells = 1;
  for (std::size_t i = 0; i < dim_; ++i) {
    const double centre = std::floor(root[i] + 0.5);
    if (!(std::fabs(centre) < 0x1.0p52)) return;
    // Queue lengths never go below 0; a model whose states do still gets exact answers, as
    // keys outside the box go to the hash set.
    const double lo = std::max(centre - std::floor(h * b.down[i]), std::min(centre, 0.0));
    const double hi = centre + std::floor(h * b.up[i]);
    cells *= hi - lo + 1;
    if (!(cells <= static_cast<double>(kDenseCells))) return;
    box_lo_[i] = static_cast<std::int64_t>(lo);
    box_span_[i] = static_cast<std::uint64_t>(hi - lo);
  }
  // Leave most of the limit to the states; the threads of a split level each copy the index.
  const double copies =
      1 + split_threads(config_.parallel, static_cast<double>(detail::arena_slots()));
  if (!(8 * cells * copies <= memory_limit_ / 2)) return;
  std::size_t stride = 1;
  for (std::size_t i = dim_; i-- > 0;) {
    box_stride_[i] = stride;
    stride *= static_cast<std::size_t>(box_span_[i] + 1);
  }
  if (cell_stamp_.size() < stride) {
    cell_stamp_.resize(stride, 0);
    cell_id_.resize(stride, 0);
  }
  if (++cell_gen_ >= kMissStamp) {  // the stamps reached the workers' miss markers: start over
    std::fill(cell_stamp_.begin(), cell_stamp_.end(), 0);
    cell_gen_ = 1;
    ++dense_epoch_;  // and so do the workers' copies
  }
  cell_log_.clear();
  dense_ = true;
  dense_bytes_ = std::max(dense_bytes_, 8 * static_cast<double>(cell_stamp_.size()) * copies);
}

void GridOracle::check_room(std::size_t id) const {
  if (id >= config_.max_nodes ||
      static_cast<double>(id + 1) * bytes_per_state_ + dense_bytes_ + counts_bytes_ >
          memory_limit_) {
    throw Error("memory", format_bytes(memory_limit_),
                fmt::format("room for more than {} stored grid states (~{} each) in one grid "
                            "oracle call; lower C or H, raise eps, drop reuse_across_steps, or "
                            "raise the memory limit",
                            id, format_bytes(bytes_per_state_)));
  }
}

void GridOracle::add_nodes(std::size_t n) {
  const std::size_t first = stored_states();
  // The guard refuses at the first state past the limit, as n calls of add_node would.
  for (std::size_t id = first; id < first + n; ++id) check_room(id);
  keys_.resize(keys_.size() + n * dim_);
  points_.resize(points_.size() + n * dim_);
  edge_begin_.resize(edge_begin_.size() + n * actions_, 0);
  edge_end_.resize(edge_end_.size() + n * actions_, 0);
  edge_reward_.resize(edge_reward_.size() + n * actions_, 0.0);
  expanded_.resize(expanded_.size() + n * actions_, 0);
  seen_level_.resize(seen_level_.size() + n, 0);
  seen_call_.resize(seen_call_.size() + n, 0);
}

void GridOracle::write_key(std::size_t id, const std::int64_t* key) {
  std::copy_n(key, dim_, keys_.data() + id * dim_);
  for (std::size_t i = 0; i < dim_; ++i)
    points_[id * dim_ + i] = static_cast<double>(key[i]) * config_.eps;
}

std::uint32_t GridOracle::add_node(const std::int64_t* key) {
  const std::size_t id = stored_states();
  add_nodes(1);
  write_key(id, key);
  return static_cast<std::uint32_t>(id);
}

void GridOracle::store_cell(std::size_t cell, std::uint32_t id) {
  cell_stamp_[cell] = cell_gen_;
  cell_id_[cell] = id;
  if (config_.parallel) cell_log_.push_back({static_cast<std::uint32_t>(cell), id});
}

std::uint32_t GridOracle::find(const std::int64_t* key) const {
  const std::size_t cell = dense_cell(key);
  if (cell != kNoCell) return cell_stamp_[cell] == cell_gen_ ? cell_id_[cell] : kNoNode;
  auto it = index_->set.find(KeyView{key});
  return it != index_->set.end() ? *it : kNoNode;
}

std::uint32_t GridOracle::find_or_add(const std::int64_t* key) {
  const std::size_t cell = dense_cell(key);
  if (cell != kNoCell) {
    if (cell_stamp_[cell] == cell_gen_) return cell_id_[cell];
    const std::uint32_t id = add_node(key);
    store_cell(cell, id);
    return id;
  }
  auto it = index_->set.find(KeyView{key});
  if (it != index_->set.end()) return *it;
  const std::uint32_t id = add_node(key);
  index_->set.insert(id);
  return id;
}

double GridOracle::sample_children(State from, std::size_t a, EdgeList& edges, Rng& rng) {
  poll_stop();
  sampler_->draw(from, a, rng, *drawn_);
  return link(*drawn_, edges);
}

double GridOracle::link(const detail::GridDraw& d, EdgeList& edges) {
  result_.samples += width_;
  check_samples(result_.samples);
  // Node ids in the draw's order (they decide the ids of new nodes); overflow entries, and on
  // the counts path outcomes that share a next state, merge into one edge per child.
  const std::size_t begin = edges.size();
  overflow_ids_.clear();
  for (std::size_t e = 0; e < d.size(); ++e) {
    const std::uint32_t child = find_or_add(d.keys.data() + e * dim_);
    if (d.overflow[e]) {
      overflow_ids_.push_back(child);
    } else if (config_.counts) {
      std::size_t at = begin;
      while (at < edges.size() && edges[at].child != child) ++at;
      if (at < edges.size()) {
        edges[at].count += d.counts[e];
      } else {
        edges.push_back({child, d.counts[e]});
      }
    } else {
      edges.push_back({child, d.counts[e]});
    }
  }
  if (!overflow_ids_.empty()) {
    std::sort(overflow_ids_.begin(), overflow_ids_.end());
    for (std::size_t i = 0; i < overflow_ids_.size();) {
      std::size_t j = i;
      while (j < overflow_ids_.size() && overflow_ids_[j] == overflow_ids_[i]) ++j;
      edges.push_back({overflow_ids_[i], static_cast<std::uint32_t>(j - i)});
      i = j;
    }
  }
  return d.reward;
}

void GridOracle::expand_level(std::size_t h, bool collect) {
  const std::uint64_t here = stamp_ * (depth_ + 1) + h;
  fresh_.clear();
  for (std::size_t i = 0; i < levels_[h].size(); ++i) {
    const std::uint32_t node = levels_[h][i];
    const std::uint64_t key = config_.crn ? rng_->next_u64() : 0;
    for (std::size_t a = 0; a < actions_; ++a) {
      expand(node, a, key);
      if (!collect) continue;
      const std::size_t slot = static_cast<std::size_t>(node) * actions_ + a;
      for (std::size_t e = edge_begin_[slot]; e < edge_end_[slot]; ++e) {
        const std::uint32_t child = edges_[e].child;
        if (seen_level_[child] == here + 1) continue;
        if (seen_level_[child] != here) fresh_.push_back(child);  // not on level h
        visit(child, h + 1);
      }
    }
  }
  // Common random numbers draw one key per state of each level, expanded or not, so those
  // calls keep the full walk (the keys would otherwise fall to other states).
  if (collect && !config_.crn) check_nesting(h);
}

void GridOracle::check_nesting(std::size_t h) {
  const std::uint64_t next = stamp_ * (depth_ + 1) + h + 1;
  for (std::uint32_t node : levels_[h]) {
    if (seen_level_[node] != next) return;
  }
  nested_from_ = h + 1;
}

void GridOracle::expand_level_nested(std::size_t h, bool collect) {
  // A state is on the current level once its last visit is at nested_from_ or later.
  const std::uint64_t chain = stamp_ * (depth_ + 1) + nested_from_;
  const std::uint64_t next = stamp_ * (depth_ + 1) + h + 1;
  next_fresh_.clear();
  for (std::uint32_t node : fresh_) {
    for (std::size_t a = 0; a < actions_; ++a) {
      expand(node, a, 0);
      if (!collect) continue;
      const std::size_t slot = static_cast<std::size_t>(node) * actions_ + a;
      for (std::size_t e = edge_begin_[slot]; e < edge_end_[slot]; ++e) {
        const std::uint32_t child = edges_[e].child;
        if (seen_level_[child] >= chain) continue;
        seen_level_[child] = next;
        next_fresh_.push_back(child);
        if (seen_call_[child] != stamp_) {
          seen_call_[child] = stamp_;
          ++result_.distinct_states;
        }
      }
    }
  }
  if (!collect) return;
  std::vector<std::uint32_t>& level = levels_[h + 1];
  level.assign(levels_[h].begin(), levels_[h].end());
  level.insert(level.end(), next_fresh_.begin(), next_fresh_.end());
  fresh_.swap(next_fresh_);
}

void GridOracle::expand_level_parallel(std::size_t h, std::uint64_t call_key, bool collect) {
  // Once the levels nest only the states new to level h have pairs to draw (every state of
  // level h - 1 was expanded there) and children that can be new to level h + 1; they are
  // level h's states in the same (id) order, so the pairs are met as in the full walk.
  const bool nested = nested_from_ != 0;
  const std::uint64_t here = stamp_ * (depth_ + 1) + h;
  const ParallelLevel level{nested ? &fresh_ : &levels_[h],
                            call_key,
                            stamp_ * (depth_ + 1) + nested_from_,
                            stored_states(),
                            collect,
                            nested};
  const std::vector<std::uint32_t>& nodes = *level.nodes;
  std::size_t pairs = 0;  // the (x, a) pairs to draw
  for (const std::uint32_t node : nodes) {
    const std::size_t base = static_cast<std::size_t>(node) * actions_;
    for (std::size_t a = 0; a < actions_; ++a) pairs += expanded_[base + a] ? 0 : 1;
  }
  ensure_workers();
  for (auto& w : workers_) {
    if (!w) continue;
    w->pairs.clear();
    w->edges.clear();
    w->miss_keys.clear();
    w->misses.clear();
    w->off_box = false;
    w->off_box_misses.clear();
    w->tasks.clear();
    if (collect) w->flags.resize(stored_states(), 0);
  }
  // The level's draws are known before any is made: refuse here, with the count at which the
  // sequential path's per-draw check would have stopped, instead of counting every draw on one
  // atomic shared by the threads (its cache line moving between the cores on each pair cost a
  // quarter of a two-thread level on lu_kumar).
  const std::uint64_t level_samples = static_cast<std::uint64_t>(pairs) * width_;
  if (static_cast<double>(result_.samples + level_samples) > sample_limit()) {
    const double room = std::max(0.0, sample_limit() - static_cast<double>(result_.samples));
    check_samples(result_.samples + (static_cast<std::uint64_t>(room) / width_ + 1) * width_);
  }
  // Each new (x, a) draws on the stream keyed by the call, the node and the action (the node
  // alone under common random numbers), and new states get their ids in the order of the
  // level's edges, so the ids, and the estimate, are the same for any thread count. A small
  // level (fewer pairs than parallel_min_pairs or samples than parallel_min_samples) costs less
  // on this thread than handed in part to the other core, and so does any level on one
  // thread: it runs as one task here, linking each child as it is drawn. A larger one is split
  // (grid_split_level.cpp), with the same ids. A child may appear twice in one pair's edges
  // (an outcome repeating a next state): the backup's sum is the same. The children stored
  // before the level are flagged for the next level by the tasks, the new ones listed below.
  next_ids_.clear();
  const bool whole = pairs < config_.parallel_min_pairs ||
                     level_samples < config_.parallel_min_samples || detail::arena_slots() == 1;
  if (whole) {
    Worker& w = worker();
    for (const std::size_t node : nodes) {
      poll_stop();
      const RngPrefix node_key(call_key, node + 1);  // the node's streams: one per action
      for (std::size_t a = 0; a < actions_; ++a) {
        const std::size_t slot = node * actions_ + a;
        if (!expanded_[slot]) {
          Rng stream(node_key, config_.crn ? 0 : a + 1, Task::kPlanning);
          w.sampler.draw(State(points_.data() + node * dim_, dim_), a, stream, w.draw);
          edge_begin_[slot] = edges_.size();
          for (std::size_t e = 0; e < w.draw.size(); ++e) {
            edges_.push_back({find_or_add(w.draw.keys.data() + e * dim_), w.draw.counts[e]});
          }
          edge_end_[slot] = edges_.size();
          edge_reward_[slot] = w.draw.reward;
          expanded_[slot] = 1;
        }
        if (!collect) continue;
        for (std::size_t e = edge_begin_[slot]; e < edge_end_[slot]; ++e) {
          const std::uint32_t child = edges_[e].child;
          if (child >= level.stored_before) {
            next_ids_.push_back(child);  // new to this level
          } else if (!w.flags[child] && !(nested && seen_level_[child] >= level.chain)) {
            w.flags[child] = 1;
            w.flagged.push_back(child);
          }
        }
      }
    }
  } else {
    ++split_level_;
    tbb::this_task_arena::isolate([&] {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nodes.size(), 16),
                        [&](const tbb::blocked_range<std::size_t>& range) {
                          draw_split_task(level, range.begin(), range.end());
                        });
    });
    link_split_level(level);
  }
  result_.samples += level_samples;
  if (!collect) return;
  // The next level: the ids any thread flagged and the new children, in id order and once
  // each, the same list for any thread count. They are marked in one byte per stored state and
  // read back by a scan, which costs less than sorting the lists; the flags are cleared through
  // the same lists.
  const std::size_t stored = stored_states();
  if (marked_.size() < stored) marked_.resize(stored, 0);
  for (std::uint32_t id : next_ids_) marked_[id] = 1;
  for (auto& w : workers_) {
    if (!w) continue;
    for (std::uint32_t id : w->flagged) {
      marked_[id] = 1;
      w->flags[id] = 0;
    }
    w->flagged.clear();
  }
  next_ids_.clear();
  for (std::size_t id = 0; id < stored; ++id) {
    if (marked_[id]) {
      marked_[id] = 0;
      next_ids_.push_back(static_cast<std::uint32_t>(id));
    }
  }
  if (nested) {
    // Level h + 1: level h and the new states, merged in id order.
    for (std::uint32_t id : next_ids_) visit(id, h + 1);
    std::vector<std::uint32_t>& level = levels_[h + 1];
    next_fresh_.swap(level);
    level.resize(levels_[h].size() + next_fresh_.size());
    std::merge(levels_[h].begin(), levels_[h].end(), next_fresh_.begin(), next_fresh_.end(),
               level.begin());
    fresh_.swap(next_fresh_);
    return;
  }
  fresh_.clear();
  for (std::uint32_t id : next_ids_) {
    if (seen_level_[id] != here) fresh_.push_back(id);  // not on level h
    visit(id, h + 1);
  }
  check_nesting(h);
}

void GridOracle::ensure_workers() {
  const std::size_t slots = detail::arena_slots();
  if (workers_.size() >= slots) return;
  counts_bytes_ += tables_bytes_ * static_cast<double>(slots - workers_.size());
  workers_.resize(slots);
}

GridOracle::Worker& GridOracle::worker() {
  // Made by the thread that uses it, the first time it does: its scratch then comes from that
  // thread's heap. Workers made one after another by the calling thread had their small
  // scratch arrays side by side, and every draw wrote lines the other core was using (the
  // two-thread level on lu_kumar ran at 0.85x the per-draw speed of one thread).
  std::unique_ptr<Worker>& w = workers_[detail::arena_slot(workers_.size())];
  if (!w) {
    w = std::make_unique<Worker>(detail::GridSampler(model_, width_, config_.eps, config_.counts),
                                 leaf_ ? leaf_->clone() : nullptr, dim_);
    w->flags.resize(stored_states(), 0);
  }
  return *w;
}

void GridOracle::expand(std::uint32_t node, std::size_t a, std::uint64_t crn_key) {
  const std::size_t slot = static_cast<std::size_t>(node) * actions_ + a;
  if (expanded_[slot]) return;
  double point[64];
  std::vector<double> heap;
  double* x = point;
  if (dim_ > 64) {
    heap.resize(dim_);
    x = heap.data();
  }
  std::copy_n(points_.data() + static_cast<std::size_t>(node) * dim_, dim_, x);
  const std::size_t begin = edges_.size();
  double reward;
  if (config_.crn) {
    Rng stream(crn_key, 0, 0, Task::kPlanning);
    reward = sample_children(State(x, dim_), a, edges_, stream);
  } else {
    reward = sample_children(State(x, dim_), a, edges_, *rng_);
  }
  edge_begin_[slot] = begin;
  edge_end_[slot] = edges_.size();
  edge_reward_[slot] = reward;
  expanded_[slot] = 1;
}

void GridOracle::visit(std::uint32_t node, std::size_t level) {
  const std::uint64_t mark = stamp_ * (depth_ + 1) + level;
  if (seen_level_[node] == mark) return;
  seen_level_[node] = mark;
  levels_[level].push_back(node);
  if (seen_call_[node] != stamp_) {
    seen_call_[node] = stamp_;
    ++result_.distinct_states;
  }
}

const OracleEstimate& GridOracle::estimate(State s, Rng& rng) {
  if (s.size() != dim_) {
    throw Error("state", std::to_string(s.size()) + " coordinates",
                std::to_string(dim_) + " coordinates");
  }
  try {
    return estimate_tables(s, rng);
  } catch (...) {
    // A parallel level that threw can leave cells of the dense index numbered for states never
    // appended (the merge numbers them before add_nodes' guard), and flags set for a level
    // never listed: start the next call from empty tables (the sequential path leaves none of
    // that behind, but empty tables are right for it too).
    reset_tables();
    for (auto& w : workers_) {
      if (!w) continue;
      for (std::uint32_t id : w->flagged) w->flags[id] = 0;
      w->flagged.clear();
    }
    rng_ = nullptr;
    throw;
  }
}

const OracleEstimate& GridOracle::estimate_tables(State s, Rng& rng) {
  if (!config_.reuse_across_steps || stored_states() > config_.max_nodes / 2) reset_tables();
  // What a state costs depends on whether this call's levels can split (the arena's threads).
  bytes_per_state_ =
      grid_state_bytes(static_cast<double>(dim_), static_cast<double>(actions_),
                       static_cast<double>(width_), static_cast<double>(depth_),
                       split_threads(config_.parallel, static_cast<double>(detail::arena_slots())));
  prepare_dense(s);
  rng_ = &rng;
  ++stamp_;
  result_.samples = 0;
  result_.distinct_states = 0;
  for (auto& level : levels_) level.clear();
  nested_from_ = 0;

  // Level 0: the unsnapped root; its samples are its own.
  const bool root_is_last = depth_ == 1;
  const bool parallel = config_.parallel;
  // Parallel: every stream of the call is keyed by this one draw (see expand_level_parallel).
  const std::uint64_t call_key = parallel ? rng_->next_u64() : 0;
  const std::uint64_t root_key = config_.crn && !parallel ? rng_->next_u64() : 0;
  for (std::size_t a = 0; a < actions_; ++a) {
    root_edges_[a].clear();
    if (root_is_last && skip_leaves_) {
      root_reward_[a] = model_.reward(s, a);
      continue;
    }
    if (parallel) {
      Rng stream(call_key, 0, config_.crn ? 0 : a + 1, Task::kPlanning);
      root_reward_[a] = sample_children(s, a, root_edges_[a], stream);
    } else if (config_.crn) {
      Rng stream(root_key, 0, 0, Task::kPlanning);
      root_reward_[a] = sample_children(s, a, root_edges_[a], stream);
    } else {
      root_reward_[a] = sample_children(s, a, root_edges_[a], *rng_);
    }
    if (!root_is_last || leaf_) {
      for (const Edge& e : root_edges_[a]) visit(e.child, 1);
    }
  }

  // Forward: expand the grid states of levels 1..H-1, collecting each next level.
  for (std::size_t h = 1; h < depth_; ++h) {
    const bool last = h + 1 == depth_;
    if (last && skip_leaves_) break;
    if (parallel) {
      expand_level_parallel(h, call_key, !last || leaf_);
    } else if (nested_from_ != 0) {
      expand_level_nested(h, !last || leaf_);
    } else {
      expand_level(h, !last || leaf_);
    }
  }

  // Backward: V^h over the flat list of each level, from h = H - 1 up to 1.
  const std::size_t n = stored_states();
  v_next_.resize(n);
  v_cur_.resize(n);
  if (leaf_) {
    // V^H = V-hat, once per distinct leaf state, each on a stream keyed by the call and node.
    const std::vector<std::uint32_t>& leaves = levels_[depth_];
    if (parallel) {
      ensure_workers();
      tbb::this_task_arena::isolate([&] {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()),
                          [&](const tbb::blocked_range<std::size_t>& range) {
                            Worker& w = worker();
                            for (std::size_t i = range.begin(); i < range.end(); ++i) {
                              poll_stop();
                              const std::size_t node = leaves[i];
                              Rng stream(call_key, node + 1, actions_ + 1, Task::kPlanning);
                              v_next_[node] =
                                  w.leaf->value(State(points_.data() + node * dim_, dim_), stream);
                            }
                          });
      });
    } else {
      const std::uint64_t key = rng_->next_u64();
      for (std::uint32_t node : leaves) {
        poll_stop();
        Rng stream(key, node, 0, Task::kPlanning);
        v_next_[node] = leaf_->value(
            State(points_.data() + static_cast<std::size_t>(node) * dim_, dim_), stream);
      }
    }
    result_.samples += static_cast<std::uint64_t>(leaf_->samples_per_value()) *
                       static_cast<std::uint64_t>(leaves.size());
    check_samples(result_.samples);
  }
  const double discount = config_.gamma / static_cast<double>(width_);
  for (std::size_t h = depth_ - 1; h >= 1; --h) {
    const bool last = h + 1 == depth_;
    const std::vector<std::uint32_t>& nodes = levels_[h];
    // Each node's value reads the next level only, so the nodes of a level can be valued in
    // any order, in parallel, with the same result.
    auto value = [&](std::size_t i) {
      const std::uint32_t node = nodes[i];
      const std::size_t base = static_cast<std::size_t>(node) * actions_;
      double best = -INFINITY;
      if (last && skip_leaves_) {
        best =
            model_.max_reward(State(points_.data() + static_cast<std::size_t>(node) * dim_, dim_));
      } else {
        for (std::size_t a = 0; a < actions_; ++a) {
          double q = edge_reward_[base + a];
          if (!last || leaf_) {
            double acc = 0;
            for (std::size_t e = edge_begin_[base + a]; e < edge_end_[base + a]; ++e) {
              acc += static_cast<double>(edges_[e].count) * v_next_[edges_[e].child];
            }
            q += discount * acc;
          }
          best = std::max(best, q);
        }
      }
      v_cur_[node] = best;
    };
    if (parallel && nodes.size() * actions_ >= kMinParallelBackups) {
      tbb::this_task_arena::isolate([&] {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nodes.size(), 128),
                          [&](const tbb::blocked_range<std::size_t>& range) {
                            for (std::size_t i = range.begin(); i < range.end(); ++i) value(i);
                          });
      });
    } else {
      for (std::size_t i = 0; i < nodes.size(); ++i) value(i);
    }
    v_next_.swap(v_cur_);
  }
  for (std::size_t a = 0; a < actions_; ++a) {
    double acc = 0;
    if (!root_is_last || leaf_) {
      for (const Edge& e : root_edges_[a]) acc += static_cast<double>(e.count) * v_next_[e.child];
    }
    result_.q[a] = root_reward_[a] + discount * acc;
  }

  result_.nodes_per_level.assign(depth_, 0);
  result_.nodes_per_level[0] = 1;
  result_.nodes = 1;
  for (std::size_t h = 1; h < depth_; ++h) {
    result_.nodes_per_level[h] = levels_[h].size();
    result_.nodes += levels_[h].size();
  }
  rng_ = nullptr;
  return result_;
}

double GridOracle::samples_per_call() const {
  return sample_bound(model_, config_.width, config_.depth, config_.eps, config_.draw_leaves,
                      leaf_ != nullptr, leaf_ ? leaf_->samples_per_value() : 0.0);
}

double reachable_grid_points(const Model& model, std::int64_t steps, double eps) {
  const std::optional<StepBounds> b = model.step_bounds();
  if (!b || steps < 0) return INFINITY;
  // Offsets in grid units; snapping can add one point per side unless it is the identity.
  const bool exact = model.integer_states() && eps == 1.0;
  const double h = static_cast<double>(steps), slack = exact ? 0.0 : 1.0;
  const std::size_t d = model.dim();
  std::vector<double> lo(d), hi(d);
  double product = 1, width_sum = 0;
  for (std::size_t k = 0; k < d; ++k) {
    lo[k] = -std::floor(h * b->down[k] / eps) - slack;
    hi[k] = std::floor(h * b->up[k] / eps) + slack;
    product *= hi[k] - lo[k] + 1;
    width_sum += hi[k] - lo[k];
  }
  const double total_lo = -std::floor(h * b->total_down / eps) - slack * static_cast<double>(d);
  const double total_hi = std::floor(h * b->total_up / eps) + slack * static_cast<double>(d);
  // The box cut by the range of the total: count the vectors by their summed offset, one
  // coordinate at a time (a convolution with each coordinate's range, by prefix sums).
  if (!(width_sum <= 4e6)) return product;
  const std::size_t span = static_cast<std::size_t>(width_sum) + 1;
  std::vector<double> count(span, 0.0), prefix(span + 1);
  count[0] = 1;
  std::size_t reach = 0;  // count[t] = 0 beyond it
  for (std::size_t k = 0; k < d; ++k) {
    const auto w = static_cast<std::size_t>(hi[k] - lo[k]);
    prefix[0] = 0;
    for (std::size_t t = 0; t <= reach; ++t) prefix[t + 1] = prefix[t] + count[t];
    reach += w;
    for (std::size_t t = 0; t <= reach; ++t) {
      const std::size_t top = std::min(t, reach - w), bottom = t >= w ? t - w : 0;
      count[t] = top + 1 > bottom ? prefix[top + 1] - prefix[bottom] : 0.0;
    }
  }
  double base = 0, within = 0;
  for (double x : lo) base += x;
  for (std::size_t t = 0; t <= reach; ++t) {
    const double total = base + static_cast<double>(t);
    if (total >= total_lo && total <= total_hi) within += count[t];
  }
  return std::min(product, within);
}

double GridOracle::state_bound(const Model& model, std::int64_t width, std::int64_t depth,
                               double eps, bool draw_leaves) {
  const bool skip = model.deterministic_reward() && !draw_leaves;
  // Stored grid states live on levels 1 .. H - 1, or H when the last level is drawn too; they
  // are expanded on the levels that draw samples.
  const std::int64_t levels = depth - (skip ? 1 : 0);
  if (levels <= 0) return 0.0;
  const double actions = static_cast<double>(model.num_actions());
  // No more than the vanilla tree's nodes below the root, nor the lattice points within reach,
  // nor the states within reach where the model counts them (snapping never adds states).
  const double tree = theory::vanilla_samples(actions, static_cast<double>(width), levels);
  const double counted = model.reachable_states(levels).value_or(INFINITY);
  return std::min({tree, reachable_grid_points(model, levels, eps), counted});
}

double GridOracle::sample_bound(const Model& model, std::int64_t width, std::int64_t depth,
                                double eps, bool draw_leaves, bool leaf, double leaf_samples) {
  if (leaf) {
    // The last level is drawn; each state stored at level H gets one leaf value.
    const double tree = sample_bound(model, width, depth, eps, true);
    const double leaves =
        leaf_samples > 0 ? leaf_samples * state_bound(model, width, depth, eps, true) : 0.0;
    return tree + leaves;
  }
  const bool skip = model.deterministic_reward() && !draw_leaves;
  const std::int64_t drawn_levels = depth - (skip ? 1 : 0);
  if (drawn_levels <= 0) return 0.0;
  const double per_node = static_cast<double>(model.num_actions()) * static_cast<double>(width);
  // The root, then each grid state expanded at most once, on levels 1 .. drawn_levels - 1,
  // i.e. the states stored by an oracle one level shallower.
  return per_node * (1.0 + state_bound(model, width, depth - 1, eps, draw_leaves));
}

double GridOracle::memory_bound(const Model& model, std::int64_t width, std::int64_t depth,
                                double eps, bool draw_leaves, std::uint64_t max_nodes, bool counts,
                                bool parallel) {
  const double d = static_cast<double>(model.dim()), a = static_cast<double>(model.num_actions());
  const double c = static_cast<double>(width), h = static_cast<double>(depth);
  const double states =
      std::min(state_bound(model, width, depth, eps, draw_leaves), static_cast<double>(max_nodes));
  const double split = split_threads(parallel, tbb::info::default_concurrency());
  const double per_state = grid_state_bytes(d, a, c, h, split);
  // Per call: the sample buffers and the root's children.
  const double buffers = c * (16 * d + 8) + a * c * 8;
  // Outcome counts: each sampler's binomial tables and its list of outcomes (one sampler, and
  // one per thread of the default arena in parallel).
  const double samplers =
      counts ? 1.0 + (parallel ? static_cast<double>(tbb::info::default_concurrency()) : 0.0) : 0.0;
  return states * per_state + buffers + dense_index_bytes(model, depth, eps) * (1 + split) +
         samplers * (detail::OutcomeCounts::table_bound(static_cast<std::size_t>(width)) +
                     detail::OutcomeCounts::transitions_bound(model.dim())) +
         1024;
}

ParamMap GridOracle::params() const {
  ParamMap m{{"oracle", "grid"},
             {"C", std::to_string(config_.width)},
             {"H", std::to_string(config_.depth)},
             {"gamma", format_double(config_.gamma)},
             {"eps", format_double(config_.eps)},
             {"draw_leaves", config_.draw_leaves ? "true" : "false"},
             {"skips_leaves", skip_leaves_ ? "true" : "false"},
             {"reuse_across_steps", config_.reuse_across_steps ? "true" : "false"},
             {"crn", config_.crn ? "true" : "false"},
             {"counts", config_.counts ? "true" : "false"},
             {"parallel", config_.parallel ? "true" : "false"}};
  return with_leaf_params(std::move(m), leaf_.get());
}

std::unique_ptr<Oracle> GridOracle::clone() const {
  auto copy = std::make_unique<GridOracle>(model_, config_);
  copy->set_recorded_params(recorded_params());
  return copy;
}

}  // namespace stablerl
