// `stablerl bench`: model and oracle throughput, each next to its floors timed in the same
// interleaved rounds, on the thread's CPU clock; --json writes every figure.

#include <fmt/format.h>
#include <tbb/info.h>

#include <iostream>
#include <sstream>
#include <tuple>

#include "bench_kernels.hpp"
#include "cli_common.hpp"
#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl::cli {
namespace {

struct BenchArgs {
  std::string seconds = "1";
  std::string rounds = "5";
  std::string out;
  std::string json;
  CLI::Option* json_option = nullptr;
};

std::string format_root(const nlohmann::json& root) {
  std::string s;
  for (const auto& x : root) s += (s.empty() ? "" : ", ") + fmt::format("{:g}", x.get<double>());
  return "(" + s + ")";
}

// One oracle row: ms/call, samples/call and the median ratio to each floor.
std::string oracle_line(const nlohmann::json& row) {
  return fmt::format("{:>4} {:>3} {:>10.4g} {:>13.0f} {:>9.2f} {:>9.2f} {:>9.2f}",
                     row["C"].get<int>(), row["H"].get<int>(), row["ms_per_call"].get<double>(),
                     row["samples_per_call"].get<double>(), row["ratio_to_rng_floor"].get<double>(),
                     row["ratio_to_one_uniform_floor"].get<double>(),
                     row["ratio_to_model_floor"].get<double>());
}

// The careful kernel's line under a reference row: its time and stablerl's over it.
std::string careful_line(const nlohmann::json& careful) {
  return fmt::format(
      "  careful hand-written kernel (the model's own draws, 3 outputs per sample, two_queue "
      "only): {:.4g} ms/call; stablerl / careful {:.2f} (rounds: {:.2f} to {:.2f})\n",
      careful["ms_per_call"].get<double>(), careful["oracle_over_careful_median"].get<double>(),
      careful["oracle_over_careful_min"].get<double>(),
      careful["oracle_over_careful_max"].get<double>());
}

std::string oracle_header() {
  return fmt::format("{:>4} {:>3} {:>10} {:>13} {:>9} {:>9} {:>9}", "C", "H", "ms/call",
                     "samples/call", "x pcg64", "x 1u/smp", "x model");
}

int execute(const BenchArgs& a) {
  const double seconds = parse_double("--seconds", a.seconds);
  require_in("--seconds", seconds, 0.0, 600.0, true, false);
  const std::int64_t rounds = parse_int("--rounds", a.rounds);
  require_in("--rounds", static_cast<double>(rounds), 1, 101, false, false);
  const bench::RoundPlan plan{seconds, static_cast<int>(rounds)};
  const bool json_to_stdout =
      a.json_option && a.json_option->count() > 0 && (a.json.empty() || a.json == "-");
  // With the JSON on stdout the table goes to stderr, so that stdout parses.
  std::ostringstream text;

  auto model = builtin_models().create("two_queue");
  const std::vector<double> root{5, 3};
  const double gamma = 0.9;
  nlohmann::json j;
  j["clock"] = "CLOCK_THREAD_CPUTIME_ID (the calling thread's CPU time)";
  j["seconds"] = seconds;
  j["rounds"] = rounds;
  j["model"] = model->name();
  j["root"] = root;
  j["gamma"] = gamma;
  j["model_samples"] = bench::model_samples_report(*model, root, plan);
  j["oracle"] = bench::oracle_report(*model, root, {{4, 6}, {8, 5}}, gamma, plan);
  j["reference"] = bench::reference_report(*model, root, 8, 6, gamma, plan);
  j["oracle"].push_back(j["reference"]);

  const auto& ms = j["model_samples"];
  text << fmt::format(
      "stablerl bench: thread CPU time; every point runs {} interleaved rounds of the kernel and "
      "its floors,\nratios are medians over rounds of the per-round ratios (minima in the "
      "JSON).\n\n",
      rounds);
  text << fmt::format(
      "two_queue model samples from (5, 3): {:.3g}/s; x pcg64 ({:g} uniforms/sample) {:.2f}, "
      "x 1u/smp {:.2f}\n\n",
      ms["samples_per_second"].get<double>(), ms["uniforms_per_sample"].get<double>(),
      ms["ratio_to_rng_floor"].get<double>(), ms["ratio_to_one_uniform_floor"].get<double>());
  text << "vanilla oracle, two_queue, root (5, 3), gamma 0.9:\n" << oracle_header() << "\n";
  for (const auto& row : j["oracle"]) text << oracle_line(row) << "\n";
  const auto& ref = j["reference"]["reference"];
  text << fmt::format(
      "peer-style reference (std::mt19937, std::bernoulli_distribution, vector copies) at "
      "C = 8, H = 6:\n  {:.4g} ms/call ({:.0f} samples/call); stablerl is {:.1f}x faster "
      "(rounds: {:.1f} to {:.1f})\n",
      ref["ms_per_call"].get<double>(), ref["samples_per_call"].get<double>(),
      ref["speedup_median"].get<double>(), ref["speedup_min"].get<double>(),
      ref["speedup_max"].get<double>());
  text << careful_line(j["reference"]["careful"]);

  // The vanilla oracle with outcome counts: at C = 8 two_queue's 8 outcomes per (state,
  // action) leave nothing to save, at C = 50 the counts draw 7 binomials (a tree over 8 outcomes)
  // instead of 150 Bernoulli uniforms (the sample path at C = 50 timed beside it).
  j["oracle_counts"] = bench::oracle_report(*model, root, {{50, 4}}, gamma, plan);
  for (auto& row : bench::oracle_report(*model, root, {{8, 6}, {50, 4}}, gamma, plan,
                                        bench::VanillaDraw::kCounts)) {
    j["oracle_counts"].push_back(row);
  }
  text << "\nwith outcome counts (option counts: C draws over the explicit transitions), after "
          "the sample path at C = 50:\n"
       << oracle_header() << "  counts\n";
  for (const auto& row : j["oracle_counts"]) {
    text << oracle_line(row) << (row["counts"].get<bool>() ? "  yes" : "  no") << "\n";
  }

  // One uniform per sample (option one_uniform): the peer-style reference again at (8, 6), in
  // the same rounds as this oracle, and C = 50.
  j["reference_one_uniform"] =
      bench::reference_report(*model, root, 8, 6, gamma, plan, bench::VanillaDraw::kOneUniform);
  j["oracle_one_uniform"] = nlohmann::json::array({j["reference_one_uniform"]});
  for (auto& row : bench::oracle_report(*model, root, {{50, 4}}, gamma, plan,
                                        bench::VanillaDraw::kOneUniform)) {
    j["oracle_one_uniform"].push_back(row);
  }
  text << "\nwith one uniform per sample (option one_uniform: the inverse CDF of the explicit "
          "transitions):\n"
       << oracle_header() << "\n";
  for (const auto& row : j["oracle_one_uniform"]) text << oracle_line(row) << "\n";
  const auto& ref1 = j["reference_one_uniform"]["reference"];
  text << fmt::format(
      "  against the peer-style reference in the same rounds at C = 8, H = 6: {:.4g} ms/call, "
      "{:.1f}x faster (rounds: {:.1f} to {:.1f})\n",
      ref1["ms_per_call"].get<double>(), ref1["speedup_median"].get<double>(),
      ref1["speedup_min"].get<double>(), ref1["speedup_max"].get<double>());
  text << careful_line(j["reference_one_uniform"]["careful"]);

  j["grid"] = bench::grid_report(*model, root, {{50, 30}, {200, 40}}, gamma, 1.0, plan);
  auto lu_kumar = builtin_models().create("lu_kumar");
  const std::vector<double> lk_root{5, 3, 5, 3};
  for (auto& row : bench::grid_report(*lu_kumar, lk_root, {{20, 10}, {20, 20}}, gamma, 1.0, plan)) {
    j["grid"].push_back(row);
  }
  text << "\ngrid oracle (eps = 1), fresh tables every call; memory per decision: stored grid "
          "states,\nthose x grid_state_bytes, and the growth of the process's peak RSS:\n";
  text << fmt::format("{:<10} {:<13} ", "model", "root") << oracle_header()
       << fmt::format(" {:>8} {:>9} {:>8}\n", "states", "MiB est", "RSS+MiB");
  for (const auto& row : j["grid"]) {
    const auto& m = row["memory"];
    text << fmt::format("{:<10} {:<13} ", row["model"].get<std::string>(), format_root(row["root"]))
         << oracle_line(row)
         << fmt::format(" {:>8} {:>9.2f} {:>8.1f}\n", m["stored_states"].get<std::uint64_t>(),
                        m["stored_bytes"].get<double>() / (1 << 20),
                        static_cast<double>(m["rss_peak_growth_kib"].get<std::int64_t>()) / 1024);
  }

  // Grid rows with outcome counts (same sizes), and both cores inside one decision.
  for (const auto& [m, r, sizes] :
       std::vector<std::tuple<const Model*, std::vector<double>,
                              std::vector<std::pair<std::int64_t, std::int64_t>>>>{
           {model.get(), root, {{50, 30}, {200, 40}}}, {lu_kumar.get(), lk_root, {{20, 10}}}}) {
    for (auto& row : bench::grid_report(*m, r, sizes, gamma, 1.0, plan, true)) {
      j["grid_counts"].push_back(row);
    }
  }
  text
      << "\nthe same with outcome counts (option counts: C draws over the explicit transitions):\n";
  text << fmt::format("{:<10} {:<13} ", "model", "root") << oracle_header() << "\n";
  for (const auto& row : j["grid_counts"]) {
    text << fmt::format("{:<10} {:<13} ", row["model"].get<std::string>(), format_root(row["root"]))
         << oracle_line(row) << "\n";
  }
  const std::vector<std::tuple<const Model*, std::vector<double>, bench::ParallelPoint>> points = {
      {model.get(), root, {"vanilla", 8, 6, gamma, false}},
      {model.get(), root, {"vanilla", 8, 6, gamma, true}},
      {model.get(), root, {"vanilla", 8, 6, gamma, false, true}},
      {model.get(), root, {"grid", 50, 30, gamma, true}},
      {model.get(), root, {"grid", 200, 40, gamma, true}},
      {lu_kumar.get(), lk_root, {"grid", 20, 10, gamma, true}}};
  // Pinned to one core (taskset) a two-thread arena has nothing to run on: say so, time none.
  const int cores = tbb::info::default_concurrency();
  if (cores < 2) {
    j["parallel_skipped"] = fmt::format("{} core available; the parallel table needs 2", cores);
    text << "\nboth cores inside one decision: skipped, "
         << j["parallel_skipped"].get<std::string>() << " (run without taskset)\n";
  } else {
    for (const auto& [m, r, p] : points) {
      j["parallel"].push_back(bench::parallel_report(*m, r, p, plan));
    }
    text << "\nboth cores inside one decision (option parallel; wall clock, medians over rounds "
            "of per-round ratios):\n"
         << fmt::format("{:<10} {:<13} {:<11} {:>4} {:>3} {:>9} {:>9} {:>9} {:>8} {:>8} {:>7}\n",
                        "model", "root", "oracle", "C", "H", "seq ms", "1thr ms", "2thr ms",
                        "x seq", "x 1thr", "cpu x");
    for (const auto& row : j["parallel"]) {
      text << fmt::format(
          "{:<10} {:<13} {:<11} {:>4} {:>3} {:>9.4g} {:>9.4g} {:>9.4g} {:>8.2f} {:>8.2f} "
          "{:>7.2f}\n",
          row["model"].get<std::string>(), format_root(row["root"]),
          row["oracle"].get<std::string>() + (row["counts"].get<bool>() ? "+cnt" : "") +
              (row["one_uniform"].get<bool>() ? "+1u" : ""),
          row["C"].get<int>(), row["H"].get<int>(), row["sequential_ms_median"].get<double>(),
          row["parallel_1_thread_ms_median"].get<double>(),
          row["parallel_2_threads_ms_median"].get<double>(),
          row["speedup_over_sequential"]["median"].get<double>(),
          row["scaling_1_to_2_threads"]["median"].get<double>(),
          row["cpu_time_ratio_2_to_1_threads"]["median"].get<double>());
    }
  }

  j["vanilla_within_one_second"] = bench::vanilla_largest_within(*model, root, 50, gamma, 1.0);
  j["sample_counts"] = bench::oracle_sample_counts(*model, root, 50, {4, 6, 8}, gamma, 1.0);
  const auto& v = j["vanilla_within_one_second"];
  if (!v.is_null()) {
    text << fmt::format(
        "\nvanilla oracle at C = 50 within 1 s (CPU) per call: H = {} ({:.0f} samples, {:.3g} s "
        "per call)\n",
        v["H"].get<int>(), v["samples_per_call"].get<double>(),
        v["seconds_per_call"].get<double>());
  }
  text << "samples per decision at equal (C, H):\n";
  for (const auto& row : j["sample_counts"]) {
    text << fmt::format(
        "  C = {}, H = {}: vanilla {:.4g}, grid {} ({} distinct states)\n", row["C"].get<int>(),
        row["H"].get<int>(), row["vanilla_samples"].get<double>(),
        row["grid_samples"].get<std::uint64_t>(), row["grid_distinct_states"].get<std::uint64_t>());
  }
  text << "x pcg64: oracle time / time to draw the pcg64 uniforms its samples consume (four at a "
          "time);\n"
          "x 1u/smp: oracle time / time to draw one uniform per sample;\n"
          "x model: oracle time / time to draw the same model samples alone (batches of C).\n";

  (json_to_stdout ? std::cerr : std::cout) << text.str();
  const std::string dump = j.dump(2) + "\n";
  if (!a.out.empty()) write_file_atomic(a.out, dump);
  if (json_to_stdout) {
    std::cout << dump;
  } else if (!a.json.empty()) {
    write_file_atomic(a.json, dump);
  }
  return 0;
}

}  // namespace

Runner add_bench_command(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand("bench", "throughput of the model and the oracle");
  cmd->add_option("--seconds", args->seconds,
                  "CPU seconds of the measured kernel per point, over all rounds")
      ->capture_default_str();
  cmd->add_option("--rounds", args->rounds,
                  "interleaved rounds per point (kernel, then each floor, back to back)")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "also write the figures as JSON to this file");
  args->json_option =
      cmd->add_option("--json", args->json,
                      "write the figures as JSON to this file (no file or -: to stdout, and the "
                      "table to stderr)")
          ->expected(0, 1);
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
