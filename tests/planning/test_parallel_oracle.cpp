// The oracles' parallel option (both cores inside one decision): an estimate depends only on
// the caller's stream, never on how many threads ran its tasks, and its shape (samples and
// nodes) is the sequential walk's. That the values are right in distribution is tested
// against value iteration with the option on (test_oracle_vs_vi.cpp, test_grid_oracle.cpp).

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "stablerl/core/error.hpp"
#include "stablerl/models/registry.hpp"
#include "stablerl/planning/grid_oracle.hpp"
#include "stablerl/planning/leaf_value.hpp"
#include "stablerl/planning/policy_registry.hpp"
#include "stablerl/planning/sparse_sampling.hpp"

namespace stablerl {
namespace {

// Every estimate of `oracle` at the states, each on its own stream, run in an arena of
// `threads` threads.
std::vector<OracleEstimate> estimates(Oracle& oracle, int threads,
                                      const std::vector<std::vector<double>>& states) {
  std::vector<OracleEstimate> out;
  tbb::task_arena arena(threads);
  arena.execute([&] {
    for (std::size_t i = 0; i < states.size(); ++i) {
      Rng rng(11, i, 0, Task::kPlanning);
      out.push_back(oracle.estimate(states[i], rng));
    }
  });
  return out;
}

void expect_same(const std::vector<OracleEstimate>& a, const std::vector<OracleEstimate>& b,
                 const std::string& what) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].q, b[i].q) << what << " state " << i;
    EXPECT_EQ(a[i].samples, b[i].samples) << what << " state " << i;
    EXPECT_EQ(a[i].nodes, b[i].nodes) << what << " state " << i;
    EXPECT_EQ(a[i].distinct_states, b[i].distinct_states) << what << " state " << i;
  }
}

std::shared_ptr<const LeafValue> rollout_leaf(const Model& m, double gamma) {
  return std::make_shared<RolloutLeaf>(m, builtin_policies().create(m, "maxweight"), 20, 1, gamma);
}

TEST(ParallelOracle, VanillaIsIdenticalForAnyThreadCountAndHasTheSequentialShape) {
  for (const char* name : {"two_queue", "lu_kumar"}) {
    auto m = builtin_models().create(name);
    const std::vector<std::vector<double>> states = {m->initial_state(),
                                                     std::vector<double>(m->dim(), 3.0)};
    struct Case {
      std::int64_t c, h;
      bool crn, leaf, draw;
    };
    for (const Case& k : {Case{3, 4, false, false, false}, Case{3, 4, true, false, false},
                          Case{2, 3, true, true, false}, Case{4, 1, false, true, false},
                          Case{2, 3, false, false, true}}) {
      SparseSamplingConfig cfg{k.c, k.h, 0.9, k.draw};
      cfg.crn = k.crn;
      if (k.leaf) cfg.leaf = rollout_leaf(*m, 0.9);
      SparseSamplingOracle sequential(*m, cfg);
      cfg.parallel = true;
      SparseSamplingOracle parallel(*m, cfg);
      const std::string what = std::string(name) + " C=" + std::to_string(k.c) +
                               " H=" + std::to_string(k.h) + (k.crn ? " crn" : "") +
                               (k.leaf ? " leaf" : "") + (k.draw ? " draw_leaves" : "");
      const auto one = estimates(parallel, 1, states), two = estimates(parallel, 2, states);
      expect_same(one, two, what);
      // Four threads on two cores: more tasks in flight than the machine has.
      expect_same(one, estimates(parallel, 4, states), what + " (4 threads)");
      const auto seq = estimates(sequential, 2, states);
      for (std::size_t i = 0; i < seq.size(); ++i) {
        EXPECT_EQ(one[i].samples, seq[i].samples) << what;
        EXPECT_EQ(one[i].nodes, seq[i].nodes) << what;
        EXPECT_NE(one[i].q, seq[i].q) << what << ": the parallel walk uses its own streams";
      }
    }
  }
}

