#pragma once
// Per-thread scratch for work split into TBB tasks inside one decision: a planner keeps one
// scratch object per thread slot of the arena it runs in and each task takes its thread's.

#include <tbb/task_arena.h>

#include <algorithm>
#include <cstddef>

namespace stablerl::detail {

/// Thread slots of the calling thread's arena: size the scratch to this before the tasks.
inline std::size_t arena_slots() {
  return static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
}

/// The calling thread's slot in [0, n), n the scratch's size (>= arena_slots()).
inline std::size_t arena_slot(std::size_t n) {
  return static_cast<std::size_t>(std::max(tbb::this_task_arena::current_thread_index(), 0)) % n;
}

}  // namespace stablerl::detail
