#pragma once
// The grid oracle's per-thread scratch for the parallel option (grid_oracle.cpp and
// grid_split_level.cpp): a sampler, a leaf value and the thread's share of a split level.

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <absl/container/flat_hash_set.h>

#include "grid_sampler.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/leaf_value.hpp"

namespace stablerl {

// Aligned to a cache line: two workers' vectors side by side on the heap would share one.
struct alignas(64) GridOracle::Worker {
  Worker(detail::GridSampler s, std::unique_ptr<LeafValue> l, std::size_t dim)
      : sampler(std::move(s)),
        leaf(std::move(l)),
        off_box_misses(0, MissHash{this, dim}, MissEq{this, dim}) {}
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  detail::GridSampler sampler;
  std::unique_ptr<LeafValue> leaf;
  detail::GridDraw draw = {};

  // A split level's share drawn by this thread, all in memory of its own. Per pair drawn: its
  // slot, edge count and reward; the pairs' edges, each child an id or kMissBit | its miss.
  struct Pair {
    std::size_t slot, edges;
    double reward;
  };
  std::vector<Pair> pairs = {};
  GridOracle::EdgeList edges = {};
  // Per miss (a child not stored when the level began, once per distinct key): its key, and
  // its record: the smallest position in level order at which this thread met it (task's
  // first node << 32 | edge within the task), its cell (kOffBox off the dense box) and its
  // number. The records are indexed by number while the thread draws, then sorted by
  // position for the calling thread's merge.
  struct Miss {
    std::uint64_t pos;
    std::uint32_t cell, miss;
  };
  std::vector<std::int64_t> miss_keys = {};
  std::vector<Miss> misses = {};
  bool off_box = false;  // some miss is off the dense box
  // The misses off the box by their keys (a set of miss numbers hashed and compared through
  // miss_keys), so that each is recorded once per level, as on the box.
  struct MissHash {
    using is_transparent = void;
    const Worker* w;
    std::size_t dim;
    std::size_t operator()(std::uint32_t m) const {
      return detail::hash_key(w->miss_keys.data() + m * dim, dim);
    }
    std::size_t operator()(KeyView v) const { return detail::hash_key(v.key, dim); }
  };
  struct MissEq {
    using is_transparent = void;
    const Worker* w;
    std::size_t dim;
    bool operator()(std::uint32_t a, std::uint32_t b) const { return a == b; }
    bool operator()(std::uint32_t a, KeyView b) const {
      return detail::keys_equal(w->miss_keys.data() + a * dim, b.key, dim);
    }
    bool operator()(KeyView a, std::uint32_t b) const { return (*this)(b, a); }
  };
  absl::flat_hash_set<std::uint32_t, MissHash, MissEq> off_box_misses;
  std::size_t resolved_base = 0;  // this thread's first entry in resolved_ and adds_
  // Per task its start in the level and in the buffers above. Tasks cover disjoint runs of
  // nodes, so ordering the tasks orders every pair, without sorting the pairs.
  std::vector<SplitStart> tasks = {};

  // Per node: a child of the level being expanded, found by this thread (each thread its own
  // array: shared flags made every store a cache-line transfer between the cores).
  std::vector<std::uint8_t> flags = {};
  std::vector<std::uint32_t> flagged = {};  // the ids whose flag this thread set

  // This thread's copy of the dense index, {stamp, id} per cell, brought up to date from the
  // calling thread's log of added cells (cell_log_) at the start of each split level it takes
  // part in, and holding this level's miss markers. (Looked up in the calling thread's arrays,
  // each cell read was a line that thread had written, moved to this core.)
  std::vector<std::pair<std::uint32_t, std::uint32_t>> cells = {};
  std::uint32_t cells_gen = 0;     // the call (cell_gen_) the copy is of
  std::uint64_t cells_epoch = 0;   // dense_epoch_ when last cleared
  std::size_t cells_synced = 0;    // entries of cell_log_ applied
  std::uint64_t level_synced = 0;  // split_level_ when last synced
  // The dense box (box_lo_, box_span_, box_stride_) as of the last sync, in this thread's
  // memory: read for every child, the oracle's own small arrays shared a cache line with
  // whatever the heap put beside them, and a level ran at two thirds of its speed when the
  // calling thread wrote there.
  std::vector<std::int64_t> box_lo = {};
  std::vector<std::uint64_t> box_span = {};
  std::vector<std::size_t> box_stride = {};
};

}  // namespace stablerl
