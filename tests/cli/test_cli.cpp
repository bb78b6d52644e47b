// The stablerl command as a user meets it: exit status, messages and files.

#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "cli_harness.hpp"

namespace {

using namespace stablerl::testing;

// A policy trained before the run says what its search found, and its trained coefficients,
// given back to `quadratic`, run the same policy: the same trajectory and averages.
TEST(Cli, PlannerReportsItsSearchAndItsCoefficientsReproduceIt) {
  auto dir = fresh_dir("stablerl_cli_planner");
  const std::string common =
      "run --model n_model_harrison --reward linear --steps 300 --reps 2 --every 1 --out ";
  Outcome o = run(
      common + (dir / "a").string() +
      " --policy planner(rounds=3,population=6,train_steps=5000,restarts=1,validation_steps=0)");
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_NE(o.output.find("trained  validation reward per step"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("reward   mean per step"), std::string::npos);
  EXPECT_NE(o.output.find("(se)\ncost"), std::string::npos) << o.output;
  std::ifstream in(dir / "a" / "summary.json");
  const nlohmann::json a = nlohmann::json::parse(in);
  const std::string trained = a["policy"]["params"]["trained_coefficients"].get<std::string>();
  EXPECT_EQ(std::count(trained.begin(), trained.end(), ','), 4) << trained;
  EXPECT_EQ(a["policy"]["params"]["train_evaluations"], "21");  // start, 3 x 6, 2 finalists
  // This search moves off its start, so the rerun below tells the trained h from the start.
  EXPECT_NE(trained, a["policy"]["params"]["coefficients"].get<std::string>());
  Outcome q =
      run(common + (dir / "b").string() + " --policy quadratic(coefficients=" + trained + ")");
  ASSERT_EQ(q.status, 0) << q.output;
  std::ifstream in_b(dir / "b" / "summary.json");
  const nlohmann::json b = nlohmann::json::parse(in_b);
  EXPECT_EQ(a["results"]["mean_reward"], b["results"]["mean_reward"]);
  EXPECT_EQ(a["results"]["time_avg_l1"], b["results"]["time_avg_l1"]);
  auto read = [](const std::filesystem::path& f) {
    std::ifstream s(f);
    return std::string(std::istreambuf_iterator<char>(s), {});
  };
  EXPECT_EQ(read(dir / "a" / "trajectory.csv"), read(dir / "b" / "trajectory.csv"));
  std::filesystem::remove_all(dir);
}

// A trained policy saved by --save-policy runs again without training, as quadratic(file=)
// and as planner(load=): the same trajectory byte for byte. A file for another model is
// refused naming both; training reports its progress on stderr and its time in summary.json.
TEST(Cli, ASavedPolicyRunsAgainWithoutTrainingAndTheSameTrajectory) {
  auto dir = fresh_dir("stablerl_cli_saved");
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "trained.toml").string();
  const std::string common =
      "run --model criss_cross_bh --steps 400 --reps 2 --every 1 --quiet --out ";
  Outcome o = run("run --model criss_cross_bh --steps 400 --reps 2 --every 1 --out " +
                  (dir / "a").string() +
                  " --policy planner(rounds=2,population=6,train_steps=2000,restarts=1,"
                  "validation_steps=4000) --save-policy " +
                  file);
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_NE(o.output.find("training  restart 1/1, round 1/2"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("finalists validated"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("saved    " + file), std::string::npos) << o.output;
  const nlohmann::json a = read_summary(dir / "a");
  EXPECT_GT(a["results"]["build_seconds"].get<double>(), 0.0);
  auto read = [](const std::filesystem::path& f) {
    std::ifstream s(f);
    return std::string(std::istreambuf_iterator<char>(s), {});
  };
  for (const std::string policy : {"quadratic(file=" + file + ")", "planner(load=" + file + ")"}) {
    const auto out = dir / (policy.substr(0, 7));
    Outcome q = run(common + out.string() + " --policy " + policy);
    ASSERT_EQ(q.status, 0) << policy << "\n" << q.output;
    EXPECT_EQ(read(dir / "a" / "trajectory.csv"), read(out / "trajectory.csv")) << policy;
    EXPECT_EQ(q.output.find("training"), std::string::npos) << q.output;
  }
  // A loaded policy saves again to the same h.
  Outcome again = run(common + (dir / "again").string() + " --policy planner(load=" + file +
                      ") --save-policy " + (dir / "again.toml").string());
  ASSERT_EQ(again.status, 0) << again.output;
  auto coefficients = [&](const std::filesystem::path& f) {
    const std::string text = read(f);
    const auto at = text.find("\ncoefficients = ");
    return text.substr(at, text.find('\n', at + 1) - at);
  };
  EXPECT_EQ(coefficients(file), coefficients(dir / "again.toml"));
  Outcome other = run("run --model criss_cross_bl --steps 10 --quiet --out " +
                      (dir / "x").string() + " --policy quadratic(file=" + file + ")");
  EXPECT_EQ(other.status, 2) << other.output;
  EXPECT_NE(other.output.find("trained for criss_cross_bh"), std::string::npos) << other.output;
  EXPECT_NE(other.output.find("criss_cross_bl"), std::string::npos) << other.output;
  // Not a policy file, and a policy that has no h to save.
  std::ofstream(dir / "junk.toml") << "format = \"something else\"\n";
  EXPECT_EQ(run(common + (dir / "y").string() +
                " --policy quadratic(file=" + (dir / "junk.toml").string() + ")")
                .status,
            2);
  EXPECT_EQ(run(common + (dir / "z").string() + " --policy maxweight --save-policy " + file).status,
            2);
  std::filesystem::remove_all(dir);
}

// Ctrl-C while the planner trains stops it at once: exit 130, a message, nothing written.
TEST(Cli, AnInterruptDuringTrainingStopsAtOnce) {
  auto dir = fresh_dir("stablerl_cli_train_stop");
  Background b =
      start("run --model dg_reentrant_6 --policy planner --steps 1000 --out " + dir.string());
  // Well inside the first round (about 8 s of training), also under the sanitizers.
  ::usleep(3000000);
  ::kill(b.pid, SIGINT);
  const std::string out = b.read_all();
  EXPECT_EQ(b.wait(), 130) << out;
  EXPECT_NE(out.find("interrupted while the policy trained"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir));
}

TEST(Cli, RunWritesSummaryAndTrajectory) {
  auto dir = fresh_dir("stablerl_cli_run");
  Outcome o =
      run("run --model two_queue --lambda 0.3,0.3 --mu 0.9,0.9 --gamma 0.9 --policy "
          "sparse-sampling --C 2 --H 3 --tau 0.01 --steps 200 --reps 2 --seed 1 "
          "--threads 2 --every 10 --out " +
          dir.string());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_NE(o.output.find("time-average"), std::string::npos);
  std::ifstream in(dir / "summary.json");
  nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_NE(j["command"].get<std::string>().find("--C 2"), std::string::npos);
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["theory"]["lemma1"]["delta"], 0.0001);
  EXPECT_EQ(j["results"]["decisions"], 400);
  std::ifstream csv(dir / "trajectory.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 2 * 20);
  std::filesystem::remove_all(dir);
}

TEST(Cli, ResultsDoNotDependOnThreads) {
  auto a = fresh_dir("stablerl_cli_t1"), b = fresh_dir("stablerl_cli_t2");
  std::string common = "run --C 2 --H 3 --steps 100 --reps 3 --quiet --out ";
  ASSERT_EQ(run(common + a.string() + " --threads 1").status, 0);
  ASSERT_EQ(run(common + b.string() + " --threads 2").status, 0);
  auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(slurp(a / "trajectory.csv"), slurp(b / "trajectory.csv"));
  std::filesystem::remove_all(a);
  std::filesystem::remove_all(b);
}

TEST(Cli, BadInputExitsTwoNamingTheOption) {
  const std::vector<std::pair<std::string, std::string>> cases{
      {"run --lambda 1.5,0.3", "lambda[1]"},
      {"run --lambda 0,0.3", "lambda[1]"},
      {"run --model single_server --lambda 0.3,0.3 --mu 0.9,0.9,0.9", "mu"},
      {"run --gamma 1", "--gamma"},
      {"run --gamma nan", "--gamma"},
      {"run --C 0", "--C"},
      {"run --H 0", "--H"},
      {"run --tau -1", "--tau"},
      {"run --model nope", "model"},
      {"run --policy nope", "policy"},
      {"run --policy priority:3,1", "priority order"},
      {"run --mu nan,0.9", "mu"},
      {"run --steps 0", "--steps"},
      {"run --C 20 --H 10", "--budget"},
      {"run --set colour=red", "colour"},
      {"run --bogus", "--bogus"},
      {"run --policy grid-sparse-sampling --eps 0", "--eps"},
      {"run --policy grid-sparse-sampling --eps nan", "--eps"},
      {"run --policy grid-sparse-sampling --C 200 --H 60 --budget 1e6", "--budget"},
      {"run --model workload --set mean=0.5", "mean"},
      {"run --model random_walk --policy cmu", "policy"},
      {"theory --oracle grid --zeta 1 --nu-prime 1", "--dim"},
      {"theory --oracle grid --zeta 0 --nu-prime 1 --dim 2", "--zeta"},
      {"theory --oracle tree", "--oracle"},
      {"run --policy adaptive --delta0 0", "--delta0"},
      {"run --policy adaptive --delta0 1.5", "--delta0"},
      {"run --policy adaptive --H-max 0", "--H-max"},
      {"run --policy adaptive --C-max 0", "--C-max"},
      {"run --policy adaptive --schedule exact", "--schedule"},
      {"run --policy adaptive --schedule theory", "--budget"},
      {"theory --gamma 0", "--gamma"},
      {"theory --delta 1.5", "--delta"},
      {"theory --alpha 0.1", "--nu"},
      {"theory --alpha 2 --nu 1 --gap 0.1", "alpha"},
  };
  for (const auto& [args, field] : cases) {
    Outcome o = run(args.rfind("run", 0) == 0 ? args + " --out ''" : args);
    EXPECT_EQ(o.status, 2) << args << "\n" << o.output;
    EXPECT_EQ(o.output.rfind("error: ", 0), 0u) << args << "\n" << o.output;
    EXPECT_NE(o.output.find(field), std::string::npos) << args << "\n" << o.output;
  }
}

TEST(Cli, BudgetRefusalHappensBeforeAnyWork) {
  auto dir = fresh_dir("stablerl_cli_budget");
  Outcome o = run("run --C 20 --H 10 --out " + dir.string());
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.output.find("2.69e+14"), std::string::npos) << o.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "summary.json"));
}

