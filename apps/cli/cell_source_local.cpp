// Built without MPI: every sweep runs in this process.

#include <cstdlib>
#include <iostream>

#include "cell_source.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl::cli {

bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

std::unique_ptr<CellSource> make_cell_source(std::size_t cells) {
  if (launched_by_mpi()) {
    throw Error("mpirun", "this stablerl",
                "a build with MPI (libopenmpi-dev at configure time); this one runs sweeps in "
                "one process only, so N ranks would each run every cell");
  }
  auto src = std::make_unique<CellSource>();
  src->next = local_cells(cells);
  return src;
}

}  // namespace stablerl::cli
