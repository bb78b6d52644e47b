#include "bench_kernels.hpp"

#include "careful_kernel.hpp"

#include <sys/resource.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <limits>

#include "stablerl/core/error.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl::bench {

namespace {

double clock_seconds(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

double thread_seconds() {
  return clock_seconds(CLOCK_THREAD_CPUTIME_ID);
}

std::int64_t peak_rss_kib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::int64_t>(u.ru_maxrss);  // KiB on Linux
}

double grid_state_bytes(double dim, double actions, double width, double depth) {
  // Copied from src/planning/grid_oracle.cpp, grid_state_bytes: key and point (16 d), per action
  // its edge range, reward and flag (25) and up to C children of 8 bytes, visit stamps and
  // values (40), the hash slot (~16), level lists (4 H).
  return 16 * dim + actions * (25 + 8 * width) + 56 + 4 * depth;
}

Timing rng_uniforms(std::uint64_t count, std::uint64_t seed) {
  // Four at a time (RngBlock), the fastest way this code has to draw a stream's outputs: the
  // models draw theirs in blocks too, and a floor drawn one by one (about 1.6x slower, the
  // generator's multiply latency) would flatter every kernel's ratio.
  Rng rng(seed);
  RngBlock<4> block(rng);
  Timing t;
  double acc = 0;
  const double t0 = thread_seconds();
  std::uint64_t i = 0;
  for (; i + 4 <= count; i += 4) {
    for (std::uint64_t bits : block.next()) acc += static_cast<double>(bits >> 11) * 0x1.0p-53;
  }
  block.store(rng);
  for (; i < count; ++i) acc += rng.uniform();
  t.seconds = thread_seconds() - t0;
  t.units = count;
  t.sink = acc;
  return t;
}

Timing model_samples(const Model& model, State s, std::uint64_t count, std::size_t batch,
                     std::uint64_t seed, bool one_uniform) {
  Rng rng(seed);
  std::vector<double> next(batch * model.dim()), rewards(batch);
  Transitions scratch;
  Timing t;
  double acc = 0;
  std::size_t a = 0;
  const double t0 = thread_seconds();
  for (std::uint64_t done = 0; done < count; done += batch) {
    // The model called here, not through a helper (spans passed on the stack stall a call).
    if (one_uniform) {
      model.sample_one_uniform(s, a, batch, rng, next, rewards, scratch);
    } else {
      model.sample(s, a, batch, rng, next, rewards);
    }
    acc += next[0] + rewards[0];
    a = (a + 1) % model.num_actions();
  }
  t.seconds = thread_seconds() - t0;
  t.units = t.samples = (count + batch - 1) / batch * batch;
  t.sink = acc;
  return t;
}

double uniforms_per_sample(const Model& model, State s, std::size_t batch, std::uint64_t samples,
                           bool one_uniform) {
  Rng used(99), copy(99);
  std::vector<double> next(batch * model.dim()), rewards(batch);
  Transitions scratch;
  std::size_t a = 0;
  std::uint64_t drawn = 0;
  for (; drawn < samples; drawn += batch) {
    if (one_uniform) {
      model.sample_one_uniform(s, a, batch, used, next, rewards, scratch);
    } else {
      model.sample(s, a, batch, used, next, rewards);
    }
    a = (a + 1) % model.num_actions();
  }
  const std::uint64_t marker = used.next_u64();
  const std::uint64_t cap = 1024 * drawn + 1024;
  std::uint64_t outputs = 0;
  while (copy.next_u64() != marker) {
    if (++outputs > cap) {
      throw Error("uniforms per sample", model.name(), "at most 1024 generator outputs a sample");
    }
  }
  return static_cast<double>(outputs) / static_cast<double>(drawn);
}

namespace {

// The configs are filled member by member, so that members added later keep their defaults.
SparseSamplingConfig vanilla_config(std::int64_t width, std::int64_t depth, double gamma,
                                    VanillaDraw draw = VanillaDraw::kSamples) {
  SparseSamplingConfig cfg;
  cfg.width = width;
  cfg.depth = depth;
  cfg.gamma = gamma;
  cfg.counts = draw == VanillaDraw::kCounts;
  cfg.one_uniform = draw == VanillaDraw::kOneUniform;
  return cfg;
}

// The row's record of how the oracle drew.
void record_draw(nlohmann::json& row, VanillaDraw draw) {
  row["counts"] = draw == VanillaDraw::kCounts;
  row["one_uniform"] = draw == VanillaDraw::kOneUniform;
}

GridOracleConfig grid_config(std::int64_t width, std::int64_t depth, double gamma, double eps) {
  GridOracleConfig cfg;
  cfg.width = width;
  cfg.depth = depth;
  cfg.gamma = gamma;
  cfg.eps = eps;
  return cfg;
}

// Calls `oracle` `calls` times at s, call i on the planning stream (1, 0, i), so that every
// round repeats the same calls; `after` sees the oracle after each call (outside no clock).
template <class After>
Timing oracle_calls(Oracle& oracle, State s, std::uint64_t calls, After&& after) {
  Timing t;
  double acc = 0;
  const double t0 = thread_seconds();
  for (std::uint64_t i = 0; i < calls; ++i) {
    Rng rng(1, 0, i, Task::kPlanning);
    const OracleEstimate& est = oracle.estimate(s, rng);
    acc += est.q[0];
    t.samples += est.samples;
    after();
  }
  t.seconds = thread_seconds() - t0;
  t.units = calls;
  t.sink = acc;
  return t;
}

// Calls one oracle until min_seconds of CPU time have passed, a fresh planning stream per call.
Timing time_oracle(Oracle& oracle, State s, double min_seconds, std::uint64_t seed) {
  Timing t;
  double acc = 0;
  const double t0 = thread_seconds();
  do {
    Rng rng(seed, 0, t.units, Task::kPlanning);
    const OracleEstimate& est = oracle.estimate(s, rng);
    acc += est.q[0];
    t.samples += est.samples;
    ++t.units;
    t.seconds = thread_seconds() - t0;
  } while (t.seconds < min_seconds);
  t.sink = acc;
  return t;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Runs per round that take about plan.seconds / plan.rounds, from one run's time.
std::uint64_t runs_per_round(double seconds_per_run, const RoundPlan& plan) {
  const double target = plan.seconds / plan.rounds;
  if (!(seconds_per_run > 0)) return 1;
  return static_cast<std::uint64_t>(std::clamp(std::ceil(target / seconds_per_run), 1.0, 1e7));
}

const nlohmann::json& kernel_named(const nlohmann::json& r, const std::string& name) {
  for (const auto& k : r["kernels"]) {
    if (k["name"] == name) return k;
  }
  throw Error("bench kernel", name, "a kernel of this report");
}

// One oracle point: the oracle, its three floors (sized to the samples the oracle drew in the
// same round) and any `extra` kernels, interleaved.
template <class After>
nlohmann::json oracle_point(Oracle& oracle, const Model& model, State s, std::size_t batch,
                            const RoundPlan& plan, After&& after, std::vector<Kernel> extra = {},
                            bool one_uniform = false) {
  // A warm-up call that sizes the rounds (and touches the oracle's buffers before any clock).
  const Timing warm = oracle_calls(oracle, s, 1, after);
  const std::uint64_t calls = runs_per_round(warm.seconds, plan);
  // The floors draw as the oracle draws: by the model's samples or one uniform each.
  const double ups = uniforms_per_sample(model, s, batch, 4096, one_uniform);
  std::uint64_t samples = warm.samples * calls;
  const auto c = static_cast<double>(calls);
  std::vector<Kernel> k;
  k.push_back({"oracle", c, [&] {
                 Timing t = oracle_calls(oracle, s, calls, after);
                 samples = t.samples;
                 return t;
               }});
  k.push_back({"pcg64_uniforms", c, [&] {
                 return rng_uniforms(
                     static_cast<std::uint64_t>(std::llround(static_cast<double>(samples) * ups)));
               }});
  k.push_back({"one_uniform_per_sample", c, [&] { return rng_uniforms(samples); }});
  k.push_back({"model_samples", c,
               [&] { return model_samples(model, s, samples, batch, 1, one_uniform); }});
  for (auto& e : extra) k.push_back(std::move(e));
  nlohmann::json r = interleaved(k, plan.rounds);
  const auto& o = kernel_named(r, "oracle");
  const double per_call = static_cast<double>(samples) / c;
  const double median_s = o["seconds_per_call_median"].get<double>();
  nlohmann::json floors;
  for (const char* name : {"pcg64_uniforms", "one_uniform_per_sample", "model_samples"}) {
    nlohmann::json f = kernel_named(r, name);
    f.erase("name");
    floors[name] = f;
  }
  floors["pcg64_uniforms"]["uniforms_per_call"] = per_call * ups;
  floors["one_uniform_per_sample"]["uniforms_per_call"] = per_call;
  floors["model_samples"]["samples_per_call"] = per_call;
  return {{"calls_per_round", calls},
          {"rounds", plan.rounds},
          {"samples_per_call", per_call},
          {"uniforms_per_sample", ups},
          {"seconds_per_call_median", median_s},
          {"seconds_per_call_min", o["seconds_per_call_min"]},
          {"seconds_per_call_rounds", o["seconds_per_call_rounds"]},
          {"ms_per_call", 1e3 * median_s},
          {"samples_per_second", median_s > 0 ? per_call / median_s : 0.0},
          {"floors", floors},
          {"ratio_to_rng_floor", floors["pcg64_uniforms"]["ratio_median"]},
          {"ratio_to_one_uniform_floor", floors["one_uniform_per_sample"]["ratio_median"]},
          {"ratio_to_model_floor", floors["model_samples"]["ratio_median"]},
          {"all_kernels", r}};
}

}  // namespace

Timing vanilla_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                      double gamma, double min_seconds, std::uint64_t seed) {
  SparseSamplingOracle oracle(model, vanilla_config(width, depth, gamma));
  return time_oracle(oracle, s, min_seconds, seed);
}

Timing grid_oracle(const Model& model, State s, std::int64_t width, std::int64_t depth,
                   double gamma, double eps, double min_seconds, std::uint64_t seed) {
  GridOracle oracle(model, grid_config(width, depth, gamma, eps));
  return time_oracle(oracle, s, min_seconds, seed);
}

// --- The reference: peer-style vanilla sparse sampling on two_queue ---------------------------

PeerSparseSampling::PeerSparseSampling(int width, int depth, double gamma, unsigned seed,
                                       std::vector<double> lambda, std::vector<double> mu)
    : width_(width), depth_(depth), gamma_(gamma), gen_(seed) {
  for (double p : lambda) arrive_.emplace_back(p);
  for (double p : mu) serve_.emplace_back(p);
}

std::vector<double> PeerSparseSampling::step(const std::vector<double>& x, int a) {
  std::vector<double> y = x;  // one copy per sample
  ++samples_;
  // Service first: the served queue completes a job, then every queue may receive one.
  if (y[a] > 0 && serve_[a](gen_)) y[a] -= 1;
  for (std::size_t k = 0; k < y.size(); ++k) {
    if (arrive_[k](gen_)) y[k] += 1;
  }
  return y;
}

double PeerSparseSampling::q_value(const std::vector<double>& x, int a, int level) {
  const double r = reward(x);
  if (level == depth_ - 1) return r;  // V^H = 0: no need to draw the last level
  double sum = 0;
  for (int i = 0; i < width_; ++i) sum += value(step(x, a), level + 1);
  return r + gamma_ * sum / width_;
}

double PeerSparseSampling::value(const std::vector<double>& x, int level) {
  double best = -std::numeric_limits<double>::infinity();
  for (int a = 0; a < static_cast<int>(serve_.size()); ++a) {
    best = std::max(best, q_value(x, a, level));
  }
  return best;
}

std::vector<double> PeerSparseSampling::q(const std::vector<double>& root) {
  std::vector<double> out(serve_.size());
  for (int a = 0; a < static_cast<int>(out.size()); ++a) out[a] = q_value(root, a, 0);
  return out;
}

// --- Interleaved rounds ---------------------------------------------------------------------

nlohmann::json interleaved(const std::vector<Kernel>& kernels, int rounds) {
  if (kernels.empty() || rounds < 1) throw Error("rounds", std::to_string(rounds), ">= 1");
  std::vector<std::vector<double>> per_call(kernels.size());
  double sink = 0;
  for (int r = 0; r < rounds; ++r) {
    for (std::size_t i = 0; i < kernels.size(); ++i) {
      const Timing t = kernels[i].run();
      per_call[i].push_back(t.seconds / kernels[i].calls);
      sink += t.sink;
    }
  }
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t i = 0; i < kernels.size(); ++i) {
    nlohmann::json k = {
        {"name", kernels[i].name},
        {"calls", kernels[i].calls},
        {"seconds_per_call_median", median(per_call[i])},
        {"seconds_per_call_min", *std::min_element(per_call[i].begin(), per_call[i].end())},
        {"seconds_per_call_rounds", per_call[i]}};
    if (i > 0) {
      std::vector<double> ratio;
      for (int r = 0; r < rounds; ++r) {
        const double f = per_call[i][static_cast<std::size_t>(r)];
        ratio.push_back(f > 0 ? per_call[0][static_cast<std::size_t>(r)] / f
                              : std::numeric_limits<double>::infinity());
      }
      k["ratio_median"] = median(ratio);
      k["ratio_min"] = *std::min_element(ratio.begin(), ratio.end());
      k["ratio_max"] = *std::max_element(ratio.begin(), ratio.end());
      k["ratio_rounds"] = ratio;
    }
    out.push_back(k);
  }
  return {{"rounds", rounds}, {"kernels", out}, {"sink", sink}};
}