TEST(Cli, TheoryJsonHasTheDocumentedKeys) {
  Outcome o =
      run("theory --gamma 0.9 --delta 0.1 --actions 2 --alpha 0.1 --nu 1 --rmax 1 "
          "--gap 0.05 --json");
  ASSERT_EQ(o.status, 0) << o.output;
  nlohmann::json j = nlohmann::json::parse(o.output);
  EXPECT_EQ(j["H"], 22);
  EXPECT_NEAR(j["C"].get<double>(), 9654905.2, 0.1);
  EXPECT_NEAR(j["v_max"].get<double>(), 10, 1e-12);
  EXPECT_GT(j["log10_samples"].get<double>(), 160);
  EXPECT_NEAR(j["tau_alpha"].get<double>(), 0.01 / 192, 1e-15);
  EXPECT_NEAR(j["delta_alpha"].get<double>(), std::pow(0.01 / 192, 2), 1e-20);
}

TEST(Cli, GridPlannerRunsOnIntegerAndContinuousModels) {
  for (const char* model : {"two_queue", "workload"}) {
    auto dir = fresh_dir(std::string("stablerl_cli_grid_") + model);
    Outcome o = run(std::string("run --model ") + model +
                    " --policy grid-sparse-sampling --C 10 --H 8 --eps 0.5 --steps 50 --reps 2 "
                    "--out " +
                    dir.string());
    ASSERT_EQ(o.status, 0) << o.output;
    std::ifstream in(dir / "summary.json");
    nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_EQ(j["policy"]["params"]["oracle"], "grid");
    EXPECT_GT(j["results"]["states_per_decision"].get<double>(), 0.0);
    EXPECT_GT(j["results"]["samples_per_decision"].get<double>(), 0.0);
    std::filesystem::remove_all(dir);
  }
}

