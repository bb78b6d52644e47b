#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "stablerl/eval/report.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace {

TEST(Report, AggregateIsMeanAndStandardErrorAcrossReplications) {
  SimulationResult res;
  res.dim = 2;
  res.wall_seconds = 2.0;
  for (double v : {1.0, 2.0, 6.0}) {
    ReplicationResult r;
    r.steps_done = 10;
    r.time_avg_l1 = v;
    r.max_l1 = 3 * v;
    r.frac_above = {v / 10};
    r.total_samples = 100 * v;
    res.reps.push_back(r);
  }
  Aggregate agg = aggregate(res);
  EXPECT_DOUBLE_EQ(agg.time_avg_l1.mean, 3.0);
  // Sample variance ((4 + 1 + 9) / 2 = 7) over n = 3.
  EXPECT_DOUBLE_EQ(agg.time_avg_l1.se, std::sqrt(7.0 / 3.0));
  EXPECT_DOUBLE_EQ(agg.max_l1, 18.0);
  EXPECT_DOUBLE_EQ(agg.frac_above[0].mean, 0.3);
  EXPECT_EQ(agg.decisions, 30u);
  EXPECT_DOUBLE_EQ(agg.samples_per_decision, 900.0 / 30.0);
  EXPECT_DOUBLE_EQ(agg.decisions_per_second, 15.0);
}

TEST(Report, SummaryRecordsCommandParametersTheoryAndResults) {
  RunSpec spec;
  spec.model = "two_queue";
  spec.policy = "sparse-sampling(C=2,H=3)";
  spec.simulation.steps = 20;
  spec.simulation.reps = 2;
  spec.simulation.threads = 1;
  spec.delta = 0.1;
  spec.command = "stablerl run --C 2 --H 3";
  RunResult r = run(spec);
  nlohmann::json j = summary_json(r);
  EXPECT_EQ(j["command"], "stablerl run --C 2 --H 3");
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["model"]["params"]["lambda"], "0.3,0.3");
  EXPECT_EQ(j["policy"]["params"]["C"], "2");
  EXPECT_EQ(j["theory"]["lemma1"]["H"], 22);
  EXPECT_NEAR(j["theory"]["lemma1"]["C"].get<double>(), 9654906, 0.5);
  EXPECT_EQ(j["theory"]["practical"]["samples_per_decision"], 4 + 16);
  EXPECT_EQ(j["results"]["samples_per_decision"], 20);
  EXPECT_EQ(j["replications"].size(), 2u);
  // A model whose reward is unbounded has no V_max.
  spec.model = "two_queue(reward=linear)";
  spec.delta.reset();
  EXPECT_TRUE(theory_json(prepare_run(spec).theory)["v_max"].is_null());
}

TEST(Report, TrajectoryCsvHasAHeaderAndOneRowPerKeptStep) {
  auto m = builtin_models().create("two_queue");
  auto p = builtin_policies().create(*m, "longest-queue");
  SimulationConfig c;
  c.steps = 10;
  c.reps = 3;
  c.every = 2;
  SimulationResult res = simulate(*m, *p, c);
  auto path = std::filesystem::temp_directory_path() / "stablerl_traj_test.csv";
  write_trajectory_csv(path, *m, res);
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "rep,t,q1,q2,action,reward,samples");
  int rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, 15);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace stablerl
