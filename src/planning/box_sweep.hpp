#pragma once
// Internal: Bellman sweeps over a BoxMdp, the kernel of the discounted and average solvers.
//
// In-place sweeps are Gauss-Seidel within a slab (a fixed run of planes of the first
// coordinate) and Jacobi between slabs: the even slabs are updated in parallel, then the odd
// ones, and since a move never crosses more than one slab, no two slabs updated together read
// each other. The partition depends only on the box, so every result is the same for any
// number of threads.

#include <cstdint>
#include <limits>
#include <vector>

#include "box_mdp.hpp"

namespace stablerl::detail {

/// One backup: new(x) = relax * ((T h)(x) - shift) + (1 - relax) * h(x), with
/// (T h)(x) = max_a [R(x, a) + gamma * sum_y P(y | x, a) h(y)] (or the policy's action).
/// Average-reward sweeps in place subtract shift = (T h)(0) - h(0), taken before the sweep, from
/// every update: a sweep then leaves h unchanged exactly when T h = h + shift, the average-reward
/// optimality equation. (Subtracting h(0) after a Gauss-Seidel sweep instead, as Jacobi relative
/// value iteration does, has other fixed points: states see neighbours already shifted.)
struct Backup {
  double gamma = 1;
  double relax = 1;
  double shift = 0;
};

/// min and max over the box of (T h)(x) - h(x), max |new(x) - h(x)| and max |new(x)|.
struct SweepStats {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  double change = 0;
  double size = 0;
};

/// Whether a sweep takes the best action (and records it in the policy) or the policy's.
enum class Choice { kBest, kFixed };

/// In place, Gauss-Seidel as described above.
SweepStats sweep_in_place(const BoxMdp& box, Backup backup, Choice choice, std::vector<double>& h,
                          std::vector<std::uint32_t>& policy);

/// Reads h only. With `out`, writes the relaxed backup there (a Jacobi step) and, for kBest,
/// the best actions to the policy; the stats then are those of a Jacobi step, whose lo and hi
/// bracket the optimal gain (kBest) or the policy's gain (kFixed) when gamma = 1.
SweepStats sweep_jacobi(const BoxMdp& box, Backup backup, Choice choice,
                        const std::vector<double>& h, std::vector<double>* out,
                        std::vector<std::uint32_t>& policy);

/// (T h)(i) at one state (the best action's backup, or the policy's).
double state_backup(const BoxMdp& box, double gamma, Choice choice, const std::vector<double>& h,
                    const std::vector<std::uint32_t>& policy, std::size_t i);

/// Q(x, a) = R(x, a) + gamma * sum_y P(y | x, a) h(y) at [x * A + a].
void q_values(const BoxMdp& box, double gamma, const std::vector<double>& h,
              std::vector<double>& q);

/// h(x) -= h(0) everywhere (relative value iteration's reference state).
void normalize(std::vector<double>& h);

/// The lowest action within a relative 1e-12 of the best, from one state's Q values.
std::uint32_t greedy_action(const double* q, std::size_t actions);

}  // namespace stablerl::detail