TEST(Cli, AdaptiveRunRecordsItsScheduleAndAVerdict) {
  auto dir = fresh_dir("stablerl_cli_adaptive");
  Outcome o =
      run("run --policy adaptive --oracle grid --H-max 6 --C-max 10 --steps 300 --reps 2 "
          "--out " +
          dir.string());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_NE(o.output.find("verdict"), std::string::npos);
  std::ifstream in(dir / "summary.json");
  nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_LT(j["adaptive"]["final_delta"]["mean"].get<double>(), 1.0);
  EXPECT_EQ(j["replications"][0]["halved_at"][0], 1);  // ln^2 1 = 0: the first test passes
  EXPECT_TRUE(j["results"].contains("verdict"));
  std::ifstream diag(dir / "diagnostics.json");
  nlohmann::json d = nlohmann::json::parse(diag);
  for (const char* key : {"tail", "return_times", "drift", "growth", "envelope", "verdict"}) {
    EXPECT_TRUE(d.contains(key)) << key;
  }
  std::ifstream csv(dir / "trajectory.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "rep,t,q1,q2,action,reward,samples,delta,tau,C,H");
  std::filesystem::remove_all(dir);
}

// Width and height from a PNG's IHDR chunk (bytes 16..23, big-endian).
std::pair<unsigned, unsigned> png_size(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  unsigned char h[24] = {};
  in.read(reinterpret_cast<char*>(h), 24);
  EXPECT_EQ(std::string(reinterpret_cast<char*>(h + 1), 3), "PNG") << p;
  auto be = [&](int i) {
    return (unsigned{h[i]} << 24) | (unsigned{h[i + 1]} << 16) | (unsigned{h[i + 2]} << 8) |
           unsigned{h[i + 3]};
  };
  return {be(16), be(20)};
}

TEST(Cli, PlotWritesPngsOfTheRequestedSize) {
  auto dir = fresh_dir("stablerl_cli_plot");
  ASSERT_EQ(run("run --policy adaptive --H-max 3 --C-max 3 --steps 400 --reps 2 --quiet --out " +
                dir.string())
                .status,
            0);
  Outcome o = run("plot " + dir.string() + " --width 640 --height 400");
  ASSERT_EQ(o.status, 0) << o.output;
  for (const char* name : {"queues.png", "delta.png", "tail.png", "drift.png"}) {
    auto p = dir / "plots" / name;
    ASSERT_TRUE(std::filesystem::exists(p)) << name << "\n" << o.output;
    EXPECT_GT(std::filesystem::file_size(p), 1000u) << name;
    EXPECT_EQ(png_size(p), std::make_pair(640u, 400u)) << name;
  }
  EXPECT_EQ(run("plot " + dir.string() + " --width 50").status, 2);
  EXPECT_EQ(run("plot /nonexistent/folder").status, 2);
  std::filesystem::remove_all(dir);
}

TEST(Cli, ExperimentRunsEveryRunAndTabulatesThem) {
  auto dir = fresh_dir("stablerl_cli_experiment");
  auto file = write_file("stablerl_exp_ok.toml",
                         "name = \"tiny\"\nout = \"" + dir.string() +
                             "\"\n[defaults]\nlambda = [0.7, 0.155]\nsteps = 300\nreps = 2\n"
                             "[[run]]\nname = \"lq\"\npolicy = \"longest-queue\"\n"
                             "[[run]]\nname = \"rand\"\npolicy = \"random\"\nseed = 3\n");
  Outcome o = run("experiment " + file.string());
  ASSERT_EQ(o.status, 0) << o.output;
  std::ifstream md(dir / "summary.md");
  std::string text(std::istreambuf_iterator<char>(md), {});
  EXPECT_NE(text.find("| lq | longest-queue |"), std::string::npos) << text;
  EXPECT_NE(text.find("| rand | random |"), std::string::npos) << text;
  std::ifstream in(dir / "rand" / "summary.json");
  nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["seed"], 3);
  EXPECT_EQ(j["model"]["params"]["lambda"], "0.7,0.155");
  EXPECT_NE(j["command"].get<std::string>().find("--policy random"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Cli, ExperimentFileErrorsNameTheKeyAndLine) {
  EXPECT_EQ(run("experiment /nonexistent/file.toml").status, 2);
  const std::vector<std::pair<std::string, std::string>> cases{
      {"[[run]]\nname = \"a\"\npolicy = \"cmu\"\ncolour = 3\n", ":4: unknown key 'colour'"},
      {"speed = 2\n[[run]]\nname = \"a\"\n", ":1: unknown key 'speed'"},
      {"[defaults]\nstepz = 10\n[[run]]\nname = \"a\"\n", ":2: unknown key 'stepz'"},
      {"[[run]]\npolicy = \"cmu\"\n", "needs a name"},
      {"[[run]]\nname = \"a\"\n[[run]]\nname = \"a\"\n", "used twice"},
      {"[[run]]\nname = \"a\"\nout = \"x\"\n", "set by the experiment"},
      {"[[run]\nname = 1\n", "bad.toml:1"},
      {"title = \"no runs\"\n", "unknown key 'title'"},
  };
  for (const auto& [text, expected] : cases) {
    auto file = write_file("bad.toml", text);
    Outcome o = run("experiment " + file.string());
    EXPECT_EQ(o.status, 2) << text << "\n" << o.output;
    EXPECT_NE(o.output.find(expected), std::string::npos) << text << "\n" << o.output;
  }
}

TEST(Cli, TheoryGridFiguresHaveTheirKeys) {
  Outcome o =
      run("theory --gamma 0.9 --delta 0.1 --actions 2 --oracle grid --zeta 1 "
          "--nu-prime 1 --dim 2 --json");
  ASSERT_EQ(o.status, 0) << o.output;
  nlohmann::json j = nlohmann::json::parse(o.output);
  // eps = 0.1 * 10 * 0.1 / (2 * 0.9 * sqrt 2); N = (22 / eps)^2; C = 64800 ln(2 * 2 * N / 0.1).
  double eps = 0.1 / (1.8 * std::sqrt(2.0));
  double n = std::pow(22 / eps, 2);
  EXPECT_NEAR(j["eps"].get<double>(), eps, 1e-15);
  EXPECT_NEAR(j["C_grid"].get<double>() / (64800 * std::log(40 * n)), 1.0, 1e-12);
  EXPECT_NEAR(j["log10_samples_grid"].get<double>(),
              std::log10(std::ceil(64800 * std::log(40 * n)) * 2 * n), 1e-9);
  EXPECT_LT(j["log10_samples_grid"].get<double>(), j["log10_samples"].get<double>());
}

TEST(Cli, NamesComeFromTheRegistriesSoTheyCannotDrift) {
  Outcome bad = run("run --policy nope --out ''");
  EXPECT_EQ(bad.status, 2);
  Outcome list = run("list policies");
  ASSERT_EQ(list.status, 0) << list.output;
  for (const char* name : {"sparse-sampling", "greedy-sparse-sampling", "grid-sparse-sampling",
                           "greedy-grid-sparse-sampling", "adaptive", "maxweight", "backpressure",
                           "cmu", "longest-queue", "priority", "lbfs", "fbfs",
                           "work-conserving-random", "random", "value-iteration"}) {
    EXPECT_NE(bad.output.find(name), std::string::npos) << name << "\n" << bad.output;
    EXPECT_NE(list.output.find("  " + std::string(name) + "  "), std::string::npos) << name;
  }
  Outcome models = run("list models");
  ASSERT_EQ(models.status, 0);
  for (const char* name : {"two_queue", "single_server", "random_walk", "workload", "network",
                           "lu_kumar", "criss_cross_bh"}) {
    EXPECT_NE(models.output.find("  " + std::string(name) + "  "), std::string::npos) << name;
  }
  EXPECT_NE(models.output.find("lambda"), std::string::npos);
  Outcome help = run("run --help");
  EXPECT_NE(help.output.find("--H-max"), std::string::npos);
  EXPECT_NE(help.output.find("criss_cross_bh"), std::string::npos);
  EXPECT_NE(help.output.find("value-iteration"), std::string::npos);
  EXPECT_EQ(run("list widgets").status, 2);
}

TEST(Cli, OptionsGoToTheComponentThatTakesThemAndOthersAreRefused) {
  // --C means nothing to cmu: refused, naming what cmu and two_queue do take.
  Outcome o = run("run --policy cmu --C 3 --out ''");
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("error: --C: got '3'"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("ties"), std::string::npos) << o.output;
  // Spec strings and flags combine; a parameter set both ways is an error.
  auto dir = fresh_dir("stablerl_cli_spec");
  Outcome spec =
      run("run --model 'two_queue(lambda=[0.5,0.2])' --policy 'sparse-sampling(C=2)' "
          "--H 2 --steps 50 --reps 2 --quiet --out " +
          dir.string());
  ASSERT_EQ(spec.status, 0) << spec.output;
  std::ifstream in(dir / "summary.json");
  nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["model"]["params"]["lambda"], "0.5,0.2");
  EXPECT_EQ(j["policy"]["params"]["C"], "2");
  EXPECT_EQ(j["policy"]["params"]["H"], "2");
  EXPECT_EQ(run("run --policy 'sparse-sampling(C=2)' --C 3 --out ''").status, 2);
  EXPECT_EQ(run("run --model 'two_queue(lambda=0.5,0.2)' --lambda 0.1,0.1 --out ''").status, 2);
  std::filesystem::remove_all(dir);
}

TEST(Cli, AnOutFolderHoldingOtherFilesIsRefusedBeforeTheRun) {
  auto dir = fresh_dir("stablerl_cli_foreign");
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "notes.txt") << "keep me";
  Outcome o = run("run --steps 10 --out " + dir.string());
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("notes.txt"), std::string::npos) << o.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "notes.txt"));
  EXPECT_FALSE(std::filesystem::exists(dir / "summary.json"));
  std::filesystem::remove_all(dir);
}

