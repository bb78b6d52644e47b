// `stablerl bench`: model and oracle throughput, each next to its floor from the same run.

#include <fmt/format.h>

#include <iostream>

#include "bench_kernels.hpp"
#include "cli_common.hpp"
#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl::cli {
namespace {

struct BenchArgs {
  std::string seconds = "1";
  std::string out;
};

int execute(const BenchArgs& a) {
  double seconds = parse_double("--seconds", a.seconds);
  require_in("--seconds", seconds, 0.0, 600.0, true, false);
  auto model = builtin_models().create("two_queue");
  const std::vector<double> root{5, 3};
  const double uniforms_per_sample = static_cast<double>(model->dim() + 1);

  // Model samples alone, sized to take about `seconds`.
  std::uint64_t n = 1 << 20;
  bench::Timing ms = bench::model_samples(*model, root, n, 4);
  while (ms.seconds < seconds * 0.5) {
    n *= 2;
    ms = bench::model_samples(*model, root, n, 4);
  }
  ms = bench::fastest_of_three([&] { return bench::model_samples(*model, root, n, 4); });
  bench::Timing floor = bench::fastest_of_three([&] {
    return bench::rng_uniforms(
        static_cast<std::uint64_t>(static_cast<double>(ms.samples) * uniforms_per_sample));
  });
  nlohmann::json j;
  j["model"] = model->name();
  j["model_samples"] = {{"samples", ms.samples},
                        {"samples_per_second", ms.per_second()},
                        {"seconds", ms.seconds},
                        {"floor_rng_seconds", floor.seconds},
                        {"ratio_to_rng_floor", ms.seconds / floor.seconds}};
  j["oracle"] =
      bench::oracle_report(*model, root, {{4, 6}, {8, 5}}, 0.9, uniforms_per_sample, seconds);

  std::cout << fmt::format(
      "two_queue model samples: {:.3g}/s ({:.2f}x the time of its {} "
      "uniforms alone)\n",
      ms.per_second(), ms.seconds / floor.seconds, uniforms_per_sample);
  std::cout << fmt::format("{:>3} {:>3} {:>12} {:>12} {:>14} {:>12} {:>12}\n", "C", "H",
                           "samples/call", "calls/s", "samples/s", "x model", "x uniforms");
  for (const auto& row : j["oracle"]) {
    std::cout << fmt::format(
        "{:>3} {:>3} {:>12.0f} {:>12.4g} {:>14.4g} {:>12.2f} {:>12.2f}\n", row["C"].get<int>(),
        row["H"].get<int>(), row["samples_per_call"].get<double>(),
        1.0 / row["seconds_per_call"].get<double>(), row["oracle_samples_per_second"].get<double>(),
        row["ratio_to_model_floor"].get<double>(), row["ratio_to_rng_floor"].get<double>());
  }
  j["grid"] = bench::grid_report(*model, root, {{50, 30}, {200, 40}}, 0.9, 1.0, uniforms_per_sample,
                                 seconds);
  j["vanilla_within_one_second"] = bench::vanilla_largest_within(*model, root, 50, 0.9, 1.0);
  j["sample_counts"] = bench::oracle_sample_counts(*model, root, 50, {4, 6, 8}, 0.9, 1.0);
  std::cout << "\ngrid oracle (eps = 1), fresh tables every call:\n";
  std::cout << fmt::format("{:>3} {:>3} {:>12} {:>12} {:>14} {:>12} {:>12}\n", "C", "H",
                           "samples/call", "calls/s", "samples/s", "x model", "x uniforms");
  for (const auto& row : j["grid"]) {
    std::cout << fmt::format(
        "{:>3} {:>3} {:>12.0f} {:>12.4g} {:>14.4g} {:>12.2f} {:>12.2f}\n", row["C"].get<int>(),
        row["H"].get<int>(), row["samples_per_call"].get<double>(),
        row["decisions_per_second"].get<double>(), row["samples_per_second"].get<double>(),
        row["ratio_to_model_floor"].get<double>(), row["ratio_to_rng_floor"].get<double>());
  }
  const auto& v = j["vanilla_within_one_second"];
  if (!v.is_null()) {
    std::cout << fmt::format(
        "vanilla oracle at C = 50 within 1 s per call: H = {} ({:.0f} "
        "samples, {:.3g} s per call)\n",
        v["H"].get<int>(), v["samples_per_call"].get<double>(),
        v["seconds_per_call"].get<double>());
  }
  std::cout << "samples per decision at equal (C, H):\n";
  for (const auto& row : j["sample_counts"]) {
    std::cout << fmt::format(
        "  C = {}, H = {}: vanilla {:.4g}, grid {} ({} distinct states)\n", row["C"].get<int>(),
        row["H"].get<int>(), row["vanilla_samples"].get<double>(),
        row["grid_samples"].get<std::uint64_t>(), row["grid_distinct_states"].get<std::uint64_t>());
  }
  std::cout << "x model: oracle time / time to draw the same model samples alone;\n"
               "x uniforms: oracle time / time to draw the same uniforms alone.\n";
  if (!a.out.empty()) write_file_atomic(a.out, j.dump(2) + "\n");
  return 0;
}

}  // namespace

Runner add_bench_command(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand("bench", "throughput of the model and the oracle");
  cmd->add_option("--seconds", args->seconds, "minimum time per measurement")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "also write the figures as JSON to this file");
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
