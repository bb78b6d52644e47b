#pragma once
// Internal: a truncated model's finite MDP on the box {0..M}^d, shared by the discounted and
// average-reward solvers.
//
// Transitions are held as templates: lists of (index offset, probability) pairs, one list per
// (pattern, action). For a translation-invariant model (Model::boundary_width) a
// state's pattern is where each coordinate sits relative to the boundary, (2w + 1)^d patterns in
// all for a boundary width w, so the box of criss-cross at cap 130 (2.2 million states) needs 27
// patterns instead of 80 million stored transitions, and a sweep reads them from cache. Any
// other model gets one pattern per state (the classic stored tables). Entries that every action
// of a pattern shares (arrivals, the part of the self-loop common to all) are held once, so a
// backup over all actions costs the shared part once plus each action's own moves.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "stablerl/core/model.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl::detail {

struct BoxMdp {
  std::size_t dim = 0, actions = 0, side = 0, states = 0;
  /// The boundary width w of the patterns; 0 when every state is its own pattern.
  int width = 0;
  std::size_t patterns = 0;
  /// Index stride of each coordinate (row-major, the first coordinate slowest).
  std::vector<std::size_t> stride;
  /// Entries of pattern p: shared by all actions in [start[p (A + 1)], start[p (A + 1) + 1]),
  /// action a's own in [start[p (A + 1) + 1 + a], start[p (A + 1) + 2 + a]).
  std::vector<std::size_t> start;
  std::vector<std::int64_t> offset;  ///< target index minus state index
  std::vector<double> prob;
  /// R(x, a) at [x] when every action has the same reward (reward_per_action false), else at
  /// [x * A + a].
  std::vector<double> reward;
  bool reward_per_action = false;
  /// The lost-job charge per (pattern, action), subtracted from the reward (empty: none).
  std::vector<double> penalty;
  /// The per-class lost-job charges behind `penalty` (empty: none).
  std::vector<double> charges;
  /// Planes of the first coordinate per slab: no move changes that coordinate by more, so slabs
  /// of one parity never touch each other, and a sweep runs them in parallel with a result that
  /// does not depend on the number of threads.
  std::size_t slab_planes = 1;

  std::size_t num_slabs() const { return (side + slab_planes - 1) / slab_planes; }
  /// R(x, a) at state i of pattern p, less any lost-job charge.
  double reward_of(std::size_t i, std::size_t p, std::size_t a) const {
    const double r = reward[reward_per_action ? i * actions + a : i];
    return penalty.empty() ? r : r - penalty[p * actions + a];
  }
  /// Index of an in-box integer state; throws stablerl::Error outside.
  std::size_t index(State s) const;
  void decode(std::size_t index, std::vector<double>& x) const;
  /// The pattern class of one coordinate value: values below w and above M - w are their own
  /// classes, the interior is class w.
  std::size_t coordinate_class(std::size_t v) const {
    const std::size_t w = static_cast<std::size_t>(width), m = side - 1;
    if (v < w) return v;
    if (v + w > m) return 2 * w - (m - v);
    return w;
  }
};

/// The charge of one state-action's expected lost jobs, sum_k lost_k charge_k (0 without
/// charges or lost jobs).
double lost_job_penalty(const Transitions& tr, const std::vector<double>& charges);

/// Builds the box; templates when the model has a boundary width w and the box is wide enough
/// (M >= 2w), else one pattern per state. Throws stablerl::Error (naming `cap`) when the box is
/// too large, and when the model has no explicit transitions or leaves the box.
BoxMdp build_box(const Model& truncated_model, std::int64_t cap,
                 LostJobs lost_jobs = LostJobs::kBlock);

/// Bytes build_box and a solver's value, policy and reward arrays will hold, before anything is
/// allocated (+inf past 1e300).
double box_bytes(const Model& truncated_model, std::int64_t cap, bool with_q);

}  // namespace stablerl::detail