TEST(Cli, HelpAndVersionExitZero) {
  EXPECT_EQ(run("--help").status, 0);
  EXPECT_EQ(run("run --help").status, 0);
  EXPECT_EQ(run("--version").status, 0);
  EXPECT_EQ(run("").status, 2);
}

TEST(Cli, SigintAndSigtermWritePartialResultsAndExitWith128PlusTheSignal) {
  for (int sig : {SIGINT, SIGTERM}) {
    auto dir = fresh_dir("stablerl_cli_signal");
    const auto lock = dir.parent_path() / ".stablerl_cli_signal.lock";
    Background b = start("run --policy sparse-sampling --steps 1e7 --reps 2 --every 1000 --out " +
                         dir.string());
    ASSERT_TRUE(wait_for(lock));  // the run holds its folder: it is simulating
    ::usleep(300000);
    ::kill(b.pid, sig);
    const std::string text = b.read_all();
    EXPECT_EQ(b.wait(), 128 + sig) << text;
    nlohmann::json j = read_summary(dir);
    EXPECT_TRUE(j["interrupted"].get<bool>());
    EXPECT_GT(j["results"]["decisions"].get<double>(), 0);
    EXPECT_FALSE(std::filesystem::exists(lock)) << "the lock outlived the run";
    for (const auto& e : std::filesystem::directory_iterator(dir.parent_path())) {
      EXPECT_EQ(e.path().filename().string().find(".stablerl_cli_signal.tmp"), std::string::npos);
    }
    std::filesystem::remove_all(dir);
  }
}

