// Google Benchmark: model sampling, the vanilla oracle, the peer-style reference
// (bench_kernels.hpp PeerSparseSampling), the grid oracle, and their floor (the uniforms alone).
// Items per second are generative-model samples (or uniforms, for the floor). Google
// Benchmark's "CPU" column is the benchmark thread's CPU time; `stablerl bench` interleaves the
// floors with each kernel and reports per-round ratios.

#include <benchmark/benchmark.h>

#include <pthread.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include <tbb/task_arena.h>

#include "bench_kernels.hpp"
#include "careful_kernel.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace {

using namespace stablerl;

void BM_Uniforms(benchmark::State& state) {
  Rng rng(1);
  double acc = 0;
  for (auto _ : state) acc += rng.uniform();
  benchmark::DoNotOptimize(acc);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Uniforms);

// The same uniforms four at a time (RngBlock<4>): independent multiplies instead of a chain.
void BM_UniformsInBlocks(benchmark::State& state) {
  Rng rng(1);
  RngBlock<4> block(rng);
  double acc = 0;
  for (auto _ : state) {
    for (std::uint64_t bits : block.next()) acc += static_cast<double>(bits >> 11) * 0x1.0p-53;
  }
  benchmark::DoNotOptimize(acc);
  state.SetItemsProcessed(4 * state.iterations());
}
BENCHMARK(BM_UniformsInBlocks);

