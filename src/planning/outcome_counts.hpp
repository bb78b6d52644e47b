#pragma once
// C draws of a model's next state from (x, a) as counts over its explicit transitions: the same
// multinomial as C model samples, at a cost per outcome or per uniform instead of per model
// sample. The grid oracle and the vanilla oracle draw this way when asked for counts.

#include <cstdint>
#include <optional>
#include <vector>

#include "multinomial.hpp"

#include "stablerl/core/model.hpp"

namespace stablerl::detail {

/// The counts of C draws over (x, a)'s transitions; owns the binomial tables (one per thread),
/// not the transitions and counts it fills, so that a caller can keep one set per tree level.
class OutcomeCounts {
 public:
  /// The most outcomes one (state, action) may list: a model with more (a single server of 12
  /// queues or more) has far more outcomes than any practical C, and the per-sample path is
  /// the cheaper one there.
  static constexpr std::size_t kMaxOutcomes = 4096;
  /// Throws stablerl::Error naming `field` (the option that reads the outcomes one by one:
  /// counts, one_uniform) where `model` listed more than kMaxOutcomes of them.
  static void check_count(const Model& model, std::size_t outcomes, const char* field);
  /// width: C, the draws per call, >= 1.
  OutcomeCounts(const Model& model, std::size_t width);
  /// Throws stablerl::Error naming `counts` unless the model has explicit transitions and a
  /// deterministic reward (what drawing counts over them needs).
  static void require(const Model& model);
  /// Fills `out` with the transitions of (from, a) and hits[j] with how many of the C draws
  /// took outcome j (summing to C). One uniform per draw (inverse CDF), or one per outcome
  /// through a tree of tabulated binomials where that is cheaper. Throws stablerl::Error when
  /// the model gives no transitions, more than kMaxOutcomes, next states that do not match
  /// its dimension, a probability that is not finite and >= 0, or probabilities that do not
  /// sum to 1 (within 1e-9).
  void draw(State from, std::size_t a, Rng& rng, Transitions& out,
            std::vector<std::uint32_t>& hits);
  /// The most bytes the binomial tables of a sampler for C draws can hold.
  static double table_bound(std::size_t width) {
    return MultinomialCounts::tabulates(width) ? MultinomialCounts::kMaxBytes : 0.0;
  }
  /// The most bytes one Transitions filled by draw() holds for a model of `dim` coordinates
  /// (kMaxOutcomes outcomes, their probabilities and next states, and the lost vector).
  static double transitions_bound(std::size_t dim) {
    return (static_cast<double>(kMaxOutcomes) * (static_cast<double>(dim) + 1) +
            static_cast<double>(dim)) *
           8.0;
  }

 private:
  // One action's probabilities checked last, the outcomes up to its last of mass, and how many
  // have mass.
  struct Checked {
    std::vector<double> prob;
    std::size_t last = 0, positive = 0;
  };
  // Throws unless prob is a distribution (see draw); then keeps it in `known`.
  void check(const std::vector<double>& prob, Checked& known);
  // hits from one uniform per draw; `last`: the outcomes up to the last one with mass.
  void draw_each(const Transitions& t, std::size_t last, Rng& rng, std::uint32_t* hits);

  const Model& model_;
  std::size_t width_;
  std::vector<double> cumulative_;
  std::vector<Checked> checked_;                  // per action
  std::optional<MultinomialCounts> multinomial_;  // when C is small enough to tabulate
  // MultinomialCounts::worthwhile for the last (positive, outcomes) asked: a model's outcome
  // lists mostly repeat one shape.
  std::size_t asked_positive_ = 0, asked_outcomes_ = 0;
  bool worthwhile_ = false;
};

}  // namespace stablerl::detail
