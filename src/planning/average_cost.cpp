// Average-reward relative value iteration and policy evaluation on a truncated box.

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "anderson.hpp"
#include "box_mdp.hpp"
#include "box_sweep.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/planning/value_iteration.hpp"

namespace stablerl {
namespace {

void check(const AverageConfig& c) {
  require_in("aperiodicity", c.aperiodicity, 0.0, 1.0, true, false);
  require_in("tolerance", c.tolerance, 0.0, INFINITY, true, true);
  // The interval's ends are sums over the box in doubles (about 16 digits): a narrower
  // relative tolerance is rounding, which no number of sweeps certifies.
  if (c.tolerance < 1e-12) {
    throw Error("tolerance", format_double(c.tolerance),
                "a relative tolerance >= 1e-12 (below it the certified interval's width is the "
                "rounding of doubles)");
  }
  if (c.max_iterations < 1) throw Error("max_iterations", std::to_string(c.max_iterations), ">= 1");
  if (c.acceleration_depth < 0 || c.acceleration_depth > 50) {
    throw Error("acceleration_depth", std::to_string(c.acceleration_depth), "0 to 50");
  }
  if (c.evaluation_sweeps < 0) {
    throw Error("evaluation_sweeps", std::to_string(c.evaluation_sweeps), ">= 0");
  }
}

// A smaller cap's bias on this box: inside the old box as it was, beyond it extended linearly
// along each coordinate with the old box's last slope there.
std::vector<double> extend(const ValueIterationSolution& from, const detail::BoxMdp& box) {
  if (from.dim != box.dim || std::isnan(from.gain) || from.v.empty()) {
    throw Error("warm_start",
                fmt::format("a {}-coordinate {} solution", from.dim,
                            std::isnan(from.gain) ? "discounted" : "average"),
                fmt::format("an average-reward solution of the same {}-coordinate model", box.dim));
  }
  const std::size_t m = static_cast<std::size_t>(from.cap), old_side = m + 1;
  std::vector<std::size_t> old_stride(box.dim, 1);
  for (std::size_t k = box.dim; k-- > 1;) old_stride[k - 1] = old_stride[k] * old_side;
  std::vector<double> h(box.states);
  std::vector<std::size_t> x(box.dim, 0);
  for (std::size_t i = 0; i < box.states; ++i) {
    std::size_t j = 0;
    for (std::size_t k = 0; k < box.dim; ++k) j += std::min(x[k], m) * old_stride[k];
    double v = from.v[j];
    for (std::size_t k = 0; k < box.dim; ++k) {
      if (x[k] > m && m > 0) {
        v += static_cast<double>(x[k] - m) * (from.v[j] - from.v[j - old_stride[k]]);
      }
    }
    h[i] = v;
    for (std::size_t k = box.dim; k-- > 0;) {
      if (++x[k] < box.side) break;
      x[k] = 0;
    }
  }
  return h;
}

struct Outcome {
  double lower = 0, upper = 0;
  std::int64_t sweeps = 0;
};

// Relative value iteration: F(h) = one improving Gauss-Seidel sweep and then
// `evaluation_sweeps` sweeps with that sweep's policy (modified policy iteration; `fixed`
// evaluates the given policy instead), the iterates mixed by Anderson acceleration, and a Jacobi
// check of min and max (T h - h) every ten sweeps or so.
Outcome relative_value_iteration(const detail::BoxMdp& box, const AverageConfig& c, bool fixed,
                                 std::vector<double>& h, std::vector<std::uint32_t>& policy) {
  const detail::Backup plain{1.0, 1.0};
  auto sweep = [&](std::vector<double>& v, detail::Choice choice) {
    const double shift = detail::state_backup(box, 1.0, choice, v, policy, 0) - v[0];
    detail::sweep_in_place(box, {1.0, c.aperiodicity, shift}, choice, v, policy);
    detail::normalize(v);
  };
  const std::int64_t evaluations =
      fixed ? std::max<std::int64_t>(c.evaluation_sweeps, 1) : c.evaluation_sweeps;
  detail::Anderson mixer(box.states, static_cast<std::size_t>(c.acceleration_depth));
  std::vector<double> image(box.states);
  double best_residual = INFINITY;
  Outcome out;
  std::int64_t since_check = 0;
  while (out.sweeps < c.max_iterations) {
    image = h;
    if (!fixed) {
      sweep(image, detail::Choice::kBest);
      ++out.sweeps;
      ++since_check;
    }
    for (std::int64_t e = 0; e < evaluations; ++e) {
      sweep(image, detail::Choice::kFixed);
      ++out.sweeps;
      ++since_check;
    }
    const double residual = mixer.step(h, image);
    // A mixed step that made things much worse: start the history again from the plain step.
    if (residual > 100 * best_residual) {
      mixer.restart();
      h = image;
    }
    best_residual = std::min(best_residual, residual);
    if (since_check < 10) continue;
    since_check = 0;
    const detail::SweepStats st = detail::sweep_jacobi(
        box, plain, fixed ? detail::Choice::kFixed : detail::Choice::kBest, h, nullptr, policy);
    ++out.sweeps;
    out.lower = st.lo;
    out.upper = st.hi;
    const double mid = (st.lo + st.hi) / 2;
    if (st.hi - st.lo <= c.tolerance * std::max(1.0, std::fabs(mid))) return out;
  }
  throw Error(fmt::format(
      "relative value iteration did not certify the gain to a relative {:.3g} in {} sweeps "
      "(last interval [{:.10g}, {:.10g}]; is the truncated chain multichain?)",
      c.tolerance, c.max_iterations, out.lower, out.upper));
}

std::vector<std::uint32_t> policy_table(const detail::BoxMdp& box, const BoxPolicy& policy) {
  std::vector<std::uint32_t> fixed(box.states);
  std::vector<double> x(box.dim);
  for (std::size_t i = 0; i < box.states; ++i) {
    box.decode(i, x);
    const std::size_t a = policy(x);
    if (a >= box.actions) {
      throw Error("policy action", std::to_string(a),
                  fmt::format("an action below {}", box.actions));
    }
    fixed[i] = static_cast<std::uint32_t>(a);
  }
  return fixed;
}

}  // namespace

ValueIterationSolution solve_average(const Model& model, AverageConfig config) {
  check(config);
  const detail::BoxMdp box = detail::build_box(model, config.cap, config.lost_jobs);
  ValueIterationSolution sol;
  sol.dim = box.dim;
  sol.actions = box.actions;
  sol.cap = config.cap;
  sol.gamma = NAN;
  sol.lost_charges = box.charges;
  sol.v = config.warm_start ? extend(*config.warm_start, box) : std::vector<double>(box.states);
  detail::normalize(sol.v);
  sol.policy.assign(box.states, 0);
  const Outcome o = relative_value_iteration(box, config, false, sol.v, sol.policy);
  sol.iterations = o.sweeps;
  sol.gain_lower = o.lower;
  sol.gain_upper = o.upper;
  sol.gain = (o.lower + o.upper) / 2;
  // The policy greedy for the h returned.
  std::vector<double> scratch(box.states);
  detail::sweep_jacobi(box, {1.0, 1.0}, detail::Choice::kBest, sol.v, &scratch, sol.policy);
  if (config.store_q && box.states * box.actions <= kMaxStoredQValues) {
    detail::q_values(box, 1.0, sol.v, sol.q);
  }
  return sol;
}

GainBounds evaluate_average_bounds(const Model& model, AverageConfig config,
                                   const BoxPolicy& policy) {
  check(config);
  const detail::BoxMdp box = detail::build_box(model, config.cap, config.lost_jobs);
  std::vector<std::uint32_t> fixed = policy_table(box, policy);
  std::vector<double> h(box.states, 0.0);
  const Outcome o = relative_value_iteration(box, config, true, h, fixed);
  return {(o.lower + o.upper) / 2, o.lower, o.upper, o.sweeps};
}

double evaluate_average(const Model& model, AverageConfig config, const BoxPolicy& policy) {
  return evaluate_average_bounds(model, config, policy).gain;
}

std::vector<double> evaluate_discounted(const Model& model, ValueIterationConfig config,
                                        const BoxPolicy& policy) {
  require_in("gamma", config.gamma, 0.0, 1.0, true, true);
  const detail::BoxMdp box = detail::build_box(model, config.cap, config.lost_jobs);
  std::vector<std::uint32_t> fixed = policy_table(box, policy);
  std::vector<double> v(box.states, 0.0);
  const double factor = config.gamma / (1 - config.gamma);
  for (std::int64_t it = 0; it < config.max_iterations; ++it) {
    const detail::SweepStats st =
        detail::sweep_in_place(box, {config.gamma, 1.0}, detail::Choice::kFixed, v, fixed);
    if (factor * st.change < config.tolerance) return v;
  }
  throw Error("policy evaluation did not converge");
}

}  // namespace stablerl