TEST(Cli, AStopInsideALongDecisionEndsItInsteadOfWaiting) {
  // One decision of (|A| C)^(H-1) = 4^29 samples would take days: the oracle polls the stop
  // flag, so the run ends at once with that decision dropped.
  auto dir = fresh_dir("stablerl_cli_long_decision");
  Background b = start(
      "run --policy sparse-sampling --C 2 --H 30 --budget 1e19 --steps 5 "
      "--reps 1 --out " +
      dir.string());
  ASSERT_TRUE(wait_for(dir.parent_path() / ".stablerl_cli_long_decision.lock"));
  ::usleep(300000);
  ::kill(b.pid, SIGINT);
  const std::string text = b.read_all();
  EXPECT_EQ(b.wait(), 130) << text;
  EXPECT_EQ(read_summary(dir)["results"]["decisions"], 0);
  std::filesystem::remove_all(dir);
}

TEST(Cli, ASecondRunIntoABusyFolderIsRefused) {
  auto dir = fresh_dir("stablerl_cli_busy");
  Background a = start("run --policy sparse-sampling --steps 1e7 --reps 1 --out " + dir.string());
  ASSERT_TRUE(wait_for(dir.parent_path() / ".stablerl_cli_busy.lock"));
  Outcome b = run("run --steps 10 --out " + dir.string());
  EXPECT_EQ(b.status, 2) << b.output;
  EXPECT_NE(b.output.find("holds it"), std::string::npos) << b.output;
  ::kill(a.pid, SIGINT);
  a.read_all();
  EXPECT_EQ(a.wait(), 130);
  std::filesystem::remove_all(dir);
}

