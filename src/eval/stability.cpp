#include "stablerl/eval/stability.hpp"

#include <fmt/format.h>
#include <boost/math/distributions/students_t.hpp>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"

namespace stablerl {

double student_t_quantile(double p, double df) {
  if (!(df > 0)) throw Error("df", format_double(df), "degrees of freedom > 0");
  if (!(p > 0 && p < 1)) throw Error("p", format_double(p), "a probability in (0, 1)");
  return boost::math::quantile(boost::math::students_t_distribution<double>(df), p);
}

double student_t975(std::size_t df) {
  if (df < 1) throw Error("df", std::to_string(df), "an integer >= 1");
  return student_t_quantile(0.975, static_cast<double>(df));
}

namespace {

struct Ci {
  double mean = 0, lo = 0, hi = 0, se = 0;
};

Ci t_interval(const std::vector<double>& xs) {
  Ci c;
  const double n = static_cast<double>(xs.size());
  for (double x : xs) c.mean += x / n;
  if (xs.size() < 2) {
    c.lo = c.hi = c.mean;
    return c;
  }
  double ss = 0;
  for (double x : xs) ss += (x - c.mean) * (x - c.mean);
  c.se = std::sqrt(ss / (n - 1) / n);
  const double q = student_t975(xs.size() - 1);
  c.lo = c.mean - q * c.se;
  c.hi = c.mean + q * c.se;
  return c;
}

double quantile(std::vector<double> xs, double p) {
  if (xs.empty()) return NAN;
  std::sort(xs.begin(), xs.end());
  double pos = p * static_cast<double>(xs.size() - 1);
  std::size_t i = static_cast<std::size_t>(pos);
  double f = pos - static_cast<double>(i);
  return i + 1 < xs.size() ? xs[i] * (1 - f) + xs[i + 1] * f : xs[i];
}

}  // namespace

namespace {

std::vector<TailPoint> tails(const std::vector<std::span<const double>>& norms, std::size_t half,
                             std::size_t steps, std::vector<double> levels) {
  const std::size_t window = steps - half;
  if (levels.empty()) {
    double top = 0;
    for (const auto& n : norms) {
      top = std::max(top, *std::max_element(n.begin() + static_cast<long>(half),
                                            n.begin() + static_cast<long>(steps)));
    }
    for (int i = 0; i < 8; ++i) levels.push_back(top * i / 8.0);
  }
  std::vector<TailPoint> out;
  for (double b : levels) {
    std::vector<double> f;
    for (const auto& n : norms) {
      std::size_t above = 0;
      for (std::size_t t = half; t < steps; ++t) above += n[t] > b;
      f.push_back(static_cast<double>(above) / static_cast<double>(window));
    }
    const Ci c = t_interval(f);
    out.push_back({b, c.mean, std::max(0.0, c.lo), std::min(1.0, c.hi), c.se});
  }
  return out;
}

std::vector<ReturnTimes> return_times(const std::vector<std::span<const double>>& lyapunov,
                                      std::size_t half, std::size_t steps,
                                      std::vector<double> levels) {
  if (levels.empty()) {
    std::vector<double> pool;
    for (const auto& l : lyapunov) {
      pool.insert(pool.end(), l.begin() + static_cast<long>(half),
                  l.begin() + static_cast<long>(steps));
    }
    levels = {quantile(pool, 0.5), quantile(pool, 0.9)};
  }
  std::vector<ReturnTimes> out;
  for (double b : levels) {
    std::vector<double> lengths;
    std::size_t open = 0;
    for (const auto& l : lyapunov) {
      std::size_t start = 0;
      bool outside = false;
      for (std::size_t t = 0; t < steps; ++t) {
        if (!outside && l[t] > b) {
          outside = true;
          start = t;
        } else if (outside && l[t] <= b) {
          outside = false;
          lengths.push_back(static_cast<double>(t - start));
        }
      }
      open += outside;
    }
    ReturnTimes r;
    r.b = b;
    r.excursions = lengths.size();
    r.never_returned = open;
    r.mean = NAN;
    if (!lengths.empty()) {
      r.mean = 0;
      for (double x : lengths) r.mean += x / static_cast<double>(lengths.size());
    }
    r.median = quantile(lengths, 0.5);
    r.q90 = quantile(lengths, 0.9);
    r.q99 = quantile(lengths, 0.99);
    r.max = lengths.empty() ? NAN : *std::max_element(lengths.begin(), lengths.end());
    out.push_back(r);
  }
  return out;
}

std::vector<DriftBin> drift_by_level(const std::vector<std::span<const double>>& lyapunov,
                                     std::size_t steps, std::size_t bins_wanted) {
  double lmin = INFINITY, lmax = -INFINITY;
  for (const auto& l : lyapunov) {
    for (std::size_t t = 0; t + 1 < steps; ++t) {
      lmin = std::min(lmin, l[t]);
      lmax = std::max(lmax, l[t]);
    }
  }
  const std::size_t bins = std::max<std::size_t>(1, bins_wanted);
  const double width = lmax > lmin ? (lmax - lmin) / static_cast<double>(bins) : 1.0;
  std::vector<double> cnt(bins, 0), sum_l(bins, 0), sum_d(bins, 0), sum_d2(bins, 0);
  for (const auto& l : lyapunov) {
    for (std::size_t t = 0; t + 1 < steps; ++t) {
      auto k = std::min(bins - 1, static_cast<std::size_t>((l[t] - lmin) / width));
      const double d = l[t + 1] - l[t];
      cnt[k] += 1;
      sum_l[k] += l[t];
      sum_d[k] += d;
      sum_d2[k] += d * d;
    }
  }
  std::vector<DriftBin> out;
  for (std::size_t k = 0; k < bins; ++k) {
    if (cnt[k] == 0) continue;
    const double m = sum_d[k] / cnt[k];
    const double var = cnt[k] > 1 ? (sum_d2[k] - cnt[k] * m * m) / (cnt[k] - 1) : NAN;
    out.push_back({lmin + width * static_cast<double>(k), lmin + width * static_cast<double>(k + 1),
                   sum_l[k] / cnt[k], cnt[k], m, std::sqrt(std::max(0.0, var) / cnt[k])});
    if (std::isnan(var)) out.back().se = NAN;
  }
  return out;
}

// The trend of ||s_t|| over the window [half, steps) (the last 90% of the run), by batch means.
// Each replication's window is cut into B batches; their means y_rb at the batch midpoints x_b are
// nearly independent once a batch is long against the chain's autocorrelation time, so a regression
// over all R B batch means (one intercept per replication, a common slope) has R B - R - 1 degrees
// of freedom instead of the R - 1 of comparing the R per-replication slopes. That is what gives the
// test power at practical lengths (two_queue at load 0.95 under longest-queue, mean level 3.4, is
// judged stable by 2e5 x 4 steps; across replications it was still inconclusive at 2e5 x 4).
// The batches are checked: while the residuals' lag-1 autocorrelation exceeds 0.2, neighbouring
// batches merge (halving B, down to 8), the batch-size rule of Law and Carson. Where even 8
// batches stay correlated (a process with long memory, such as a null-recurrent or growing walk,
// whose deviations from a line are themselves a walk), the interval falls back to the
// across-replication Student-t interval, which needs no independence within a replication.
struct BatchFit {
  double slope = 0, se = 0, df = 0;
  std::vector<double> rep_slope, rep_se;  // each replication on its own batches (df B - 2)
  std::size_t batches = 0;
  bool independent = false;  // the lag-1 check passed
};

BatchFit batch_fit(const std::vector<std::span<const double>>& norms, std::size_t half,
                   std::size_t steps) {
  const std::size_t window = steps - half, reps = norms.size();
  std::size_t b = std::min<std::size_t>(32, window / 16);
  BatchFit fit;
  if (b < 4) return fit;
  // Batch means at the finest size; merging halves them pairwise.
  std::vector<std::vector<double>> y(reps, std::vector<double>(b));
  const double len = static_cast<double>(window) / static_cast<double>(b);
  for (std::size_t r = 0; r < reps; ++r) {
    for (std::size_t k = 0; k < b; ++k) {
      const auto lo = half + static_cast<std::size_t>(std::floor(len * static_cast<double>(k)));
      const auto hi = half + static_cast<std::size_t>(std::floor(len * static_cast<double>(k + 1)));
      double sum = 0;
      for (std::size_t t = lo; t < hi; ++t) sum += norms[r][t];
      y[r][k] = sum / static_cast<double>(hi - lo);
    }
  }
  while (true) {
    const double bb = static_cast<double>(b), xm = (bb - 1) / 2;
    double sxx = 0;
    for (std::size_t k = 0; k < b; ++k)
      sxx += (static_cast<double>(k) - xm) * (static_cast<double>(k) - xm);
    double sxy = 0;
    std::vector<double> ym(reps, 0.0);
    fit.rep_slope.assign(reps, 0.0);
    fit.rep_se.assign(reps, 0.0);
    for (std::size_t r = 0; r < reps; ++r) {
      for (double v : y[r]) ym[r] += v / bb;
      double rs = 0;
      for (std::size_t k = 0; k < b; ++k) rs += (static_cast<double>(k) - xm) * (y[r][k] - ym[r]);
      sxy += rs;
      fit.rep_slope[r] = rs / sxx;
    }
    const double slope = sxy / (static_cast<double>(reps) * sxx);
    // Residuals of the pooled fit and of each replication's own fit; lag-1 autocorrelation of
    // the pooled ones.
    double ss = 0, lag = 0, var = 0;
    for (std::size_t r = 0; r < reps; ++r) {
      double own = 0, own_lag = 0, prev = 0, own_prev = 0;
      for (std::size_t k = 0; k < b; ++k) {
        const double e = y[r][k] - ym[r] - slope * (static_cast<double>(k) - xm);
        ss += e * e;
        var += e * e;
        if (k) lag += e * prev;
        prev = e;
        const double o = y[r][k] - ym[r] - fit.rep_slope[r] * (static_cast<double>(k) - xm);
        own += o * o;
        if (k) own_lag += o * own_prev;
        own_prev = o;
      }
      // A replication's own interval allows for correlated batches: the AR(1) variance factor
      // (1 + rho) / (1 - rho) of its residuals' lag-1 autocorrelation. A growing replication's
      // deviations from its line form a walk (rho near 1), yet its slope stands far outside
      // even the widened interval; a null-recurrent one's does not.
      const double rho = own > 0 ? std::clamp(own_lag / own, 0.0, 0.99) : 0.0;
      fit.rep_se[r] = std::sqrt(own / (bb - 2) / sxx * (1 + rho) / (1 - rho));
    }
    const double rho = var > 0 ? lag / var : 0.0;
    fit.batches = b;
    fit.df = static_cast<double>(reps) * bb - static_cast<double>(reps) - 1;
    fit.slope = slope;
    fit.se = fit.df > 0 ? std::sqrt(ss / fit.df / (static_cast<double>(reps) * sxx)) : 0.0;
    fit.independent = rho <= 0.2;
    if (fit.independent || b <= 8) break;
    // Merge neighbouring batches (b is even from 32 down).
    for (auto& row : y) {
      for (std::size_t k = 0; k < b / 2; ++k) row[k] = (row[2 * k] + row[2 * k + 1]) / 2;
      row.resize(b / 2);
    }
    b /= 2;
  }
  // Slopes per batch index, back to per step.
  const double per_step = static_cast<double>(window) / static_cast<double>(fit.batches);
  fit.slope /= per_step;
  fit.se /= per_step;
  for (auto& x : fit.rep_slope) x /= per_step;
  for (auto& x : fit.rep_se) x /= per_step;
  return fit;
}

Growth growth(const std::vector<std::span<const double>>& norms, std::size_t half,
              std::size_t steps, double threshold, BatchFit& fit, std::vector<double>& levels) {
  const std::size_t window = steps - half;
  // Across replications: each replication's least-squares slope over the window.
  std::vector<double> slopes;
  levels.clear();
  const double tm = (static_cast<double>(half) + static_cast<double>(steps - 1)) / 2;
  double sxx = 0;
  for (std::size_t t = half; t < steps; ++t)
    sxx += (static_cast<double>(t) - tm) * (static_cast<double>(t) - tm);
  for (const auto& n : norms) {
    double ym = 0, sxy = 0;
    for (std::size_t t = half; t < steps; ++t) ym += n[t] / static_cast<double>(window);
    for (std::size_t t = half; t < steps; ++t) sxy += (static_cast<double>(t) - tm) * (n[t] - ym);
    slopes.push_back(sxy / sxx);
    levels.push_back(ym);
  }
  const Ci across = t_interval(slopes);
  const Ci level = t_interval(levels);
  // The chain's own scale: the mean one-step change |n_{t+1} - n_t| over the window.
  double moves = 0, count = 0;
  for (const auto& n : norms) {
    for (std::size_t t = half; t + 1 < steps; ++t) moves += std::fabs(n[t + 1] - n[t]);
    count += static_cast<double>(steps - half - 1);
  }
  fit = batch_fit(norms, half, steps);
  Growth g;
  g.mean_level = level.mean;
  g.rise_threshold = threshold;
  g.step_scale = count > 0 ? moves / count : 0.0;
  if (fit.independent && fit.df >= 1) {
    const double q = student_t_quantile(0.975, fit.df);
    g.slope = fit.slope;
    g.slope_lo = fit.slope - q * fit.se;
    g.slope_hi = fit.slope + q * fit.se;
    g.method = fmt::format("batch means ({} batches per replication)", fit.batches);
  } else {
    g.slope = across.mean;
    g.slope_lo = across.lo;
    g.slope_hi = across.hi;
    g.method = "across replications (batch means stayed correlated)";
  }
  g.rise_over_window = level.mean > 0 ? g.slope * static_cast<double>(window) / level.mean : 0.0;
  return g;
}

Envelope envelope(const std::vector<std::span<const double>>& norms, std::size_t steps) {
  Envelope e;
  for (const auto& n : norms) {
    for (std::size_t t = 3; t < steps; ++t) {
      const double l = std::log(static_cast<double>(t));
      const double ratio = n[t] / (l * l);
      if (ratio > e.max_norm_over_log2t) {
        e.max_norm_over_log2t = ratio;
        e.at_t = t;
      }
    }
  }
  return e;
}

constexpr double kDriftFraction = 0.005;

void decide(StabilityReport& rep, double span, const BatchFit& fit,
            const std::vector<double>& levels) {
  const Growth& g = rep.growth;
  const double lo = g.mean_level > 0 ? g.slope_lo * span / g.mean_level : 0.0;
  const double hi = g.mean_level > 0 ? g.slope_hi * span / g.mean_level : 0.0;
  const std::string ci = fmt::format("{:.3g} per step, 95% CI [{:.3g}, {:.3g}] ({})", g.slope,
                                     g.slope_lo, g.slope_hi, g.method);
  // Replications one by one (Bonferroni over R): one that grows linearly makes the run
  // unstable, whatever the others do.
  const std::size_t reps = levels.size();
  if (fit.batches >= 8 && reps >= 1) {
    const double q = student_t_quantile(1 - 0.025 / static_cast<double>(reps),
                                        static_cast<double>(fit.batches) - 2);
    for (std::size_t r = 0; r < reps; ++r) {
      const double low = fit.rep_slope[r] - q * fit.rep_se[r];
      if (levels[r] > 0 && low * span / levels[r] > g.rise_threshold) {
        rep.verdict = "unstable";
        rep.reason = fmt::format(
            "replication {}: ||s|| grows at {:.3g} per step (lower bound {:.3g}), +{:.0f}% of "
            "its mean level {:.3g} over the last 90% of the run",
            r, fit.rep_slope[r], low, 100 * fit.rep_slope[r] * span / levels[r], levels[r]);
        return;
      }
    }
  }
  if (rep.replications < 2) {
    rep.verdict = "inconclusive";
    rep.reason =
        "a single replication gives no confidence interval for the trend; run with "
        "--reps 2 or more";
  } else if (g.mean_level == 0) {
    rep.verdict = "stable";
    rep.reason = "the state stayed at 0 throughout the trend window of every replication";
  } else if (hi < g.rise_threshold) {
    rep.verdict = "stable";
    rep.reason = fmt::format(
        "no growth: ||s|| trends at {}; over the last 90% of the run even the upper bound is "
        "a {:+.1f}% change of its mean level {:.3g}",
        ci, 100 * hi, g.mean_level);
  } else if (hi < 2 * g.rise_threshold && g.slope_hi < kDriftFraction * g.step_scale) {
    // A low level makes the relative rise noisy: then also accept a slope bound tied to the
    // chain's own scale, below 0.5% of the typical one-step change of ||s||. A system that is
    // unstable (linear growth) or null recurrent (sqrt(t) growth, a rise of ~95% of its level)
    // fails the rise condition whatever its slope.
    rep.verdict = "stable";
    rep.reason = fmt::format(
        "no growth: ||s|| trends at {}; even the upper bound is below {:.1f}% of its typical "
        "one-step change {:.3g}, and a {:+.1f}% change of its mean level {:.3g} at most",
        ci, 100 * kDriftFraction, g.step_scale, 100 * hi, g.mean_level);
  } else if (lo > g.rise_threshold) {
    rep.verdict = "unstable";
    rep.reason = fmt::format(
        "||s|| grows at {} (over the last 90% of the run +{:.0f}% of its mean "
        "level {:.3g})",
        ci, 100 * g.slope * span / g.mean_level, g.mean_level);
  } else {
    rep.verdict = "inconclusive";
    rep.reason = fmt::format(
        "||s|| trends at {}, which cannot be told apart from a {:.0f}% "
        "rise over the last 90% of the run; run longer or with more replications",
        ci, 100 * g.rise_threshold);
  }
}

}  // namespace

StabilityReport diagnose(const std::vector<std::span<const double>>& norms,
                         const std::vector<std::span<const double>>& lyapunov,
                         const StabilityOptions& options) {
  if (norms.empty() || norms.size() != lyapunov.size()) {
    throw Error("diagnostics need the same replications of norms and Lyapunov values");
  }
  std::size_t steps = norms[0].size();
  for (std::size_t r = 0; r < norms.size(); ++r) {
    steps = std::min({steps, norms[r].size(), lyapunov[r].size()});
  }
  if (steps < 4) throw Error("steps", std::to_string(steps), "at least 4 steps for diagnostics");
  const std::size_t half = steps / 2;
  StabilityReport rep;
  rep.steps = steps;
  rep.replications = norms.size();
  rep.window_from = half;
  rep.window_to = steps;
  rep.tail = tails(norms, half, steps, options.tail_levels);
  rep.return_times = return_times(lyapunov, half, steps, options.return_levels);
  rep.drift = drift_by_level(lyapunov, steps, options.drift_bins);
  BatchFit fit;
  std::vector<double> levels;
  // The trend is read over the last 90% of the run (the first 10% is warm-up): a longer window
  // than the tails' second half, because the rise's uncertainty falls like 1/sqrt(window).
  const std::size_t from = steps / 10;
  rep.growth = growth(norms, from, steps, options.rise_threshold, fit, levels);
  rep.growth.from = from;
  rep.growth.to = steps;
  rep.envelope = envelope(norms, steps);
  rep.slope = rep.growth.slope;
  rep.slope_lo = rep.growth.slope_lo;
  rep.slope_hi = rep.growth.slope_hi;
  decide(rep, static_cast<double>(steps - from), fit, levels);
  return rep;
}

}  // namespace stablerl
