#include "bench_kernels.hpp"

#include <chrono>

#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl::bench {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

Timing rng_uniforms(std::uint64_t count, std::uint64_t seed) {
  Rng rng(seed);
  Timing t;
  auto t0 = Clock::now();
  double acc = 0;
  for (std::uint64_t i = 0; i < count; ++i) acc += rng.uniform();
  t.seconds = since(t0);
  t.units = count;
  t.sink = acc;
  return t;
}

Timing model_samples(const Model& model, State s, std::uint64_t count, std::size_t batch,
                     std::uint64_t seed) {
  Rng rng(seed);
  std::vector<double> next(batch * model.dim()), rewards(batch);
  Timing t;
  double acc = 0;
  std::size_t a = 0;
  auto t0 = Clock::now();
  for (std::uint64_t done = 0; done < count; done += batch) {
    model.sample(s, a, batch, rng, next, rewards);
    acc += next[0] + rewards[0];
    a = (a + 1) % model.num_actions();
  }
  t.seconds = since(t0);
  t.units = t.samples = (count + batch - 1) / batch * batch;
  t.sink = acc;
  return t;
}

// Calls one oracle until min_seconds have passed, a fresh planning stream per call.
Timing time_oracle(Oracle& oracle, State s, double min_seconds, std::uint64_t seed) {
  Timing t;
  double acc = 0;
  auto t0 = Clock::now();
  do {
    Rng rng(seed, 0, t.units, Task::kPlanning);
    const OracleEstimate& est = oracle.estimate(s, rng);
    acc += est.q[0];
    t.samples += est.samples;
    ++t.units;
    t.seconds = since(t0);
  } while (t.seconds < min_seconds);
  t.sink = acc;
  return t;
}

Timing vanilla_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                      double gamma, double min_seconds, std::uint64_t seed) {
  SparseSamplingOracle oracle(model, {width, depth, gamma, false});
  return time_oracle(oracle, s, min_seconds, seed);
}

Timing grid_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                   double gamma, double eps, double min_seconds, std::uint64_t seed) {
  GridOracleConfig cfg;
  cfg.width = width;
  cfg.depth = depth;
  cfg.gamma = gamma;
  cfg.eps = eps;
  GridOracle oracle(model, cfg);
  return time_oracle(oracle, s, min_seconds, seed);
}

nlohmann::json grid_report(const Model& model, State s,
                           const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                           double gamma, double eps, double uniforms_per_sample,
                           double min_seconds) {
  nlohmann::json rows = nlohmann::json::array();
  for (auto [c, h] : sizes) {
    Timing grid = grid_oracle(model, s, c, h, gamma, eps, min_seconds);
    Timing floor_model = fastest_of_three(
        [&] { return model_samples(model, s, grid.samples, static_cast<std::size_t>(c)); });
    auto uniforms =
        static_cast<std::uint64_t>(static_cast<double>(grid.samples) * uniforms_per_sample);
    Timing floor_rng = fastest_of_three([&] { return rng_uniforms(uniforms); });
    const double calls = static_cast<double>(grid.units);
    rows.push_back({{"C", c},
                    {"H", h},
                    {"eps", eps},
                    {"calls", grid.units},
                    {"decisions_per_second", calls / grid.seconds},
                    {"samples_per_call", static_cast<double>(grid.samples) / calls},
                    {"samples_per_second", static_cast<double>(grid.samples) / grid.seconds},
                    {"floor_model_seconds", floor_model.seconds},
                    {"floor_rng_seconds", floor_rng.seconds},
                    {"ratio_to_model_floor", grid.seconds / floor_model.seconds},
                    {"ratio_to_rng_floor", grid.seconds / floor_rng.seconds},
                    {"sink", grid.sink + floor_model.sink + floor_rng.sink}});
  }
  return rows;
}

nlohmann::json oracle_sample_counts(const Model& model, State s, std::int64_t width,
                                    const std::vector<std::int64_t>& depths, double gamma,
                                    double eps) {
  nlohmann::json rows = nlohmann::json::array();
  for (std::int64_t h : depths) {
    SparseSamplingOracle vanilla(model, {width, h, gamma, false});
    GridOracleConfig cfg;
    cfg.width = width;
    cfg.depth = h;
    cfg.gamma = gamma;
    cfg.eps = eps;
    GridOracle grid(model, cfg);
    Rng rng(1, 0, 0, Task::kPlanning);
    const OracleEstimate& est = grid.estimate(s, rng);
    rows.push_back({{"C", width},
                    {"H", h},
                    {"vanilla_samples", vanilla.samples_per_call()},
                    {"grid_samples", est.samples},
                    {"grid_distinct_states", est.distinct_states}});
  }
  return rows;
}

nlohmann::json vanilla_largest_within(const Model& model, State s, std::int64_t width, double gamma,
                                      double seconds) {
  nlohmann::json best;
  for (std::int64_t h = 1; h <= 64; ++h) {
    SparseSamplingOracle probe(model, {width, h, gamma, false});
    // Predict from the last measured rate before trying, so that one step too far never runs
    // for minutes.
    if (!best.is_null() && best["samples_per_second"].get<double>() > 0) {
      double rate = best["samples_per_second"].get<double>();
      if (probe.samples_per_call() / rate > 2 * seconds) break;
    }
    Timing t = vanilla_oracle(model, s, width, h, gamma, 0.05);
    double per_call = t.seconds / static_cast<double>(t.units);
    if (per_call > seconds) break;
    best = {{"C", width},
            {"H", h},
            {"seconds_per_call", per_call},
            {"samples_per_call", static_cast<double>(t.samples) / static_cast<double>(t.units)},
            {"samples_per_second", static_cast<double>(t.samples) / t.seconds}};
  }
  return best;
}

nlohmann::json oracle_report(const Model& model, State s,
                             const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                             double gamma, double uniforms_per_sample, double min_seconds) {
  nlohmann::json rows = nlohmann::json::array();
  for (auto [c, h] : sizes) {
    Timing oracle = vanilla_oracle(model, s, c, h, gamma, min_seconds);
    // The floors are short loops: take the fastest of three so that one descheduling or a
    // clock ramp does not inflate them (which would flatter the oracle's ratio).
    Timing floor_model = fastest_of_three(
        [&] { return model_samples(model, s, oracle.samples, static_cast<std::size_t>(c)); });
    auto uniforms =
        static_cast<std::uint64_t>(static_cast<double>(oracle.samples) * uniforms_per_sample);
    Timing floor_rng = fastest_of_three([&] { return rng_uniforms(uniforms); });
    double per_call = oracle.seconds / static_cast<double>(oracle.units);
    rows.push_back(
        {{"C", c},
         {"H", h},
         {"calls", oracle.units},
         {"samples_per_call", static_cast<double>(oracle.samples) / oracle.units},
         {"seconds_per_call", per_call},
         {"oracle_samples_per_second", static_cast<double>(oracle.samples) / oracle.seconds},
         {"floor_model_seconds", floor_model.seconds},
         {"floor_rng_seconds", floor_rng.seconds},
         {"ratio_to_model_floor", oracle.seconds / floor_model.seconds},
         {"ratio_to_rng_floor", oracle.seconds / floor_rng.seconds},
         {"sink", oracle.sink + floor_model.sink + floor_rng.sink}});
  }
  return rows;
}

}  // namespace stablerl::bench
