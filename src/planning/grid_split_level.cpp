// The grid oracle's split level (option parallel): a level's (x, a) pairs drawn as TBB tasks
// on both cores, then linked into the oracle's tables in the order one thread would link them.
//
// What costs on two cores here is not the draws but the cache lines that move between them
// (40 to 200 ns each on this machine depending on where the hypervisor puts its two CPUs, a
// draw taking about 200 ns): so each task writes only memory of its own thread (its edges, its
// pairs, its misses) and looks children up in its own copy of the dense index; the calling
// thread only gives the new states their ids, from the threads' misses merged in level order,
// and the tasks' edges are then copied into edges_ in parallel.

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>

#include "arena_slot.hpp"
#include "grid_worker.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {

void GridOracle::sync_cells(Worker& w) const {
  w.level_synced = split_level_;
  if (w.cells.size() < cell_stamp_.size()) w.cells.resize(cell_stamp_.size(), {0, 0});
  if (w.cells_epoch != dense_epoch_) {  // the stamps wrapped: old ones could read as current
    std::fill(w.cells.begin(), w.cells.end(), std::pair<std::uint32_t, std::uint32_t>{0, 0});
    w.cells_epoch = dense_epoch_;
    w.cells_gen = 0;  // and a copy last synced at the same gen before the wrap is not current
  }
  if (w.cells_gen != cell_gen_) {  // a new call: every entry of the copy is stale, and the box
    w.cells_gen = cell_gen_;
    w.cells_synced = 0;
    w.box_lo = box_lo_;
    w.box_span = box_span_;
    w.box_stride = box_stride_;
  }
  for (std::size_t i = w.cells_synced; i < cell_log_.size(); ++i) {
    w.cells[cell_log_[i].first] = {cell_gen_, cell_log_[i].second};
  }
  w.cells_synced = cell_log_.size();
}