// A parallel grid oracle's case: the model, C, H, eps and options.
struct GridCase {
  const char* model;
  std::int64_t c, h;
  double eps;
  bool crn, counts, leaf, reuse;
};

const std::vector<GridCase>& grid_cases() {
  static const std::vector<GridCase> cases = {
      {"two_queue", 20, 12, 1.0, false, false, false, false},
      {"two_queue", 20, 12, 1.0, true, true, false, false},
      {"lu_kumar", 6, 6, 1.0, false, true, false, false},
      {"lu_kumar", 4, 4, 1.0, true, false, true, false},
      {"criss_cross_ih", 8, 5, 2.0, false, false, false, false},
      {"two_queue", 10, 8, 1.0, false, false, false, true}};
  return cases;
}

// Runs check(model, config, states, what) for the case: its parallel config, the model's
// initial state and two more, and a name for the messages.
template <class Check>
void with_grid_case(const GridCase& k, Check check) {
  auto m = builtin_models().create(k.model);
  GridOracleConfig cfg;
  cfg.width = k.c;
  cfg.depth = k.h;
  cfg.eps = k.eps;
  cfg.crn = k.crn;
  cfg.counts = k.counts;
  cfg.reuse_across_steps = k.reuse;
  cfg.parallel = true;
  if (k.leaf) cfg.leaf = rollout_leaf(*m, cfg.gamma);
  const std::string what = std::string(k.model) + " C=" + std::to_string(k.c) +
                           " H=" + std::to_string(k.h) + (k.crn ? " crn" : "") +
                           (k.counts ? " counts" : "") + (k.leaf ? " leaf" : "") +
                           (k.reuse ? " reuse" : "");
  std::vector<std::vector<double>> states = {m->initial_state()};
  for (double x : {2.0, 5.0}) states.emplace_back(m->dim(), x);
  check(*m, cfg, states, what);
}

TEST(ParallelOracle, GridIsIdenticalForAnyThreadCount) {
  std::vector<GridCase> cases = grid_cases();
  // Levels of thousands of nodes (past parallel_min_samples, below which a level runs on one
  // thread), so that threads steal and split the tasks differently on each run.
  cases.push_back({"lu_kumar", 20, 9, 1.0, false, true, false, false});
  cases.push_back({"lu_kumar", 20, 8, 1.0, true, false, false, false});
  for (const GridCase& k : cases) {
    with_grid_case(k, [](const Model& m, const GridOracleConfig& cfg,
                         const std::vector<std::vector<double>>& states, const std::string& what) {
      // Fresh oracles, so that reuse_across_steps sees the same sequence of calls.
      GridOracle a(m, cfg), b(m, cfg), c(m, cfg);
      const auto one = estimates(a, 1, states);
      expect_same(one, estimates(b, 2, states), what);
      expect_same(one, estimates(c, 4, states), what + " (4 threads)");
    });
  }
}

// A level run as one task (fewer draws than parallel_min_samples) links its children as it
// draws them; a split level's tasks draw into their threads' buffers and the calling thread
// numbers the new states after them. Both give the same ids, so the same estimate, on every
// kind of grid, on 2 and on 4 threads (where tasks more often run out of level order).
TEST(ParallelOracle, AGridLevelInOneTaskIsASplitLevel) {
  for (const GridCase& k : grid_cases()) {
    with_grid_case(k, [](const Model& m, GridOracleConfig cfg,
                         const std::vector<std::vector<double>>& states, const std::string& what) {
      cfg.parallel_min_samples = 0;
      cfg.parallel_min_pairs = 0;
      GridOracle split(m, cfg), split4(m, cfg);
      cfg.parallel_min_samples = std::numeric_limits<std::uint64_t>::max();
      GridOracle whole(m, cfg);
      const auto one = estimates(whole, 2, states);
      expect_same(estimates(split, 2, states), one, what);
      expect_same(estimates(split4, 4, states), one, what + " (4 threads)");
    });
  }
}

