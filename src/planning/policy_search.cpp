// The cross-entropy search of quadratic_policy.hpp.

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include "stablerl/core/cholesky.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/interrupted.hpp"
#include "stablerl/core/shadow_average.hpp"
#include "stablerl/planning/quadratic_policy.hpp"

namespace stablerl {
namespace {

struct Score {
  double reward = -INFINITY;
  double mean_l1 = 0;  // time-average ||s||_1 over the scored steps
  double max_l1 = 0;   // the largest ||s||_1 of the path, warm-up included
};

// Simulates h (the outside h beyond its level, where given) for `steps` after a warm-up of a
// tenth; the score is the plain average reward or, with `shadow`, the controlled one.
Score simulate(const Model& model, const std::shared_ptr<const WorkConservingModel>& view,
               const QuadraticValue& h, const std::optional<OutsideValue>& outside,
               std::uint64_t steps, Rng rng, double limit, const std::atomic<bool>* stop,
               bool shadow, GreedyMethod method) {
  QuadraticPolicy policy(model, h, "quadratic", {}, view, outside, method);
  const std::size_t d = model.dim();
  std::vector<double> s = model.initial_state(), next(d);
  double reward = 0;
  const std::uint64_t warmup = steps / 10;
  double sum = 0, l1 = 0, peak = 0;
  // The two halves read as fitted (clip = false): the forward, clipped estimator of runs made
  // the search's choices worse on n_model_harrison (README), so the search stays as built.
  ShadowAverage average(d, shadow ? steps : 0, false, model.reward_bounds());
  Transitions next_law;
  for (std::uint64_t t = 0; t < warmup + steps; ++t) {
    if ((t & 1023) == 0 && stop && stop->load(std::memory_order_relaxed)) throw Interrupted{};
    const std::size_t a = policy.act(s);
    if (shadow && t >= warmup) {
      // The policy's own transitions of the action it chose, where it valued one.
      const Transitions* law = &policy.chosen_transitions();
      if (law->size() == 0) {
        (void)model.transitions(s, a, next_law);  // the policy has checked that they exist
        law = &next_law;
      }
      average.add(s, law->reward, *law);
    }
    model.sample(s, a, 1, rng, next, std::span<double>(&reward, 1));
    s.swap(next);
    const double norm = l1_norm(s);
    if (!(norm <= limit)) return {};
    peak = std::max(peak, norm);
    if (t >= warmup) {
      sum += reward;
      l1 += norm;
    }
  }
  const double n = static_cast<double>(steps);
  // A failed fit leaves the plain mean, which on a network that fills slowly from empty reads
  // better than the controlled means it would be ranked against: such a path loses instead.
  double score = sum / n;
  if (shadow) {
    const ShadowAverage::Reading r = average.reading();
    score = r.failed ? -INFINITY : r.value;
  }
  return {score, l1 / n, peak};
}

// Standard normal by Box-Muller from two uniforms of rng (1 - u keeps the log finite).
double normal(Rng& rng) {
  const double r = std::sqrt(-2.0 * std::log(1.0 - rng.uniform()));
  return r * std::cos(2.0 * std::numbers::pi * rng.uniform());
}

bool all_finite(const std::vector<double>& c) {
  return std::all_of(c.begin(), c.end(), [](double x) { return std::isfinite(x); });
}

// Streams: round r's candidates share Rng(seed, r + 1) (common random numbers); the
// validation stream is Rng(seed, 0); candidate i of round r is drawn from Rng(seed, r + 1, i + 1).
// Restart k runs its rounds with seed + k in place of seed and is validated on Rng(seed, 0);
// validation rerun j (1-based) of the start and of every finalist is Rng(seed, 0, j), a key no
// round uses.
constexpr Task kSearch = Task::kTest;

}  // namespace

void PolicySearchConfig::validate() const {
  if (rounds < 1) {
    throw Error("rounds", std::to_string(rounds), "at least 1");
  }
  if (population < 5) {
    throw Error("population", std::to_string(population),
                "at least 5 (the best fifth refits the Gaussian)");
  }
  if (train_steps < 10) {
    throw Error("train_steps", std::to_string(train_steps), "at least 10");
  }
  if (!(fallback_scale > 0) || !std::isfinite(fallback_scale)) {
    throw Error("fallback_scale", format_double(fallback_scale), "a finite number > 0");
  }
  if (!(spread > 0) || !std::isfinite(spread)) {
    throw Error("spread", format_double(spread), "a finite number > 0");
  }
  if (restarts < 1 || restarts > kMaxRestarts) {
    throw Error("restarts", std::to_string(restarts),
                "an integer in [1, " + std::to_string(kMaxRestarts) + "]");
  }
  if (validation_reruns < 0 || validation_reruns > kMaxValidationReruns) {
    throw Error("validation_reruns", std::to_string(validation_reruns),
                "an integer in [0, " + std::to_string(kMaxValidationReruns) + "]");
  }
  if (validation_steps != 0 && validation_steps < 10) {
    throw Error("validation_steps", std::to_string(validation_steps),
                "0 (4 x train_steps) or at least 10");
  }
}

PolicySearchConfig planner_config() {
  PolicySearchConfig c;
  c.population = 200;
  c.restarts = 2;
  c.validation_steps = 2000000;
  return c;
}

PolicySearchResult search_quadratic(const Model& model, const QuadraticValue& start,
                                    const PolicySearchConfig& config,
                                    std::shared_ptr<const WorkConservingModel> view) {
  config.validate();
  const std::size_t d = model.dim();
  const std::vector<double> start_c = start.coefficients();
  if (start_c.size() != QuadraticValue::num_coefficients(d)) {
    throw Error("start", std::to_string(start_c.size()) + " coefficients",
                std::to_string(QuadraticValue::num_coefficients(d)));
  }
  const std::uint64_t validation_steps =
      config.validation_steps != 0 ? config.validation_steps : 4 * config.train_steps;
  PolicySearchResult result;
  const Score base =
      simulate(model, view, start, std::nullopt, validation_steps, Rng(config.seed, 0, 0, kSearch),
               INFINITY, config.stop, config.shadow, config.method);
  result.start_reward = base.reward;
  result.evaluations = 1;
  // A candidate whose queues pass 20 times the start's mean level (and at least 1000 jobs) is
  // not going to win; stopping it keeps an unstable candidate from costing a whole run.
  const double limit =
      std::max({1000.0, 20.0 * base.mean_l1, 2.0 * l1_norm(model.initial_state())});
  // (A start whose own run reached no level, a NaN path, gets no fallback.)
  if (config.fallback && base.max_l1 > 0) {
    result.outside = OutsideValue{start, config.fallback_scale * base.max_l1};
  }

  // One cross-entropy search from the start on the streams of `seed`; its finalists are the
  // last mean and the last round's best candidate.
  std::vector<std::vector<double>> finalists;
  // The Gaussian's initial spread, the same for every restart.
  std::vector<double> sd(start_c.size());
  double diag = 0;
  for (std::size_t i = 0, k = d; i < d; k += d - i, ++i) {
    diag = std::max(diag, std::fabs(start_c[k]));
  }
  if (diag == 0) {  // a linear start: its scale per job of the mean level
    for (std::size_t i = 0; i < d; ++i) diag = std::max(diag, std::fabs(start_c[i]));
    diag /= std::max(1.0, base.mean_l1);
  }
  if (diag == 0) diag = 1;
  for (std::size_t i = 0; i < d; ++i) {
    sd[i] = config.spread * std::max(1.0, base.mean_l1) * diag;
  }
  for (std::size_t i = d; i < sd.size(); ++i) {
    sd[i] = config.spread * std::max(std::fabs(start_c[i]), diag);
  }

  // Progress: the rounds of every restart, then the validation runs as one more share of the
  // work (their steps against the rounds').
  double best_so_far = -INFINITY;
  std::int64_t rounds_done = 0;
  const double round_work =
      static_cast<double>(config.population) * static_cast<double>(config.train_steps);
  const double total_rounds = static_cast<double>(config.restarts * config.rounds);
  const double validation_work = static_cast<double>(validation_steps) *
                                 static_cast<double>(1 + 2 * config.restarts) *
                                 static_cast<double>(1 + config.validation_reruns);
  const double all_work = total_rounds * round_work + validation_work;
  auto report = [&](const std::string& stage, std::int64_t rounds) {
    if (!config.progress) return;
    TrainingProgress p;
    p.fraction = std::min(1.0, static_cast<double>(rounds) * round_work / all_work);
    p.stage = stage;
    p.best = std::isfinite(best_so_far) ? best_so_far : NAN;
    config.progress(p);
  };
  auto run_rounds = [&](std::uint64_t seed) {
    std::vector<double> mean = start_c;
    const auto pop = static_cast<std::size_t>(config.population);
    const std::size_t elite = std::max<std::size_t>(2, pop / 5);
    const std::size_t n = mean.size();
    // The Gaussian's covariance, full: the good policies of a network lie along ridges (one
    // server's switching curve is a linear combination of several coefficients), which a
    // diagonal Gaussian can only cross, never follow.
    std::vector<double> cov(n * n, 0.0), chol(n * n);
    for (std::size_t k = 0; k < n; ++k) cov[k * n + k] = sd[k] * sd[k];
    std::vector<std::vector<double>> members(pop, std::vector<double>(n));
    std::vector<double> scores(pop), z(n);
    double last_spread = 1.0;  // the spread recorded for a round that could not refit
    std::vector<std::size_t> order(pop);
    for (std::int64_t round = 0; round < config.rounds; ++round) {
      const auto r = static_cast<std::uint64_t>(round) + 1;
      cholesky_lower(cov, n, chol);
      for (std::size_t i = 0; i < pop; ++i) {
        Rng draw(seed, r, i + 1, kSearch);
        for (double& x : z) x = normal(draw);
        for (std::size_t k = 0; k < n; ++k) {
          double x = mean[k];
          for (std::size_t j = 0; j <= k; ++j) x += chol[k * n + j] * z[j];
          members[i][k] = x;
        }
      }
      tbb::parallel_for(
          tbb::blocked_range<std::size_t>(0, pop, 1),
          [&](const tbb::blocked_range<std::size_t>& range) {
            for (std::size_t i = range.begin(); i != range.end(); ++i) {
              // A Gaussian grown past the double range would act on NaN
              // comparisons: such a candidate loses instead.
              if (!all_finite(members[i])) {
                scores[i] = -INFINITY;
                continue;
              }
              scores[i] = simulate(model, view, QuadraticValue::from_coefficients(d, members[i]),
                                   result.outside, config.train_steps, Rng(seed, r, 0, kSearch),
                                   limit, config.stop, config.shadow, config.method)
                              .reward;
            }
          });
      result.evaluations += config.population;
      std::iota(order.begin(), order.end(), std::size_t{0});
      // Stable, so equal scores keep the drawing order: the same result on any thread count.
      std::stable_sort(order.begin(), order.end(),
                       [&](std::size_t a, std::size_t b) { return scores[a] > scores[b]; });
      result.round_best.push_back(scores[order[0]]);
      best_so_far = std::max(best_so_far, scores[order[0]]);
      report(fmt::format("restart {}/{}, round {}/{}", seed - config.seed + 1, config.restarts,
                         round + 1, config.rounds),
             ++rounds_done);
      result.round_median.push_back(scores[order[pop / 2]]);
      if (!std::isfinite(scores[order[elite - 1]])) {  // too few survivors to refit
        result.round_spread.push_back(last_spread);
        continue;
      }
      ++result.refits;
      // The elite's spread is measured from the old mean (CMA-ES's rank-mu update), so a step
      // along a ridge keeps its variance in that direction instead of collapsing onto the elite.
      std::vector<double> m(n, 0.0);
      for (std::size_t e = 0; e < elite; ++e) {
        for (std::size_t k = 0; k < n; ++k) m[k] += members[order[e]][k];
      }
      for (double& x : m) x /= static_cast<double>(elite);
      for (std::size_t k = 0; k < n; ++k) {
        for (std::size_t j = 0; j <= k; ++j) {
          double c = 0;
          for (std::size_t e = 0; e < elite; ++e) {
            c += (members[order[e]][k] - mean[k]) * (members[order[e]][j] - mean[j]);
          }
          // Smoothing (0.7 new, 0.3 old) keeps one lucky round from collapsing the Gaussian.
          cov[k * n + j] = cov[j * n + k] =
              0.7 * c / static_cast<double>(elite) + 0.3 * cov[k * n + j];
        }
      }
      for (std::size_t k = 0; k < n; ++k) mean[k] = 0.7 * m[k] + 0.3 * mean[k];
      double spread = 0;
      for (std::size_t k = 0; k < n; ++k) spread += cov[k * n + k] / (sd[k] * sd[k]);
      last_spread = std::sqrt(spread / static_cast<double>(n));
      result.round_spread.push_back(last_spread);
    }
    finalists.push_back(mean);
    finalists.push_back(members[order[0]]);
  };
  // Restarts: the same search on the streams of seed + k. A search's end depends on its
  // streams (on dg_reentrant_6 the long-run costs of single searches spread over 3%), and every
  // finalist is valued on the one validation stream below, so the best of several is chosen on
  // the same events.
  for (std::int64_t k = 0; k < config.restarts; ++k) {
    run_rounds(config.seed + static_cast<std::uint64_t>(k));
  }

  // Every finalist on the one validation stream, as parallel tasks (each reading in its slot,
  // so the same on any thread count). A last round with no survivors leaves its best as drawn,
  // possibly past the double range: it reads -infinity unrun. Candidate 0 is the start, k + 1
  // finalist k.
  std::vector<bool> runnable{true};
  for (const std::vector<double>& c : finalists) runnable.push_back(all_finite(c));
  auto value_of = [&](std::size_t c) {
    return c == 0 ? start : QuadraticValue::from_coefficients(d, finalists[c - 1]);
  };
  // The start's reruns run as its first run did: no divergence limit, nothing outside.
  const std::optional<OutsideValue> none;
  auto validate = [&](std::size_t c, std::uint64_t stream) {
    return simulate(model, view, value_of(c), c == 0 ? none : result.outside, validation_steps,
                    Rng(config.seed, 0, stream, kSearch), c == 0 ? INFINITY : limit, config.stop,
                    config.shadow, config.method)
        .reward;
  };
  std::vector<double> reading(runnable.size(), -INFINITY);
  reading[0] = base.reward;
  tbb::parallel_for(std::size_t{1}, reading.size(), [&](std::size_t c) {
    if (runnable[c]) reading[c] = validate(c, 0);
  });
  result.finalist_rewards.assign(reading.begin() + 1, reading.end());
  const auto reruns = static_cast<std::size_t>(config.validation_reruns);
  for (std::size_t c = 0; c < reading.size(); ++c) {
    if (runnable[c]) result.evaluations += static_cast<std::int64_t>(c > 0) + std::int64_t(reruns);
  }
  // Each reads its mean over every validation stream, and the best is kept, the earlier on a
  // tie (so the start wins ties; a NaN reading is never chosen and, for the start, never
  // beaten).
  if (reruns > 0) {
    std::vector<double> runs(reading.size() * reruns, -INFINITY);
    tbb::parallel_for(std::size_t{0}, runs.size(), [&](std::size_t i) {
      if (runnable[i / reruns]) runs[i] = validate(i / reruns, i % reruns + 1);
    });
    for (std::size_t c = 0; c < reading.size(); ++c) {
      if (!runnable[c]) continue;
      for (std::size_t j = 0; j < reruns; ++j) reading[c] += runs[c * reruns + j];
      reading[c] /= static_cast<double>(reruns + 1);
    }
    result.start_mean = reading[0];
    result.finalist_means.assign(reading.begin() + 1, reading.end());
  }
  std::size_t best = 0;
  for (std::size_t c = 1; c < reading.size(); ++c) {
    if (reading[c] > reading[best]) best = c;
  }
  result.final_reward = reading[best];
  result.value = value_of(best);
  if (config.progress) {
    TrainingProgress p;
    p.fraction = 1;
    p.stage = "finalists validated";
    p.best = result.final_reward;
    config.progress(p);
  }
  return result;
}

}  // namespace stablerl
