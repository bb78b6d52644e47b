#pragma once
// Thrown out of a long computation (an oracle call, a solver sweep) once the stop flag it polls
// is set (SIGINT, SIGTERM): the caller drops the unfinished step and writes what it has.

#include <exception>

namespace stablerl {

/// A stop was requested in the middle of a computation.
struct Interrupted : std::exception {
  const char* what() const noexcept override { return "interrupted"; }
};

}  // namespace stablerl