// One oracle across arenas of 1, then 4, then 2 threads (its per-thread scratch grows between
// calls) gives each call what a fresh oracle gives.
TEST(ParallelOracle, OneOracleAcrossArenasOfEverySize) {
  auto m = builtin_models().create("lu_kumar");
  const std::vector<std::vector<double>> states = {{2, 1, 3, 0}, {4, 4, 1, 2}};
  GridOracleConfig g;
  g.width = 6;
  g.depth = 6;
  g.counts = true;
  g.parallel = true;
  SparseSamplingConfig v{3, 4, 0.9, false};
  v.parallel = true;
  GridOracle grid(*m, g), grid_fresh(*m, g);
  SparseSamplingOracle vanilla(*m, v), vanilla_fresh(*m, v);
  const auto grid_ref = estimates(grid_fresh, 2, states);
  const auto vanilla_ref = estimates(vanilla_fresh, 2, states);
  for (int threads : {1, 4, 2}) {
    expect_same(estimates(grid, threads, states), grid_ref, "grid " + std::to_string(threads));
    expect_same(estimates(vanilla, threads, states), vanilla_ref,
                "vanilla " + std::to_string(threads));
  }
}

// A call that throws in the middle of a parallel level (here the memory guard, on a oracle
// that keeps its tables between calls) leaves nothing behind: the next call equals a fresh
// oracle's first.
TEST(ParallelOracle, AGridCallThatThrowsLeavesNoHalfExpandedLevel) {
  auto m = builtin_models().create("lu_kumar");
  GridOracleConfig g;
  g.width = 8;
  g.depth = 8;
  g.parallel = true;
  g.reuse_across_steps = true;
  GridOracle oracle(*m, g), fresh(*m, g);
  const std::vector<double> s{3, 2, 3, 1};
  oracle.set_memory_limit(2e6);
  tbb::task_arena arena(2);
  arena.execute([&] {
    Rng rng(5);
    EXPECT_THROW(oracle.estimate(s, rng), Error);
    oracle.set_memory_limit(INFINITY);
    Rng again(6), ref(6);
    const OracleEstimate a = oracle.estimate(s, again);
    const OracleEstimate& b = fresh.estimate(s, ref);
    EXPECT_EQ(a.q, b.q);
    EXPECT_EQ(a.samples, b.samples);
    EXPECT_EQ(a.distinct_states, b.distinct_states);
  });
}

// The sample budget on a parallel level is checked before its draws, and it refuses at the
// count where drawing one (x, a) after another would have: every draw takes C samples, so the
// first count past a limit L is (floor(L / C) + 1) C, on any thread count and sequentially.
TEST(ParallelOracle, AGridCallPastItsBudgetStopsAtTheFirstCountPastIt) {
  auto m = builtin_models().create("lu_kumar");
  GridOracleConfig g;
  g.width = 6;
  g.depth = 6;
  g.counts = true;
  const std::vector<double> s{3, 2, 3, 1};
  for (const bool parallel : {false, true}) {
    g.parallel = parallel;
    for (int threads : {1, 2}) {
      GridOracle oracle(*m, g);
      tbb::task_arena arena(threads);
      arena.execute([&] {
        Rng rng(5);
        const std::uint64_t total = oracle.estimate(s, rng).samples;
        ASSERT_GT(total, 600u);
        // Inside a level (past the root's 54 samples), and a limit that is not a multiple of C.
        for (const double limit : {total / 2 + 0.5, total - 7.0}) {
          oracle.set_sample_limit(limit);
          const std::uint64_t first = (static_cast<std::uint64_t>(limit) / 6 + 1) * 6;
          Rng again(5);
          try {
            oracle.estimate(s, again);
            ADD_FAILURE() << "no refusal at limit " << limit;
          } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("at least the " + std::to_string(first) + " "),
                      std::string::npos)
                << e.what() << " (parallel " << parallel << ", " << threads << " threads)";
          }
        }
        // At its own count the call goes through, and gives what it gave.
        oracle.set_sample_limit(static_cast<double>(total));
        Rng same(5);
        EXPECT_EQ(oracle.estimate(s, same).samples, total);
      });
    }
  }
}

}  // namespace
}  // namespace stablerl