TEST(Cli, FolderNamesAreDataNeverShellCode) {
  // The old plot ran gnuplot through the shell with the folder name quoted by hand.
  auto base = fresh_dir("stablerl_cli_shell");
  std::filesystem::create_directories(base);
  const std::string evil = "x';touch PWNED;'y";
  Outcome o = run_argv({"run", "--steps", "50", "--reps", "2", "--plot", "--quiet", "--out", evil},
                       base.c_str());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_TRUE(std::filesystem::exists(base / evil / "plots" / "queues.png"));
  Outcome p = run_argv({"plot", evil}, base.c_str());
  EXPECT_EQ(p.status, 0) << p.output;
  EXPECT_FALSE(std::filesystem::exists(base / "PWNED"));
  EXPECT_FALSE(std::filesystem::exists("PWNED"));
  // The scripts name their files relative to plots/, so they still work after the folder moved
  // into place (and a user can rerun them there).
  std::ifstream gp(base / evil / "plots" / "queues.gp");
  std::string script(std::istreambuf_iterator<char>(gp), {});
  EXPECT_EQ(script.find(evil), std::string::npos);
  // A name that is not UTF-8 is bytes like any other: summary.json is still written.
  const std::string latin1 = "caf\xe9";
  Outcome l = run_argv({"run", "--steps", "20", "--quiet", "--out", latin1}, base.c_str());
  EXPECT_EQ(l.status, 0) << l.output;
  EXPECT_TRUE(std::filesystem::exists(base / latin1 / "summary.json"));
  std::filesystem::remove_all(base);
}

// Every file under `dir` whose name starts with PWNED (what an injected `touch` would leave).
bool any_pwned(const std::filesystem::path& dir) {
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec);
       it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (it->path().filename().string().rfind("PWNED", 0) == 0) return true;
  }
  return false;
}