nlohmann::json model_samples_report(const Model& model, State s, RoundPlan plan) {
  constexpr std::size_t kBatch = 4;
  const double ups = uniforms_per_sample(model, s, kBatch);
  std::uint64_t probe = 1 << 16;
  Timing t = model_samples(model, s, probe, kBatch);
  while (t.seconds < 1e-3 && probe < (std::uint64_t{1} << 34)) {
    probe *= 4;
    t = model_samples(model, s, probe, kBatch);
  }
  const std::uint64_t n = probe * runs_per_round(t.seconds, plan);
  std::vector<Kernel> k;
  k.push_back({"model_samples", 1, [&] { return model_samples(model, s, n, kBatch); }});
  k.push_back({"pcg64_uniforms", 1, [&] {
                 return rng_uniforms(
                     static_cast<std::uint64_t>(std::llround(static_cast<double>(n) * ups)));
               }});
  k.push_back({"one_uniform_per_sample", 1, [&] { return rng_uniforms(n); }});
  nlohmann::json r = interleaved(k, plan.rounds);
  const double median_s = kernel_named(r, "model_samples")["seconds_per_call_median"].get<double>();
  return {{"samples", n},
          {"batch", kBatch},
          {"uniforms_per_sample", ups},
          {"seconds", median_s},
          {"samples_per_second", static_cast<double>(n) / median_s},
          {"ratio_to_rng_floor", kernel_named(r, "pcg64_uniforms")["ratio_median"]},
          {"ratio_to_one_uniform_floor", kernel_named(r, "one_uniform_per_sample")["ratio_median"]},
          {"all_kernels", r}};
}

