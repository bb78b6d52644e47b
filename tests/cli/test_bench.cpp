// bench/'s kernels and `stablerl bench`: the peer-style reference estimates what stablerl's
// vanilla oracle estimates, the interleaved rounds compute per-round ratios, and the command's
// JSON carries every figure. No test asserts on a time.

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "bench_kernels.hpp"
#include "careful_kernel.hpp"
#include "cli_harness.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace {

using namespace stablerl;

struct Moments {
  double sum = 0, sum_sq = 0;
  int n = 0;
  void add(double x) {
    sum += x;
    sum_sq += x * x;
    ++n;
  }
  double mean() const { return sum / n; }
  double variance() const { return (sum_sq - sum * sum / n) / (n - 1); }
};

SparseSamplingConfig vanilla(std::int64_t c, std::int64_t h) {
  SparseSamplingConfig cfg;
  cfg.width = c;
  cfg.depth = h;
  cfg.gamma = 0.9;
  return cfg;
}

// Means of Q(s, serve1), Q(s, serve2) and their difference over 2000 seeded calls of each
// implementation agree within 4.5 standard errors of the difference of two means (Welch).
TEST(BenchReference, AgreesWithSparseSamplingInDistribution) {
  auto model = builtin_models().create("two_queue");
  const std::vector<double> root{5, 3};
  SparseSamplingOracle oracle(*model, vanilla(4, 3));
  bench::PeerSparseSampling peer(4, 3, 0.9, 20240611u);
  constexpr int kCalls = 2000;
  std::array<Moments, 3> ours, theirs;
  for (int i = 0; i < kCalls; ++i) {
    Rng rng(7, 0, static_cast<std::uint64_t>(i), Task::kPlanning);
    const OracleEstimate& est = oracle.estimate(root, rng);
    ours[0].add(est.q[0]);
    ours[1].add(est.q[1]);
    ours[2].add(est.q[0] - est.q[1]);
    const std::vector<double> q = peer.q(root);
    theirs[0].add(q[0]);
    theirs[1].add(q[1]);
    theirs[2].add(q[0] - q[1]);
  }
  for (std::size_t k = 0; k < 3; ++k) {
    const double se = std::sqrt(ours[k].variance() / kCalls + theirs[k].variance() / kCalls);
    ASSERT_GT(se, 0);
    EXPECT_LE(std::fabs(ours[k].mean() - theirs[k].mean()), 4.5 * se)
        << "statistic " << k << ": stablerl " << ours[k].mean() << ", reference "
        << theirs[k].mean() << ", standard error " << se;
  }
  // Same tree, same leaf skipping: the same number of samples per call.
  EXPECT_EQ(static_cast<double>(peer.samples()) / kCalls, oracle.samples_per_call());
}

TEST(BenchReference, DrawsTheVanillaSampleCountAtEightSix) {
  auto model = builtin_models().create("two_queue");
  SparseSamplingOracle oracle(*model, vanilla(8, 6));
  EXPECT_EQ(oracle.samples_per_call(), 1118480.0);
  bench::PeerSparseSampling peer(8, 6, 0.9, 1);
  const std::vector<double> q = peer.q({5, 3});
  EXPECT_EQ(q.size(), 2u);
  EXPECT_EQ(peer.samples(), 1118480u);
  Rng rng(1, 0, 0, Task::kPlanning);
  EXPECT_EQ(oracle.estimate(std::vector<double>{5, 3}, rng).samples, 1118480u);
}