TEST(Cli, NamesFromARunFolderReachTheChartsAsDataNeverAsGnuplotCode) {
  // gnuplot substitutes `command` inside double-quoted strings and expands @macros; the old
  // scripts wrote names into the code with only '"' replaced.
  auto base = fresh_dir("stablerl_cli_gnuplot");
  std::filesystem::create_directories(base);
  Outcome o = run_argv(
      {"run", "--policy", "maxweight", "--steps", "200", "--reps", "2", "--quiet", "--out", "d"},
      base.c_str());
  ASSERT_EQ(o.status, 0) << o.output;
  const std::vector<std::string> hostile{"x`touch PWNED1`y",
                                         "\"`touch PWNED2`\"",
                                         "'`touch PWNED3`'",
                                         "\\\"; `touch PWNED4`; \"",
                                         "@ARG0 @ARG1",
                                         "$(touch PWNED5)",
                                         "a\n!touch PWNED6\nb",
                                         "\"\nsystem(\"touch PWNED7\")\n\"",
                                         "{/Symbol a} ^{x} &{y} \\\\"};
  for (const std::string& text : hostile) {
    nlohmann::json j = read_summary(base / "d");
    j["policy"]["name"] = text;
    j["model"]["name"] = text;
    std::ofstream(base / "d" / "summary.json") << j.dump();
    std::filesystem::remove_all(base / "d" / "plots");
    Outcome p = run_argv({"plot", "d"}, base.c_str());
    EXPECT_EQ(p.status, 0) << text << "\n" << p.output;
    EXPECT_TRUE(std::filesystem::exists(base / "d" / "plots" / "queues.png")) << text;
    EXPECT_FALSE(any_pwned(base)) << text;
    std::ifstream gp(base / "d" / "plots" / "queues.gp");
    const std::string script(std::istreambuf_iterator<char>(gp), {});
    EXPECT_EQ(script.find("PWNED"), std::string::npos) << script;
  }
  std::filesystem::remove_all(base);
}

TEST(Cli, ATrailingSlashOrDotInOutNamesTheSameFolderAndTheCurrentOneIsRefusedFirst) {
  auto base = fresh_dir("stablerl_cli_slash");
  std::filesystem::create_directories(base / "o");
  for (const std::string out : {"o/x/", "o/x/.", "o/x//", "./o/x/"}) {
    Outcome o = run_argv({"run", "--steps", "50", "--quiet", "--out", out}, base.c_str());
    EXPECT_EQ(o.status, 0) << out << "\n" << o.output;
    EXPECT_TRUE(std::filesystem::exists(base / "o" / "x" / "summary.json")) << out;
    EXPECT_TRUE(std::filesystem::exists(base / "o" / "x" / "trajectory.csv")) << out;
    EXPECT_FALSE(std::filesystem::exists(base / "o" / "x" / ".x.lock")) << out;
  }
  // The current directory cannot be replaced as a whole: refused before the run (a run of
  // 1e9 steps would not end within the test's time otherwise).
  for (const std::string out : {".", "./", "o/.."}) {
    Outcome o = run_argv(
        {"run", "--steps", "1e9", "--policy", "maxweight", "--quiet", "--out", out}, base.c_str());
    EXPECT_EQ(o.status, 2) << out << "\n" << o.output;
    EXPECT_NE(o.output.find("other than the current directory"), std::string::npos) << o.output;
  }
  std::filesystem::remove_all(base);
}

TEST(Cli, WhatThePlotsNeedIsCheckedBeforeTheRunAndAFailedPlotKeepsTheRun) {
  auto base = fresh_dir("stablerl_cli_plotneeds");
  std::filesystem::create_directories(base);
  // --every 0 writes no trajectory rows to draw: refused up front (1e9 steps never finish).
  Outcome e = run_argv({"run", "--steps", "1e9", "--policy", "maxweight", "--every", "0", "--plot",
                        "--quiet", "--out", "e"},
                       base.c_str());
  EXPECT_EQ(e.status, 2) << e.output;
  EXPECT_NE(e.output.find("every"), std::string::npos) << e.output;
  // Without gnuplot on PATH, the same: refused before the run, naming --plot.
  const std::string path = std::getenv("PATH") ? std::getenv("PATH") : "";
  ::setenv("PATH", (base / "empty").c_str(), 1);
  Outcome g = run_argv(
      {"run", "--steps", "1e9", "--policy", "maxweight", "--plot", "--quiet", "--out", "g"},
      base.c_str());
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(g.status, 2) << g.output;
  EXPECT_NE(g.output.find("--plot"), std::string::npos) << g.output;
  EXPECT_NE(g.output.find("gnuplot"), std::string::npos) << g.output;
  // A gnuplot that fails (here /bin/false under its name) after the run: the run's files stay.
  std::filesystem::create_directories(base / "fakebin");
  std::filesystem::create_symlink("/bin/false", base / "fakebin" / "gnuplot");
  ::setenv("PATH", (base / "fakebin").c_str(), 1);
  Outcome f = run_argv({"run", "--steps", "50", "--plot", "--quiet", "--out", "f"}, base.c_str());
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(f.status, 2) << f.output;
  EXPECT_NE(f.output.find("the run's files were written to f"), std::string::npos) << f.output;
  EXPECT_EQ(f.output.find(".tmp."), std::string::npos) << f.output;
  EXPECT_TRUE(std::filesystem::exists(base / "f" / "summary.json"));
  EXPECT_TRUE(std::filesystem::exists(base / "f" / "trajectory.csv"));
  EXPECT_FALSE(std::filesystem::exists(base / "f" / "plots"));
  std::filesystem::remove_all(base);
}

