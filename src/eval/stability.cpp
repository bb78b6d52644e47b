#include "stablerl/eval/stability.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "stablerl/core/error.hpp"

namespace stablerl {

double student_t975(std::size_t df) {
  static const double table[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306,
                                 2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
                                 2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
                                 2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  if (df < 1) throw Error("df", std::to_string(df), "an integer >= 1");
  if (df <= 30) return table[df - 1];
  if (df <= 40) return 2.042 + (2.021 - 2.042) * (static_cast<double>(df) - 30) / 10;
  if (df <= 60) return 2.021 + (2.000 - 2.021) * (static_cast<double>(df) - 40) / 20;
  if (df <= 120) return 2.000 + (1.980 - 2.000) * (static_cast<double>(df) - 60) / 60;
  return 1.960;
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

Growth growth(const std::vector<std::span<const double>>& norms, std::size_t half,
              std::size_t steps, double threshold) {
  const std::size_t window = steps - half;
  std::vector<double> slopes, means;
  const double tm = (static_cast<double>(half) + static_cast<double>(steps - 1)) / 2;
  double sxx = 0;
  for (std::size_t t = half; t < steps; ++t)
    sxx += (static_cast<double>(t) - tm) * (static_cast<double>(t) - tm);
  for (const auto& n : norms) {
    double ym = 0, sxy = 0;
    for (std::size_t t = half; t < steps; ++t) ym += n[t] / static_cast<double>(window);
    for (std::size_t t = half; t < steps; ++t) sxy += (static_cast<double>(t) - tm) * (n[t] - ym);
    slopes.push_back(sxy / sxx);
    means.push_back(ym);
  }
  const Ci slope = t_interval(slopes);
  const Ci level = t_interval(means);
  Growth g;
  g.slope = slope.mean;
  g.slope_lo = slope.lo;
  g.slope_hi = slope.hi;
  g.mean_level = level.mean;
  g.rise_over_window = level.mean > 0 ? slope.mean * static_cast<double>(window) / level.mean : 0.0;
  g.rise_threshold = threshold;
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

void decide(StabilityReport& rep, double span) {
  const Growth& g = rep.growth;
  const double lo = g.mean_level > 0 ? g.slope_lo * span / g.mean_level : 0.0;
  const double hi = g.mean_level > 0 ? g.slope_hi * span / g.mean_level : 0.0;
  const std::string ci =
      fmt::format("{:.3g} per step, 95% CI [{:.3g}, {:.3g}]", g.slope, g.slope_lo, g.slope_hi);
  if (rep.replications < 2) {
    rep.verdict = "inconclusive";
    rep.reason =
        "a single replication gives no confidence interval for the trend; run with "
        "--reps 2 or more";
  } else if (g.mean_level == 0) {
    rep.verdict = "stable";
    rep.reason = "the state stayed at 0 throughout the second half of every replication";
  } else if (hi < g.rise_threshold) {
    rep.verdict = "stable";
    rep.reason = fmt::format(
        "no growth: ||s|| trends at {}; over the second half even the upper bound is a "
        "{:+.1f}% change of its mean level {:.3g}",
        ci, 100 * hi, g.mean_level);
  } else if (lo > g.rise_threshold) {
    rep.verdict = "unstable";
    rep.reason = fmt::format(
        "||s|| grows at {} (over the second half +{:.0f}% of its mean "
        "level {:.3g})",
        ci, 100 * g.slope * span / g.mean_level, g.mean_level);
  } else {
    rep.verdict = "inconclusive";
    rep.reason = fmt::format(
        "||s|| trends at {}, which cannot be told apart from a {:.0f}% "
        "rise over the second half; run longer or with more replications",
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
  rep.growth = growth(norms, half, steps, options.rise_threshold);
  rep.envelope = envelope(norms, steps);
  rep.slope = rep.growth.slope;
  rep.slope_lo = rep.growth.slope_lo;
  rep.slope_hi = rep.growth.slope_hi;
  decide(rep, static_cast<double>(steps - half));
  return rep;
}

}  // namespace stablerl