// The careful kernel is stablerl's oracle written for two_queue alone: the same draws and sums,
// so the same Q values bit for bit (and the same samples), from roots with empty queues too.
TEST(BenchReference, CarefulKernelIsTheOracleBitForBit) {
  auto model = builtin_models().create("two_queue");
  for (auto [c, h] : std::vector<std::pair<int, int>>{{1, 1}, {3, 2}, {4, 3}, {8, 6}}) {
    SparseSamplingOracle oracle(*model, vanilla(c, h));
    bench::CarefulSparseSampling careful(c, h, 0.9);
    std::uint64_t samples = 0;
    for (const std::array<int, 2> root : {std::array<int, 2>{5, 3}, {0, 0}, {0, 2}, {1, 0}}) {
      for (std::uint64_t seed = 0; seed < 3; ++seed) {
        Rng ours(seed, 0, 0, Task::kPlanning), theirs(seed, 0, 0, Task::kPlanning);
        const OracleEstimate& est = oracle.estimate(
            std::vector<double>{static_cast<double>(root[0]), static_cast<double>(root[1])}, ours);
        const std::array<double, 2> q = careful.q(root, theirs);
        samples += est.samples;
        EXPECT_EQ(est.q[0], q[0]) << "C " << c << " H " << h << " root " << root[0] << root[1];
        EXPECT_EQ(est.q[1], q[1]) << "C " << c << " H " << h << " root " << root[0] << root[1];
        EXPECT_EQ(ours.next_u64(), theirs.next_u64()) << "the same outputs drawn";
      }
    }
    EXPECT_EQ(careful.samples(), samples);
  }
}

