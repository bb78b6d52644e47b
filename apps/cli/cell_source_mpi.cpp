// Built with MPI: under mpirun, rank 0 holds a counter in an MPI window and every rank takes
// the next cell index with an atomic fetch-and-add (passive target, so rank 0 needs no
// progress thread of ours). Each rank runs its cells into the shared OUT/cells folder; after a
// barrier rank 0 merges. Outside mpirun MPI is never initialised.

#include <mpi.h>

#include <cstdint>
#include <cstdlib>

#include "cell_source.hpp"

namespace stablerl::cli {

bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

std::unique_ptr<CellSource> make_cell_source(std::size_t cells) {
  auto src = std::make_unique<CellSource>();
  if (!launched_by_mpi()) {
    src->next = local_cells(cells);
    return src;
  }
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &src->rank);
  MPI_Comm_size(MPI_COMM_WORLD, &src->size);
  struct State {
    std::int64_t counter = 0;
    MPI_Win win = MPI_WIN_NULL;
  };
  auto state = std::make_shared<State>();
  MPI_Win_create(src->rank == 0 ? &state->counter : nullptr,
                 src->rank == 0 ? static_cast<MPI_Aint>(sizeof(std::int64_t)) : 0,
                 sizeof(std::int64_t), MPI_INFO_NULL, MPI_COMM_WORLD, &state->win);
  const auto n = static_cast<std::int64_t>(cells);
  src->next = [state, n]() -> std::optional<std::size_t> {
    const std::int64_t one = 1;
    std::int64_t got = 0;
    MPI_Win_lock(MPI_LOCK_EXCLUSIVE, 0, 0, state->win);
    MPI_Fetch_and_op(&one, &got, MPI_INT64_T, 0, 0, MPI_SUM, state->win);
    MPI_Win_unlock(0, state->win);
    if (got >= n) return std::nullopt;
    return static_cast<std::size_t>(got);
  };
  src->barrier = [] { MPI_Barrier(MPI_COMM_WORLD); };
  src->finish = [state] {
    MPI_Win_free(&state->win);
    MPI_Finalize();
  };
  return src;
}

}  // namespace stablerl::cli
