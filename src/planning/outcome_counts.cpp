#include "outcome_counts.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "stablerl/core/error.hpp"
#include "stablerl/core/inverse_cdf.hpp"
#include "stablerl/core/params.hpp"

namespace stablerl::detail {

OutcomeCounts::OutcomeCounts(const Model& model, std::size_t width)
    : model_(model), width_(width), checked_(model.num_actions()) {
  if (MultinomialCounts::tabulates(width_)) {
    multinomial_.emplace(static_cast<std::uint32_t>(width_));
  }
}

void OutcomeCounts::require(const Model& model) {
  model.require_explicit_transitions("counts");
}

void OutcomeCounts::check_count(const Model& model, std::size_t outcomes, const char* field) {
  if (outcomes <= kMaxOutcomes) return;
  throw Error(field, "true",
              "a model with at most " + std::to_string(kMaxOutcomes) +
                  " outcomes per (state, action) (" + model.name() + " lists " +
                  std::to_string(outcomes) + "; leave " + field + " off)");
}

void OutcomeCounts::draw(State from, std::size_t a, Rng& rng, Transitions& out,
                         std::vector<std::uint32_t>& hits) {
  explicit_transitions(model_, from, a, out);
  const std::size_t n = out.size();
  check_count(model_, n, "counts");
  hits.assign(n, 0);
  // A model's outcome probabilities mostly repeat (on a single server one vector per action):
  // a vector equal to the one checked last for this action needs no second check.
  Checked& known = checked_.at(a);
  if (n == 0 ||
      !std::equal(out.prob.begin(), out.prob.end(), known.prob.begin(), known.prob.end())) {
    check(out.prob, known);
  }
  const std::size_t last = known.last, positive = known.positive;
  if (multinomial_ && (positive != asked_positive_ || n != asked_outcomes_)) {
    asked_positive_ = positive;
    asked_outcomes_ = n;
    worthwhile_ = multinomial_->worthwhile(positive, n);
  }
  if (multinomial_ && worthwhile_) {
    // One uniform per outcome (a tree of tabulated binomials) instead of one per draw.
    multinomial_->draw(out.prob, rng, hits.data());
  } else {
    draw_each(out, last, rng, hits.data());
  }
}

void OutcomeCounts::check(const std::vector<double>& prob, Checked& known) {
  // The outcomes up to the last with mass, how many have mass, their sum and whether every
  // value is a probability, in one pass without a branch (a first pass that kept the index of
  // the first bad value held its sum in memory: a store and a load per outcome); the bad value
  // is looked up again only to name it.
  const std::size_t n = prob.size();
  std::size_t last = 0, positive = 0;
  double mass = 0;
  bool valid = true;
  for (std::size_t j = 0; j < n; ++j) {
    const double p = prob[j];
    valid &= p >= 0 && p <= std::numeric_limits<double>::max();  // false for NaN too
    mass += p;
    positive += static_cast<std::size_t>(p > 0);
    last = p > 0 ? j + 1 : last;
  }
  if (!valid) {
    const auto bad = std::find_if(prob.begin(), prob.end(),
                                  [](double p) { return !(std::isfinite(p) && p >= 0); });
    throw Error("transitions", model_.name() + " probability " + format_double(*bad),
                "finite probabilities >= 0");
  }
  // Both ways of drawing read the probabilities as a distribution: the inverse CDF as given,
  // the binomials relative to their sum; off 1 the two would draw different laws.
  if (!(std::fabs(mass - 1.0) <= 1e-9)) {
    throw Error("transitions", model_.name() + " probabilities summing to " + format_double(mass),
                "a sum of 1 (within 1e-9)");
  }
  known.prob.assign(prob.begin(), prob.end());
  known.last = last;
  known.positive = positive;
}

void OutcomeCounts::draw_each(const Transitions& t, std::size_t last, Rng& rng,
                              std::uint32_t* hits) {
  // Inverse CDF; a uniform above the last running sum (rounding) goes to the last outcome with
  // positive probability.
  cumulative_.resize(t.size());
  double acc = 0;
  for (std::size_t j = 0; j < cumulative_.size(); ++j) cumulative_[j] = acc += t.prob[j];
  // The outcome of a uniform is the number of running sums at or below it (at most last - 1),
  // counted without a branch (inverse_cdf_pick): a Walker alias table (its two dependent
  // loads) cost more than the count, measured on two_queue, and a fixed count of 8 or 16 sums,
  // padded, was no faster on two_queue's 8 outcomes.
  const double* cum = cumulative_.data();
  const std::size_t bounds = last - 1;
  for (std::size_t i = 0; i < width_; ++i) ++hits[inverse_cdf_pick(rng.uniform(), cum, bounds)];
}

}  // namespace stablerl::detail