TEST(BenchKernels, InterleavedRatiosArePerRound) {
  // Fake kernels with fixed "times": kernel 0 costs 2 s for 2 calls, kernel 1 costs 1, 2, 4 s
  // in rounds 1, 2, 3 for 1 call.
  int round = 0;
  const std::array<double, 3> floor_seconds{1, 2, 4};
  std::vector<bench::Kernel> k;
  k.push_back({"measured", 2, [] {
                 bench::Timing t;
                 t.seconds = 2;
                 return t;
               }});
  k.push_back({"floor", 1, [&] {
                 bench::Timing t;
                 t.seconds = floor_seconds[static_cast<std::size_t>(round++)];
                 return t;
               }});
  const nlohmann::json r = bench::interleaved(k, 3);
  ASSERT_EQ(r["kernels"].size(), 2u);
  const auto& m = r["kernels"][0];
  const auto& f = r["kernels"][1];
  EXPECT_DOUBLE_EQ(m["seconds_per_call_median"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(f["seconds_per_call_median"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(f["seconds_per_call_min"].get<double>(), 1.0);
  // Per round: 1 / 1, 1 / 2, 1 / 4.
  EXPECT_DOUBLE_EQ(f["ratio_median"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(f["ratio_min"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(f["ratio_max"].get<double>(), 1.0);
  EXPECT_FALSE(m.contains("ratio_median"));
}

TEST(BenchKernels, CountsTheUniformsASampleConsumes) {
  auto model = builtin_models().create("two_queue");
  // One service draw and one arrival draw per queue, whatever the state.
  EXPECT_EQ(bench::uniforms_per_sample(*model, std::vector<double>{5, 3}, 4), 3.0);
  EXPECT_EQ(bench::uniforms_per_sample(*model, std::vector<double>{0, 0}, 8), 3.0);
  // One output per sample drawn by sample_one_uniform, in blocks of four or not.
  for (std::size_t batch : {4, 5, 8}) {
    EXPECT_EQ(bench::uniforms_per_sample(*model, std::vector<double>{5, 3}, batch, 4096, true), 1.0)
        << batch;
  }
}

TEST(BenchKernels, GridStateBytesIsTheOraclesFormula) {
  // memory_bound = min(state_bound, max_nodes) x grid_state_bytes + buffers + the dense index
  // (8 bytes per cell of the box within H steps: (2H + 1)^2 on two_queue, whose queues move by
  // at most 1 per step) + 1024 (see src/planning/grid_oracle.cpp): the bench's copy must stay
  // the library's formula.
  auto model = builtin_models().create("two_queue");
  for (auto [c, h] : std::vector<std::pair<std::int64_t, std::int64_t>>{{50, 30}, {4, 3}}) {
    const double states = std::min(GridOracle::state_bound(*model, c, h, 1.0, false),
                                   static_cast<double>(std::uint64_t{1} << 24));
    const double d = 2, a = 2, cc = static_cast<double>(c);
    const double buffers = cc * (16 * d + 8) + a * cc * 8;
    EXPECT_DOUBLE_EQ(GridOracle::memory_bound(*model, c, h, 1.0, false, std::uint64_t{1} << 24),
                     states * bench::grid_state_bytes(d, a, cc, static_cast<double>(h)) + buffers +
                         8 * std::pow(2.0 * static_cast<double>(h) + 1, 2) + 1024);
  }
}

// Runs stablerl with its stdout on a pipe and its stderr discarded (no shell).
std::pair<int, std::string> stdout_of(std::vector<std::string> args) {
  args.insert(args.begin(), STABLERL_BIN);
  const stablerl::testing::Outcome o = stablerl::testing::run_program(
      std::move(args), nullptr, stablerl::testing::Stderr::kDiscarded);
  return {o.status, o.output};
}

void expect_floors(const nlohmann::json& row) {
  for (const char* f : {"pcg64_uniforms", "one_uniform_per_sample", "model_samples"}) {
    ASSERT_TRUE(row["floors"].contains(f)) << f;
    EXPECT_GT(row["floors"][f]["ratio_median"].get<double>(), 0) << f;
    EXPECT_LE(row["floors"][f]["ratio_min"].get<double>(),
              row["floors"][f]["ratio_median"].get<double>())
        << f;
  }
  EXPECT_EQ(row["seconds_per_call_rounds"].size(), 3u);
}

// --json to stdout (the table then on stderr) and --out FILE write the same figures.
TEST(BenchCli, JsonCarriesEveryFigure) {
  const auto file = std::filesystem::temp_directory_path() / "stablerl_bench_test.json";
  std::filesystem::remove(file);
  auto [status, out] =
      stdout_of({"bench", "--seconds", "0.01", "--rounds", "3", "--json", "--out", file.string()});
  ASSERT_EQ(status, 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  std::ifstream in(file);
  EXPECT_EQ(nlohmann::json::parse(in), j);
  EXPECT_EQ(j["rounds"], 3);
  EXPECT_EQ(j["model_samples"]["uniforms_per_sample"], 3.0);
  ASSERT_EQ(j["oracle"].size(), 3u);
  for (const auto& row : j["oracle"]) {
    expect_floors(row);
    EXPECT_EQ(row["samples_per_call"].get<double>(), row["samples_per_call_exact"].get<double>());
  }
  EXPECT_EQ(j["oracle"][2]["C"], 8);
  EXPECT_EQ(j["oracle"][2]["H"], 6);
  EXPECT_EQ(j["oracle"][2]["samples_per_call"], 1118480.0);
  EXPECT_EQ(j["reference"]["reference"]["samples_per_call"], 1118480.0);
  EXPECT_GT(j["reference"]["reference"]["speedup_median"].get<double>(), 0);
  // The careful kernel beside both reference rows, drawing the oracle's tree.
  for (const char* key : {"reference", "reference_one_uniform"}) {
    const auto& careful = j[key]["careful"];
    EXPECT_EQ(careful["samples_per_call"], 1118480.0) << key;
    EXPECT_GE(careful["calls_per_round"].get<double>(), 1) << key;
    EXPECT_GT(careful["ms_per_call"].get<double>(), 0) << key;
  }
  // The vanilla oracle at C = 50 by samples, then with outcome counts at (8, 6) and (50, 4).
  ASSERT_EQ(j["oracle_counts"].size(), 3u);
  const std::vector<std::tuple<int, int, bool>> counted{
      {50, 4, false}, {8, 6, true}, {50, 4, true}};
  for (std::size_t i = 0; i < counted.size(); ++i) {
    const auto& row = j["oracle_counts"][i];
    EXPECT_EQ(row["C"], std::get<0>(counted[i]));
    EXPECT_EQ(row["H"], std::get<1>(counted[i]));
    EXPECT_EQ(row["counts"], std::get<2>(counted[i]));
    expect_floors(row);
    EXPECT_EQ(row["samples_per_call"].get<double>(), row["samples_per_call_exact"].get<double>());
  }
  // One uniform per sample at (8, 6), beside the reference, and at (50, 4); its floors count
  // the one output per sample it draws.
  ASSERT_EQ(j["oracle_one_uniform"].size(), 2u);
  EXPECT_GT(j["reference_one_uniform"]["reference"]["speedup_median"].get<double>(), 0);
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& row = j["oracle_one_uniform"][i];
    EXPECT_EQ(row["C"], i == 0 ? 8 : 50);
    EXPECT_EQ(row["one_uniform"], true);
    EXPECT_EQ(row["counts"], false);
    EXPECT_EQ(row["uniforms_per_sample"], 1.0);
    expect_floors(row);
    EXPECT_EQ(row["samples_per_call"].get<double>(), row["samples_per_call_exact"].get<double>());
  }
  ASSERT_EQ(j["grid"].size(), 4u);
  const std::vector<std::pair<std::string, std::pair<int, int>>> points{{"two_queue", {50, 30}},
                                                                        {"two_queue", {200, 40}},
                                                                        {"lu_kumar", {20, 10}},
                                                                        {"lu_kumar", {20, 20}}};
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& row = j["grid"][i];
    EXPECT_EQ(row["model"], points[i].first);
    EXPECT_EQ(row["C"], points[i].second.first);
    EXPECT_EQ(row["H"], points[i].second.second);
    expect_floors(row);
    const auto& m = row["memory"];
    EXPECT_GT(m["stored_states"].get<double>(), 0);
    EXPECT_DOUBLE_EQ(m["stored_bytes"].get<double>(),
                     m["stored_states"].get<double>() * m["bytes_per_state"].get<double>());
    EXPECT_LE(m["stored_bytes"].get<double>(), m["memory_bound_bytes"].get<double>());
    EXPECT_GE(m["rss_peak_growth_kib"].get<double>(), 0);
  }
  // The same points with outcome counts, and the parallel oracles with their three timings.
  ASSERT_EQ(j["grid_counts"].size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& row = j["grid_counts"][i];
    EXPECT_EQ(row["counts"], true);
    EXPECT_EQ(row["model"], points[i].first);
    EXPECT_EQ(row["C"], points[i].second.first);
    expect_floors(row);
  }
  if (j.contains("parallel_skipped")) {  // one core (taskset): the table is left out
    EXPECT_FALSE(j.contains("parallel"));
    return;
  }
  ASSERT_EQ(j["parallel"].size(), 6u);
  EXPECT_EQ(j["parallel"][0]["oracle"], "vanilla");
  EXPECT_EQ(j["parallel"][1]["counts"], true);
  EXPECT_EQ(j["parallel"][2]["one_uniform"], true);
  for (const auto& row : j["parallel"]) {
    for (const char* k :
         {"sequential_ms_median", "parallel_1_thread_ms_median", "parallel_2_threads_ms_median"}) {
      EXPECT_GT(row[k].get<double>(), 0) << k;
    }
    for (const char* k :
         {"speedup_over_sequential", "scaling_1_to_2_threads", "cpu_time_ratio_2_to_1_threads"}) {
      EXPECT_EQ(row[k]["rounds"].size(), 3u) << k;
      EXPECT_LE(row[k]["min"].get<double>(), row[k]["median"].get<double>()) << k;
      EXPECT_LE(row[k]["median"].get<double>(), row[k]["max"].get<double>()) << k;
    }
  }
}

TEST(BenchCli, WritesJsonToAFileAndTheTableToStdout) {
  const auto file = std::filesystem::temp_directory_path() / "stablerl_bench_test_file.json";
  std::filesystem::remove(file);
  auto [status, out] =
      stdout_of({"bench", "--seconds", "0.01", "--rounds", "1", "--json", file.string()});
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("x pcg64"), std::string::npos) << out;
  EXPECT_NE(out.find("lu_kumar"), std::string::npos) << out;
  std::ifstream in(file);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["rounds"], 1);
}

TEST(BenchCli, RejectsZeroRounds) {
  auto [status, out] = stdout_of({"bench", "--seconds", "0.01", "--rounds", "0"});
  EXPECT_NE(status, 0);
}

}  // namespace