nlohmann::json oracle_report(const Model& model, State s,
                             const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                             double gamma, RoundPlan plan, VanillaDraw draw) {
  nlohmann::json rows = nlohmann::json::array();
  for (auto [c, h] : sizes) {
    SparseSamplingOracle oracle(model, vanilla_config(c, h, gamma, draw));
    nlohmann::json row = oracle_point(
        oracle, model, s, static_cast<std::size_t>(c), plan, [] {}, {},
        draw == VanillaDraw::kOneUniform);
    row["model"] = model.name();
    row["root"] = std::vector<double>(s.begin(), s.end());
    row["C"] = c;
    row["H"] = h;
    row["gamma"] = gamma;
    row["samples_per_call_exact"] = oracle.samples_per_call();
    record_draw(row, draw);
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json reference_report(const Model& two_queue, State s, std::int64_t width,
                                std::int64_t depth, double gamma, RoundPlan plan,
                                VanillaDraw draw) {
  SparseSamplingOracle oracle(two_queue, vanilla_config(width, depth, gamma, draw));
  PeerSparseSampling peer(static_cast<int>(width), static_cast<int>(depth), gamma, 1);
  const std::vector<double> root(s.begin(), s.end());
  // `n` calls of a reference kernel, call i on the planning stream (1, 0, i) where it takes
  // one (so the careful kernel repeats the oracle's calls), its samples counted by `samples`.
  const auto timed_calls = [](std::uint64_t n, auto&& call, auto&& samples) {
    Timing t;
    const std::uint64_t before = samples();
    const double t0 = thread_seconds();
    for (std::uint64_t i = 0; i < n; ++i) t.sink += call(i);
    t.seconds = thread_seconds() - t0;
    t.units = n;
    t.samples = samples() - before;
    return t;
  };
  auto peer_calls = [&](std::uint64_t n) {
    return timed_calls(
        n, [&](std::uint64_t) { return peer.q(root)[0]; }, [&] { return peer.samples(); });
  };
  CarefulSparseSampling careful(static_cast<int>(width), static_cast<int>(depth), gamma);
  const std::array<int, 2> careful_root{static_cast<int>(s[0]), static_cast<int>(s[1])};
  auto careful_calls = [&](std::uint64_t n) {
    return timed_calls(
        n,
        [&](std::uint64_t i) {
          Rng rng(1, 0, i, Task::kPlanning);
          return careful.q(careful_root, rng)[0];
        },
        [&] { return careful.samples(); });
  };
  // Each reference sized by its own warm-up call to the same share of a round as every kernel.
  const Timing warm = peer_calls(1);
  const std::uint64_t calls = runs_per_round(warm.seconds, plan);
  const Timing careful_warm = careful_calls(1);
  const std::uint64_t careful_n = runs_per_round(careful_warm.seconds, plan);
  std::vector<Kernel> extra;
  extra.push_back({"reference", static_cast<double>(calls), [&] { return peer_calls(calls); }});
  extra.push_back(
      {"careful", static_cast<double>(careful_n), [&] { return careful_calls(careful_n); }});
  nlohmann::json row = oracle_point(
      oracle, two_queue, s, static_cast<std::size_t>(width), plan, [] {}, std::move(extra),
      draw == VanillaDraw::kOneUniform);
  nlohmann::json ref = kernel_named(row["all_kernels"], "reference");
  std::vector<double> speedup;
  for (double r : ref["ratio_rounds"]) speedup.push_back(r > 0 ? 1 / r : 0.0);
  row["model"] = two_queue.name();
  row["root"] = root;
  row["C"] = width;
  row["H"] = depth;
  row["gamma"] = gamma;
  row["samples_per_call_exact"] = oracle.samples_per_call();
  record_draw(row, draw);
  nlohmann::json fine = kernel_named(row["all_kernels"], "careful");
  std::vector<double> against_careful;
  for (double r : fine["ratio_rounds"]) against_careful.push_back(r);
  row["careful"] = {
      {"implementation",
       "bench/careful_kernel.cpp CarefulSparseSampling: the same draws and sums as stablerl's "
       "oracle with the model's own samples (three outputs per sample, whatever this row's "
       "draw), for two_queue alone (integer state, no virtual call); its Q values are those "
       "of stablerl's oracle with the model's own draws, bit for bit"},
      {"calls_per_round", careful_n},
      {"samples_per_call", static_cast<double>(careful_warm.samples)},
      {"ms_per_call", 1e3 * fine["seconds_per_call_median"].get<double>()},
      {"seconds_per_call_median", fine["seconds_per_call_median"]},
      {"seconds_per_call_min", fine["seconds_per_call_min"]},
      {"oracle_over_careful_median", median(against_careful)},
      {"oracle_over_careful_min",
       *std::min_element(against_careful.begin(), against_careful.end())},
      {"oracle_over_careful_max",
       *std::max_element(against_careful.begin(), against_careful.end())}};
  row["reference"] = {
      {"implementation",
       "bench/bench_kernels.cpp PeerSparseSampling: std::mt19937, std::bernoulli_distribution, "
       "std::vector state copied per sample, recursion returning V"},
      {"calls_per_round", calls},
      {"samples_per_call", static_cast<double>(warm.samples)},
      {"seconds_per_call_median", ref["seconds_per_call_median"]},
      {"seconds_per_call_min", ref["seconds_per_call_min"]},
      {"ms_per_call", 1e3 * ref["seconds_per_call_median"].get<double>()},
      {"speedup_median", median(speedup)},
      {"speedup_min", *std::min_element(speedup.begin(), speedup.end())},
      {"speedup_max", *std::max_element(speedup.begin(), speedup.end())}};
  return row;
}

nlohmann::json grid_report(const Model& model, State s,
                           const std::vector<std::pair<std::int64_t, std::int64_t>>& sizes,
                           double gamma, double eps, RoundPlan plan, bool counts) {
  nlohmann::json rows = nlohmann::json::array();
  for (auto [c, h] : sizes) {
    const std::int64_t rss_before = peak_rss_kib();
    GridOracleConfig cfg = grid_config(c, h, gamma, eps);
    cfg.counts = counts;
    GridOracle oracle(model, cfg);
    std::size_t stored = 0;
    nlohmann::json row = oracle_point(oracle, model, s, static_cast<std::size_t>(c), plan,
                                      [&] { stored = std::max(stored, oracle.stored_states()); });
    const std::int64_t rss_after = peak_rss_kib();
    const double per_state =
        grid_state_bytes(static_cast<double>(model.dim()), static_cast<double>(model.num_actions()),
                         static_cast<double>(c), static_cast<double>(h));
    row["model"] = model.name();
    row["root"] = std::vector<double>(s.begin(), s.end());
    row["C"] = c;
    row["H"] = h;
    row["gamma"] = gamma;
    row["eps"] = eps;
    row["counts"] = counts;
    row["decisions_per_second"] = 1 / row["seconds_per_call_median"].get<double>();
    row["memory"] = {{"stored_states", stored},
                     {"bytes_per_state", per_state},
                     {"stored_bytes", static_cast<double>(stored) * per_state},
                     {"memory_bound_bytes",
                      GridOracle::memory_bound(model, c, h, eps, cfg.draw_leaves, cfg.max_nodes)},
                     {"rss_peak_growth_kib", rss_after - rss_before}};
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json oracle_sample_counts(const Model& model, State s, std::int64_t width,
                                    const std::vector<std::int64_t>& depths, double gamma,
                                    double eps) {
  nlohmann::json rows = nlohmann::json::array();
  for (std::int64_t h : depths) {
    SparseSamplingOracle vanilla(model, vanilla_config(width, h, gamma));
    GridOracle grid(model, grid_config(width, h, gamma, eps));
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
    SparseSamplingOracle probe(model, vanilla_config(width, h, gamma));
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

}  // namespace stablerl::bench

namespace stablerl::bench {
namespace {

struct WallCpu {
  double wall = 0, cpu = 0;
};

// `calls` calls of `oracle` at s inside `arena`, call i on the planning stream (1, 0, i): the
// wall time and the process's CPU time (every thread's) per call.
WallCpu arena_calls(Oracle& oracle, State s, std::uint64_t calls, tbb::task_arena& arena,
                    double& sink) {
  WallCpu t;
  arena.execute([&] {
    const double w0 = clock_seconds(CLOCK_MONOTONIC), c0 = clock_seconds(CLOCK_PROCESS_CPUTIME_ID);
    for (std::uint64_t i = 0; i < calls; ++i) {
      Rng rng(1, 0, i, Task::kPlanning);
      sink += oracle.estimate(s, rng).q[0];
    }
    t.wall = (clock_seconds(CLOCK_MONOTONIC) - w0) / static_cast<double>(calls);
    t.cpu = (clock_seconds(CLOCK_PROCESS_CPUTIME_ID) - c0) / static_cast<double>(calls);
  });
  return t;
}

nlohmann::json ratio_stats(const std::vector<double>& r) {
  return {{"median", median(r)},
          {"min", *std::min_element(r.begin(), r.end())},
          {"max", *std::max_element(r.begin(), r.end())},
          {"rounds", r}};
}

}  // namespace

nlohmann::json parallel_report(const Model& model, State s, const ParallelPoint& point,
                               RoundPlan plan) {
  auto make = [&](bool parallel) -> std::unique_ptr<Oracle> {
    if (point.oracle == "vanilla") {
      SparseSamplingConfig cfg = vanilla_config(point.width, point.depth, point.gamma,
                                                point.counts        ? VanillaDraw::kCounts
                                                : point.one_uniform ? VanillaDraw::kOneUniform
                                                                    : VanillaDraw::kSamples);
      cfg.parallel = parallel;
      return std::make_unique<SparseSamplingOracle>(model, cfg);
    }
    GridOracleConfig cfg = grid_config(point.width, point.depth, point.gamma, 1.0);
    cfg.counts = point.counts;
    cfg.parallel = parallel;
    return std::make_unique<GridOracle>(model, cfg);
  };
  auto sequential = make(false), parallel = make(true);
  tbb::task_arena one(1), two(2);
  double sink = 0;
  // Warm-up calls that size the rounds and grow every buffer before any clock.
  const WallCpu warm = arena_calls(*sequential, s, 1, one, sink);
  arena_calls(*parallel, s, 1, one, sink);
  arena_calls(*parallel, s, 1, two, sink);
  const std::uint64_t calls = runs_per_round(warm.wall, plan);
  std::vector<double> seq_ms, one_ms, two_ms, speedup, scaling, cpu_ratio;
  for (int r = 0; r < plan.rounds; ++r) {
    const WallCpu a = arena_calls(*sequential, s, calls, one, sink);
    const WallCpu b = arena_calls(*parallel, s, calls, one, sink);
    const WallCpu c = arena_calls(*parallel, s, calls, two, sink);
    seq_ms.push_back(1e3 * a.wall);
    one_ms.push_back(1e3 * b.wall);
    two_ms.push_back(1e3 * c.wall);
    speedup.push_back(a.wall / c.wall);
    scaling.push_back(b.wall / c.wall);
    cpu_ratio.push_back(c.cpu / b.cpu);
  }
  return {{"model", model.name()},
          {"root", std::vector<double>(s.begin(), s.end())},
          {"oracle", point.oracle},
          {"C", point.width},
          {"H", point.depth},
          {"counts", point.counts},
          {"one_uniform", point.one_uniform},
          {"calls_per_round", calls},
          {"rounds", plan.rounds},
          {"sequential_ms_median", median(seq_ms)},
          {"parallel_1_thread_ms_median", median(one_ms)},
          {"parallel_2_threads_ms_median", median(two_ms)},
          {"speedup_over_sequential", ratio_stats(speedup)},
          {"scaling_1_to_2_threads", ratio_stats(scaling)},
          {"cpu_time_ratio_2_to_1_threads", ratio_stats(cpu_ratio)},
          {"sink", sink}};
}

}  // namespace stablerl::bench
