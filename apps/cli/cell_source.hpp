#pragma once
// Where a sweep's cell indices come from: one process's counter, or, when stablerl runs under
// mpirun and was built with MPI, a counter on rank 0 that every rank draws from (dynamic
// distribution: cells differ in cost by orders of magnitude, so no static split).

#include <functional>
#include <memory>

#include "stablerl/eval/sweep.hpp"

namespace stablerl::cli {

struct CellSource {
  int rank = 0, size = 1;
  NextCell next;
  std::function<void()> barrier = [] {};
  std::function<void()> finish = [] {};
  ~CellSource() { finish(); }
};

/// Whether this process was started by an MPI launcher (mpirun sets these).
bool launched_by_mpi();
/// The source for `cells` cells: MPI across ranks when launched by mpirun (and built with MPI),
/// else a local counter.
std::unique_ptr<CellSource> make_cell_source(std::size_t cells);

}  // namespace stablerl::cli