void GridOracle::draw_split_task(const ParallelLevel& level, std::size_t begin, std::size_t end) {
  // Every child is looked up in this thread's copy of the dense index (or in the hash set off
  // its box); one not stored yet becomes a miss of this thread, once per distinct key, marked
  // in the copy's cell (stamp cell_gen_ | kMissStamp, id kMissBit | the miss's number). Every
  // missed key is stored before the next level, whose sync overwrites its marker. A miss
  // keeps the smallest position in level order at which this thread met it: tasks may run in
  // any order, and the merge by position must meet each new state where one thread would.
  Worker& w = worker();
  if (dense_ && w.level_synced != split_level_) sync_cells(w);
  const std::vector<std::uint32_t>& nodes = *level.nodes;
  w.tasks.push_back({begin, w.pairs.size(), w.edges.size()});
  const std::uint64_t task_pos = static_cast<std::uint64_t>(begin) << 32;
  const std::size_t task_edges = w.edges.size();
  auto add_miss = [&](const std::int64_t* key, std::uint32_t cell, std::uint64_t pos) {
    const auto miss = static_cast<std::uint32_t>(w.misses.size());
    w.misses.push_back({pos, cell, miss});
    w.miss_keys.insert(w.miss_keys.end(), key, key + dim_);
    return kMissBit | miss;
  };
  for (std::size_t i = begin; i < end; ++i) {
    poll_stop();
    const std::size_t node = nodes[i];
    const RngPrefix node_key(level.call_key, node + 1);  // the node's streams: one per action
    for (std::size_t a = 0; a < actions_; ++a) {
      const std::size_t slot = node * actions_ + a;
      const Edge* first;
      const Edge* last;
      if (!expanded_[slot]) {
        Rng stream(node_key, config_.crn ? 0 : a + 1, Task::kPlanning);
        w.sampler.draw(State(points_.data() + node * dim_, dim_), a, stream, w.draw);
        const std::size_t at = w.edges.size();
        for (std::size_t e = 0; e < w.draw.size(); ++e) {
          const std::int64_t* key = w.draw.keys.data() + e * dim_;
          const std::uint64_t pos = task_pos | (w.edges.size() - task_edges);
          std::uint32_t id;
          const std::size_t cell =
              dense_ ? box_cell(key, w.box_lo.data(), w.box_span.data(), w.box_stride.data(), dim_)
                     : kNoCell;
          if (cell != kNoCell) {
            std::pair<std::uint32_t, std::uint32_t>& c = w.cells[cell];
            if (c.first == cell_gen_) {
              id = c.second;
            } else if (c.first == (cell_gen_ | kMissStamp)) {
              id = c.second;  // a miss met before
              std::uint64_t& p = w.misses[id & ~kMissBit].pos;
              p = std::min(p, pos);
            } else {
              id = add_miss(key, static_cast<std::uint32_t>(cell), pos);
              c = {cell_gen_ | kMissStamp, id};
            }
          } else {
            id = find(key);
            if (id == kNoNode) {  // off the box: a miss met before is found by its key
              const auto met = w.off_box_misses.find(KeyView{key});
              if (met != w.off_box_misses.end()) {
                id = kMissBit | *met;
                std::uint64_t& p = w.misses[*met].pos;
                p = std::min(p, pos);
              } else {
                id = add_miss(key, kOffBox, pos);  // looked up again, by key, in the merge
                w.off_box_misses.insert(id & ~kMissBit);
                w.off_box = true;
              }
            }
          }
          w.edges.push_back({id, w.draw.counts[e]});
        }
        w.pairs.push_back({slot, w.edges.size() - at, w.draw.reward});
        if (w.edges.size() - task_edges >= (std::uint64_t{1} << 32)) {
          // A position holds the edge's place in its task in 32 bits (far above any level that
          // fits in memory).
          throw Error("grid level",
                      std::to_string(w.edges.size() - task_edges) + " edges in a task",
                      "fewer than 2^32");
        }
        if (!level.collect) continue;
        first = w.edges.data() + at;
        last = w.edges.data() + w.edges.size();
      } else {
        if (!level.collect) continue;
        first = edges_.data() + edge_begin_[slot];
        last = edges_.data() + edge_end_[slot];
      }
      for (const Edge* e = first; e != last; ++e) {
        const std::uint32_t child = e->child;
        if (!(child & kMissBit) && !w.flags[child] &&
            !(level.nested && seen_level_[child] >= level.chain)) {
          w.flags[child] = 1;
          w.flagged.push_back(child);
        }
      }
    }
  }
}