TEST(Cli, SolveAndNetworkShowPrintWhatTheyComputed) {
  Outcome s = run("solve two_queue --cap 20 --average");
  ASSERT_EQ(s.status, 0) << s.output;
  EXPECT_NE(s.output.find("average reward per step"), std::string::npos) << s.output;
  // The policy table goes to any file, a pipe or /dev/stdout without replacing it.
  Outcome table = run("solve two_queue --cap 3 --out /dev/stdout");
  ASSERT_EQ(table.status, 0) << table.output;
  EXPECT_NE(table.output.find("q1,q2,action,action_name,value"), std::string::npos) << table.output;
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  EXPECT_EQ(run("solve two_queue --cap 3 --out /dev/null").status, 0);
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
  EXPECT_EQ(run("solve two_queue --cap 3 --out /tmp").status, 2);
  EXPECT_EQ(run("solve random_walk --cap 3").status, 2);
  // Condition 2 made visible: the lu_kumar box's discounted optimum piles jobs at its cap and
  // grows once simulated untruncated; two_queue's does not.
  Outcome lk = run("solve lu_kumar --set reward=linear --cap 8 --simulate 50000");
  ASSERT_EQ(lk.status, 0) << lk.output;
  EXPECT_NE(lk.output.find("unstable"), std::string::npos) << lk.output;
  EXPECT_NE(lk.output.find("piles jobs at its cap"), std::string::npos) << lk.output;
  Outcome tq = run("solve two_queue --cap 20 --simulate 50000");
  ASSERT_EQ(tq.status, 0) << tq.output;
  EXPECT_NE(tq.output.find("0% of steps with a buffer at or past the cap; stable"),
            std::string::npos)
      << tq.output;
  EXPECT_EQ(run("solve two_queue --cap 3 --simulate -1").status, 2);
  // A tolerance below what doubles certify is refused up front (1e-16 ran 1e7 sweeps).
  for (const char* tolerance : {"1e-16", "1e-300", "0"}) {
    Outcome t =
        run(std::string("solve criss_cross_il --cap 10 --average --tolerance ") + tolerance);
    EXPECT_EQ(t.status, 2) << t.output;
    EXPECT_NE(t.output.find("--tolerance"), std::string::npos) << t.output;
  }
  EXPECT_EQ(run("run --policy q-learning(cap=3,train_steps=1e19) --steps 10").status, 2);
  Outcome series = run("solve two_queue --cap 20 --average --check-cap 5,10");
  ASSERT_EQ(series.status, 0) << series.output;
  EXPECT_NE(series.output.find("cap 5 "), std::string::npos) << series.output;
  EXPECT_NE(series.output.find("from cap 10 to cap 20"), std::string::npos) << series.output;
  EXPECT_EQ(run("solve two_queue --cap 20 --average --check-cap 10,5").status, 2);
  EXPECT_EQ(run("solve two_queue --cap 20 --lost-jobs sometimes").status, 2);
  Outcome show = run("network show lu_kumar");
  ASSERT_EQ(show.status, 0) << show.output;
  EXPECT_NE(show.output.find("0.933333"), std::string::npos) << show.output;  // station loads
  EXPECT_NE(show.output.find("[[class]]"), std::string::npos);
  EXPECT_EQ(run("network show /tmp").status, 2);
  EXPECT_NE(run("network show /tmp").output.find("directory"), std::string::npos);
}

TEST(Cli, SmallRefusalsNameTheFlagAndLargeValuesAreNotSilentlyChanged) {
  const std::vector<std::pair<std::string, std::string>> refused{
      {"run --init 1e300,0", "--init[1]"}, {"run --threads 4294967296", "--threads"},
      {"run --model network", "spec"},     {"run --model network --spec /tmp", "directory"},
      {"run --seed -1", "--seed"},         {"run --steps 9e18", "--memory"},
      {"experiment /tmp", "directory"},
  };
  for (const auto& [args, field] : refused) {
    Outcome o = run(args + " --out ''");
    if (args.rfind("experiment", 0) == 0) o = run(args);
    EXPECT_EQ(o.status, 2) << args << "\n" << o.output;
    EXPECT_NE(o.output.find(field), std::string::npos) << args << "\n" << o.output;
  }
  // Seeds are unsigned 64-bit; a temperature whose square underflows still runs.
  auto dir = fresh_dir("stablerl_cli_seed");
  Outcome o =
      run("run --seed 9223372036854775808 --tau 1e-200 --steps 20 --quiet --out " + dir.string());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_EQ(read_summary(dir)["seed"].get<std::uint64_t>(), 9223372036854775808ull);
  std::filesystem::remove_all(dir);
}

}  // namespace