void BM_TwoQueueSamples(benchmark::State& state) {
  auto model = builtin_models().create("two_queue");
  const std::size_t batch = static_cast<std::size_t>(state.range(0));
  std::vector<double> s{5, 3}, next(batch * 2), rewards(batch);
  Rng rng(1);
  for (auto _ : state) {
    model->sample(s, 0, batch, rng, next, rewards);
    benchmark::DoNotOptimize(next.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(batch));
}
BENCHMARK(BM_TwoQueueSamples)->Arg(4)->Arg(8)->Arg(64);

// The same samples with one uniform each (Model::sample_one_uniform).
void BM_TwoQueueOneUniform(benchmark::State& state) {
  auto model = builtin_models().create("two_queue");
  const std::size_t batch = static_cast<std::size_t>(state.range(0));
  std::vector<double> s{5, 3}, next(batch * 2), rewards(batch);
  Transitions scratch;
  Rng rng(1);
  for (auto _ : state) {
    model->sample_one_uniform(s, 0, batch, rng, next, rewards, scratch);
    benchmark::DoNotOptimize(next.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(batch));
}
BENCHMARK(BM_TwoQueueOneUniform)->Arg(8)->Arg(64);

// A network's samples from a state with every class at 3 (5, 3, 5, 3 on lu_kumar), cycling
// over its actions: lu_kumar slotted, dg_reentrant_6 uniformized.
void network_samples(benchmark::State& state, const char* name) {
  auto model = builtin_models().create(name);
  const std::size_t batch = static_cast<std::size_t>(state.range(0)), d = model->dim();
  std::vector<double> s(d, 3.0), next(batch * d), rewards(batch);
  if (d == 4) s = {5, 3, 5, 3};
  Rng rng(1);
  std::size_t a = 0;
  for (auto _ : state) {
    model->sample(s, a, batch, rng, next, rewards);
    a = (a + 1) % model->num_actions();
    benchmark::DoNotOptimize(next.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(batch));
}
void BM_LuKumarSamples(benchmark::State& state) {
  network_samples(state, "lu_kumar");
}
BENCHMARK(BM_LuKumarSamples)->Arg(20);
void BM_DgReentrantSamples(benchmark::State& state) {
  network_samples(state, "dg_reentrant_6");
}
BENCHMARK(BM_DgReentrantSamples)->Arg(20);

// Calls the oracle from s once per iteration, a fresh planning stream each call.
void run_oracle(benchmark::State& state, Oracle& oracle, std::vector<double> s = {5, 3}) {
  std::uint64_t samples = 0, call = 0;
  for (auto _ : state) {
    Rng rng(1, 0, call++, Task::kPlanning);
    samples += oracle.estimate(s, rng).samples;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(samples));
  state.counters["samples_per_call"] = static_cast<double>(samples) / static_cast<double>(call);
}

// The vanilla oracle on two_queue by the model's own draws, outcome counts (counts = true) or
// one uniform per sample (one_uniform = true). Counts: no gain at C = 8, where two_queue's 8
// outcomes per slot are as many as the draws; at C = 50 7 binomials (a tree over 8 outcomes)
// replace 150 Bernoulli uniforms. One uniform: one output per sample where two_queue's own draws
// take three.
void vanilla_drawing(benchmark::State& state, bool counts, bool one_uniform) {
  auto model = builtin_models().create("two_queue");
  SparseSamplingConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.gamma = 0.9;
  cfg.counts = counts;
  cfg.one_uniform = one_uniform;
  SparseSamplingOracle oracle(*model, cfg);
  run_oracle(state, oracle);
}
void BM_VanillaOracle(benchmark::State& state) {
  vanilla_drawing(state, false, false);
}
BENCHMARK(BM_VanillaOracle)
    ->Args({4, 6})
    ->Args({8, 5})
    ->Args({8, 6})
    ->Args({50, 4})
    ->Unit(benchmark::kMillisecond);

void BM_VanillaOracleCounts(benchmark::State& state) {
  vanilla_drawing(state, true, false);
}
BENCHMARK(BM_VanillaOracleCounts)->Args({8, 6})->Args({50, 4})->Unit(benchmark::kMillisecond);
void BM_VanillaOracleOneUniform(benchmark::State& state) {
  vanilla_drawing(state, false, true);
}
BENCHMARK(BM_VanillaOracleOneUniform)->Args({8, 6})->Args({50, 4})->Unit(benchmark::kMillisecond);

// The vanilla oracle on a uniformized network from every class at 3, the model's own draws (one
// event per sample; the level above the leaves reads each event into its next state's value).
void vanilla_network(benchmark::State& state, const char* name) {
  auto model = builtin_models().create(name);
  SparseSamplingConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.gamma = 0.9;
  SparseSamplingOracle oracle(*model, cfg);
  run_oracle(state, oracle, std::vector<double>(model->dim(), 3.0));
}
void BM_VanillaOracleCrissCross(benchmark::State& state) {
  vanilla_network(state, "criss_cross_bh");
}
BENCHMARK(BM_VanillaOracleCrissCross)->Args({8, 4})->Unit(benchmark::kMillisecond);
void BM_VanillaOracleDgReentrant(benchmark::State& state) {
  vanilla_network(state, "dg_reentrant_6");
}
BENCHMARK(BM_VanillaOracleDgReentrant)->Args({4, 3})->Unit(benchmark::kMillisecond);

// The parallel root at (C, H) on two_queue in an arena of range(2) threads; wall time (the
// process's CPU time is the sum over threads, which Google Benchmark does not measure here).
void BM_VanillaOracleParallel(benchmark::State& state) {
  auto model = builtin_models().create("two_queue");
  SparseSamplingConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.parallel = true;
  SparseSamplingOracle oracle(*model, cfg);
  tbb::task_arena arena(static_cast<int>(state.range(2)));
  arena.execute([&] { run_oracle(state, oracle); });
}
BENCHMARK(BM_VanillaOracleParallel)
    ->Args({8, 6, 1})
    ->Args({8, 6, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The same tree written peer style (std::mt19937, std::bernoulli_distribution, vector copies).
void BM_PeerReference(benchmark::State& state) {
  bench::PeerSparseSampling peer(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)),
                                 0.9, 1);
  const std::vector<double> s{5, 3};
  std::uint64_t call = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(peer.q(s));
    ++call;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(peer.samples()));
  state.counters["samples_per_call"] =
      static_cast<double>(peer.samples()) / static_cast<double>(call);
}
BENCHMARK(BM_PeerReference)->Args({8, 6})->Unit(benchmark::kMillisecond);

// The careful hand-written kernel (careful_kernel.hpp): stablerl's draws and sums for two_queue
// alone, the same Q values bit for bit.
void BM_CarefulKernel(benchmark::State& state) {
  bench::CarefulSparseSampling careful(static_cast<int>(state.range(0)),
                                       static_cast<int>(state.range(1)), 0.9);
  std::uint64_t call = 0;
  for (auto _ : state) {
    Rng rng(1, 0, call++, Task::kPlanning);
    benchmark::DoNotOptimize(careful.q({5, 3}, rng));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(careful.samples()));
}
BENCHMARK(BM_CarefulKernel)->Args({8, 6})->Unit(benchmark::kMillisecond);

void BM_GridOracle(benchmark::State& state) {
  auto model = builtin_models().create("two_queue");
  GridOracleConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.counts = state.range(2) != 0;
  GridOracle oracle(*model, cfg);
  run_oracle(state, oracle);
}
// Third argument: outcome counts (1) or model samples (0).
BENCHMARK(BM_GridOracle)
    ->Args({50, 30, 0})
    ->Args({50, 30, 1})
    ->Args({200, 40, 0})
    ->Args({200, 40, 1})
    ->Unit(benchmark::kMillisecond);

// Fourth argument: the root, 1 for (5, 3, 5, 3) (the `stablerl bench` point), 0 for the empty
// network (the first measurement).
void BM_GridOracleLuKumar(benchmark::State& state) {
  auto model = builtin_models().create("lu_kumar");
  GridOracleConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.counts = state.range(2) != 0;
  GridOracle oracle(*model, cfg);
  run_oracle(state, oracle,
             state.range(3) ? std::vector<double>{5, 3, 5, 3} : std::vector<double>{0, 0, 0, 0});
}
BENCHMARK(BM_GridOracleLuKumar)
    ->Args({20, 10, 0, 1})
    ->Args({20, 10, 1, 1})
    ->Args({20, 20, 0, 1})
    ->Args({20, 20, 1, 1})
    ->Args({20, 10, 0, 0})
    ->Args({20, 10, 1, 0})
    ->Args({20, 20, 0, 0})
    ->Args({20, 20, 1, 0})
    ->Unit(benchmark::kMillisecond);

// The parallel grid oracle (outcome counts) at (C, H) in an arena of range(2) threads, on
// two_queue from (5, 3) (range(3) = 0) or lu_kumar from (5, 3, 5, 3) (1) or empty (2); wall
// time.
void BM_GridOracleParallel(benchmark::State& state) {
  const bool lu_kumar = state.range(3) != 0;
  auto model = builtin_models().create(lu_kumar ? "lu_kumar" : "two_queue");
  GridOracleConfig cfg;
  cfg.width = state.range(0);
  cfg.depth = state.range(1);
  cfg.counts = true;
  cfg.parallel = true;
  GridOracle oracle(*model, cfg);
  tbb::task_arena arena(static_cast<int>(state.range(2)));
  const std::vector<double> root = !lu_kumar             ? std::vector<double>{5, 3}
                                   : state.range(3) == 1 ? std::vector<double>{5, 3, 5, 3}
                                                         : std::vector<double>{0, 0, 0, 0};
  arena.execute([&] { run_oracle(state, oracle, root); });
}
BENCHMARK(BM_GridOracleParallel)
    ->Args({50, 30, 1, 0})
    ->Args({50, 30, 2, 0})
    ->Args({200, 40, 1, 0})
    ->Args({200, 40, 2, 0})
    ->Args({20, 10, 1, 1})
    ->Args({20, 10, 2, 1})
    ->Args({20, 20, 1, 2})
    ->Args({20, 20, 2, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The floor of the parallel oracles' sharing: one cache line passed back and forth between a
// thread on CPU 0 and one on CPU 1 (an item is a round trip, two transfers). A parallel grid
// level pays about one transfer for each line one thread wrote and the other then reads; on
// this machine a round trip took 82 to 133 ns at some minutes and 302 to 406 at others of one
// session (the hypervisor moves the two CPUs; README).
void pin_to_cpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  (void)pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

void BM_LineBetweenCores(benchmark::State& state) {
  cpu_set_t saved;
  if (pthread_getaffinity_np(pthread_self(), sizeof saved, &saved) != 0 || !CPU_ISSET(0, &saved) ||
      !CPU_ISSET(1, &saved)) {
    state.SkipWithError("needs CPUs 0 and 1 (run without taskset)");
    return;
  }
  pin_to_cpu(0);
  struct alignas(64) Line {
    std::atomic<std::uint64_t> value{0};
  } line;
  std::atomic<bool> done{false};
  // The partner answers every odd value with the next even one.
  std::thread partner([&] {
    pin_to_cpu(1);
    for (;;) {
      std::uint64_t v;
      while (((v = line.value.load(std::memory_order_acquire)) & 1) == 0) {
        if (done.load(std::memory_order_relaxed)) return;
      }
      line.value.store(v + 1, std::memory_order_release);
    }
  });
  std::uint64_t v = 0;
  for (auto _ : state) {
    line.value.store(++v, std::memory_order_release);
    while (line.value.load(std::memory_order_acquire) != v + 1) {
    }
    ++v;
  }
  done.store(true, std::memory_order_relaxed);
  partner.join();
  (void)pthread_setaffinity_np(pthread_self(), sizeof saved, &saved);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_LineBetweenCores)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