void GridOracle::link_split_level(const ParallelLevel& level) {
  split_tasks_.clear();
  std::size_t misses = 0;
  bool off_box = false;
  for (std::size_t i = 0; i < workers_.size(); ++i) {
    if (!workers_[i]) continue;
    Worker& w = *workers_[i];
    for (std::size_t t = 0; t < w.tasks.size(); ++t) {
      const bool last = t + 1 == w.tasks.size();
      split_tasks_.push_back({w.tasks[t], i, last ? w.pairs.size() : w.tasks[t + 1].first_pair,
                              last ? w.edges.size() : w.tasks[t + 1].first_edge, 0});
    }
    w.resolved_base = misses;
    misses += w.misses.size();
    off_box = off_box || w.off_box;
  }
  // Each thread's misses in order of position, sorted in parallel, then merged here: the new
  // states in level order, each given its id where a thread's miss of its key comes first.
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(std::size_t{0}, workers_.size(), [&](std::size_t i) {
      if (!workers_[i]) return;
      std::vector<Worker::Miss>& m = workers_[i]->misses;
      std::sort(m.begin(), m.end(),
                [](const Worker::Miss& x, const Worker::Miss& y) { return x.pos < y.pos; });
    });
  });
  resolved_.resize(misses + 1);  // a pad, read in place of a stored child's (see below)
  adds_.assign(misses, 0);
  merge_heads_.assign(workers_.size(), 0);
  // With every miss on the dense box a miss's cell tells whether an earlier miss (of another
  // thread) added its key: ids are given here and the new states' tables appended after, their
  // keys written in parallel below (one job per worker's misses). Otherwise each miss is found
  // or added by its key, in the same order.
  std::size_t next = level.stored_before;
  for (std::size_t left = misses; left > 0; --left) {
    std::size_t pick = 0;
    std::uint64_t best = ~std::uint64_t{0};
    for (std::size_t i = 0; i < workers_.size(); ++i) {
      if (!workers_[i] || merge_heads_[i] == workers_[i]->misses.size()) continue;
      const std::uint64_t pos = workers_[i]->misses[merge_heads_[i]].pos;
      if (pos < best) {
        best = pos;
        pick = i;
      }
    }
    const Worker& w = *workers_[pick];
    const Worker::Miss& ref = w.misses[merge_heads_[pick]++];
    std::uint32_t id;
    if (off_box) {
      id = find_or_add(w.miss_keys.data() + std::size_t{ref.miss} * dim_);
    } else if (cell_stamp_[ref.cell] == cell_gen_) {
      id = cell_id_[ref.cell];
    } else {
      id = static_cast<std::uint32_t>(next++);
      store_cell(ref.cell, id);
      adds_[w.resolved_base + ref.miss] = 1;
    }
    resolved_[w.resolved_base + ref.miss] = id;
    if (level.collect && id >= level.stored_before) next_ids_.push_back(id);
  }
  if (!off_box) add_nodes(next - level.stored_before);

  // Each task's edges go to their place in level order, misses resolved, and each worker's
  // added states get their keys: in parallel, a task's run of edges_ being known from the
  // tasks before it.
  std::sort(split_tasks_.begin(), split_tasks_.end(), [](const SplitTask& x, const SplitTask& y) {
    return x.start.first_node < y.start.first_node;
  });
  std::size_t total = edges_.size();
  for (SplitTask& t : split_tasks_) {
    t.to = total;
    total += t.end_edge - t.start.first_edge;
  }
  edges_.resize(total);
  auto place = [&](const SplitTask& t) {
    const Worker& w = *workers_[t.worker];
    const std::uint32_t* resolved = resolved_.data() + w.resolved_base;
    std::size_t to = t.to, from = t.start.first_edge;
    for (std::size_t p = t.start.first_pair; p < t.end_pair; ++p) {
      const Worker::Pair& pair = w.pairs[p];
      edge_begin_[pair.slot] = to;
      for (std::size_t e = 0; e < pair.edges; ++e, ++from, ++to) {
        // Without a branch (a third of the edges are misses, in no pattern): a stored child
        // reads the run's first entry, and keeps its id.
        Edge edge = w.edges[from];
        const bool miss = (edge.child & kMissBit) != 0;
        const std::uint32_t id = resolved[miss ? edge.child & ~kMissBit : 0];
        edge.child = miss ? id : edge.child;
        edges_[to] = edge;
      }
      edge_end_[pair.slot] = to;
      edge_reward_[pair.slot] = pair.reward;
      expanded_[pair.slot] = 1;
    }
  };
  auto write_keys = [&](const Worker& w) {
    for (std::size_t m = 0; m < w.misses.size(); ++m) {  // by number (adds_ and miss_keys)
      if (adds_[w.resolved_base + m])
        write_key(resolved_[w.resolved_base + m], w.miss_keys.data() + m * dim_);
    }
  };
  const std::size_t jobs = split_tasks_.size() + (off_box ? 0 : workers_.size());
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(std::size_t{0}, jobs, [&](std::size_t i) {
      if (i < split_tasks_.size()) {
        place(split_tasks_[i]);
      } else if (workers_[i - split_tasks_.size()]) {
        write_keys(*workers_[i - split_tasks_.size()]);
      }
    });
  });
}

}  // namespace stablerl
