// `stablerl sweep`: cells keyed by their parameters, resumable after a kill, identical results
// however they are run (threads, an interrupted-then-resumed run, MPI ranks).

#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>

#include "cli_harness.hpp"

namespace {

using namespace stablerl::testing;
namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::size_t lines_of(const fs::path& p) {
  const std::string t = slurp(p);
  return static_cast<std::size_t>(std::count(t.begin(), t.end(), '\n'));
}

std::size_t cells_done(const fs::path& out) {
  std::size_t n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(out / "cells", ec)) {
    n += fs::exists(e.path() / "summary.json");
  }
  return n;
}

// 120 cells: two_queue at ten loads x three policies x four seeds; the planner cells take a
// few tens of milliseconds each, so the sweep runs for a few seconds.
fs::path hundred_cells(const fs::path& out) {
  return write_file("stablerl_sweep_120.toml",
                    "name = \"hundred\"\nout = \"" + out.string() +
                        "\"\n[base]\nsteps = 4000\nreps = 2\nevery = 0\n"
                        "[axes]\nload = [0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95]\n"
                        "policy = [\"longest-queue\", \"sparse-sampling(C=2,H=4)\", "
                        "\"greedy-grid-sparse-sampling(C=6,H=8)\"]\nseed = [1, 2, 3, 4]\n");
}

TEST(Sweep, SmokeRunsSkipsWhatIsDoneAndListsItsCells) {
  const auto out = fresh_dir("stablerl_sweep_smoke");
  const std::string file = std::string(STABLERL_SOURCE_DIR) + "/sweeps/smoke.toml";
  Outcome a = run("sweep " + file + " --out " + out.string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_EQ(lines_of(out / "results.csv"), 13u);  // a header and 12 cells
  EXPECT_NE(a.output.find("12 cells (0 done already)"), std::string::npos) << a.output;
  std::size_t described = 0;  // every cell folder says which cell it is
  for (const auto& e : fs::directory_iterator(out / "cells")) {
    described += fs::exists(e.path() / "cell.json") && fs::exists(e.path() / "summary.json");
  }
  EXPECT_EQ(described, 12u);
  const std::string first = slurp(out / "results.csv");
  Outcome b = run("sweep " + file + " --out " + out.string());
  ASSERT_EQ(b.status, 0) << b.output;
  EXPECT_NE(b.output.find("12 done already"), std::string::npos) << b.output;
  EXPECT_NE(b.output.find("(0 run now"), std::string::npos) << b.output;
  EXPECT_EQ(slurp(out / "results.csv"), first);
  Outcome list = run("sweep " + file + " --out " + out.string() + " --list");
  ASSERT_EQ(list.status, 0);
  EXPECT_EQ(std::count(list.output.begin(), list.output.end(), '\n'), 12);
  EXPECT_NE(list.output.find("--cell 11"), std::string::npos);
  // A failed cell is kept as failed until --retry-failed runs it again.
  fs::path victim;
  for (const auto& e : fs::directory_iterator(out / "cells")) {
    if (e.is_directory()) victim = e.path();
  }
  fs::remove_all(victim);
  std::ofstream(victim.string() + ".failed") << "an earlier failure\n";
  Outcome c = run("sweep " + file + " --out " + out.string());
  EXPECT_NE(c.output.find("1 failed"), std::string::npos) << c.output;
  Outcome d = run("sweep " + file + " --out " + out.string() + " --retry-failed");
  EXPECT_NE(d.output.find("12 done, 0 failed"), std::string::npos) << d.output;
  EXPECT_EQ(slurp(out / "results.csv"), first);
#ifdef STABLERL_MPIRUN
  const auto ranks = fresh_dir("stablerl_sweep_smoke_mpi");
  Outcome m = run_program({STABLERL_MPIRUN, "--allow-run-as-root", "--oversubscribe", "-n", "2",
                           STABLERL_BIN, "sweep", file, "--out", ranks.string()});
  ASSERT_EQ(m.status, 0) << m.output;
  EXPECT_EQ(slurp(ranks / "results.csv"), first);
  fs::remove_all(ranks);
#endif
  fs::remove_all(out);
}

TEST(SweepSlow, KilledHalfwayItResumesToTheSameResultsAsAnUninterruptedAndAnMpiRun) {
  const auto whole = fresh_dir("stablerl_sweep_whole"), killed = fresh_dir("stablerl_sweep_killed");
  const fs::path file_whole = hundred_cells(whole);
  Outcome a = run("sweep " + file_whole.string());
  ASSERT_EQ(a.status, 0) << a.output;
  ASSERT_EQ(lines_of(whole / "results.csv"), 121u);
  const std::string expected = slurp(whole / "results.csv");
  // Killed with SIGKILL (no chance to clean up) once about a third of the cells are done.
  const fs::path file_killed = hundred_cells(killed);
  Background b = start("sweep " + file_killed.string());
  for (int i = 0; i < 600 && cells_done(killed) < 40; ++i) ::usleep(20000);
  ::kill(b.pid, SIGKILL);
  b.read_all();
  b.wait();
  const std::size_t before = cells_done(killed);
  EXPECT_GE(before, 40u);
  EXPECT_LT(before, 120u) << "the sweep finished before the kill: make its cells slower";
  Outcome resumed = run("sweep " + file_killed.string());
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_NE(resumed.output.find(std::to_string(before) + " done already"), std::string::npos)
      << resumed.output;
  EXPECT_EQ(slurp(killed / "results.csv"), expected);
  // Nothing half-written survives: no temporary folders are left in cells/.
  for (const auto& e : fs::directory_iterator(killed / "cells")) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
#ifdef STABLERL_MPIRUN
  // Two MPI ranks drawing cells from one counter write the same results.
  const auto ranks = fresh_dir("stablerl_sweep_mpi");
  Outcome m = run_program({STABLERL_MPIRUN, "--allow-run-as-root", "--oversubscribe", "-n", "2",
                           STABLERL_BIN, "sweep", file_whole.string(), "--out", ranks.string()});
  ASSERT_EQ(m.status, 0) << m.output;
  EXPECT_NE(m.output.find("2 ranks"), std::string::npos) << m.output;
  EXPECT_EQ(slurp(ranks / "results.csv"), expected);
  fs::remove_all(ranks);
#endif
  fs::remove_all(whole);
  fs::remove_all(killed);
}

TEST(Sweep, BadFilesNameTheirLineAndAChangedSweepDoesNotReuseAFolder) {
  const auto out = fresh_dir("stablerl_sweep_bad");
  const std::vector<std::pair<std::string, std::string>> cases{
      {"[axes]\npolicy = [\"cmu\", \"maxweight\"]\nC = [2, 4]\n", ":3: unknown key 'C'"},
      {"speed = 1\n[axes]\nseed = [1]\n", ":1: unknown key 'speed'"},
      {"[base]\nstepz = 10\n[axes]\nseed = [1]\n", ":2: unknown key 'stepz'"},
      {"[axes]\nseed = []\n", "non-empty array"},
      {"[axes]\nseed = [1, 1]\n", "twice"},
      {"zip = [[\"seed\", \"policy\"]]\n[axes]\nseed = [1, 2]\npolicy = [\"cmu\"]\n",
       "equal lengths"},
      {"[axes]\npolicy = [\"sparse-sampling(C=20,H=10)\"]\n", "budget"},
  };
  for (const auto& [text, expected] : cases) {
    const fs::path f = write_file("bad_sweep.toml", text);
    Outcome o = run("sweep " + f.string() + " --out " + out.string());
    EXPECT_EQ(o.status, 2) << text << "\n" << o.output;
    EXPECT_NE(o.output.find(expected), std::string::npos) << text << "\n" << o.output;
  }
  const fs::path one = write_file("one_sweep.toml", "out = \"" + out.string() +
                                                        "\"\n[base]\nsteps = 100\n[axes]\n"
                                                        "policy = [\"cmu\"]\n");
  ASSERT_EQ(run("sweep " + one.string()).status, 0);
  const fs::path other = write_file("other_sweep.toml", "out = \"" + out.string() +
                                                            "\"\n[base]\nsteps = 200\n[axes]\n"
                                                            "policy = [\"cmu\"]\n");
  Outcome o = run("sweep " + other.string());
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("another sweep"), std::string::npos) << o.output;
  EXPECT_EQ(run("sweep " + other.string() + " --force").status, 0);
  fs::remove_all(out);
}

// Every run setting is in the cell key: warmup and control_variates were not, so a sweep
// edited from warmup 0 to 150 reused the old cells and warmup = [0, 5] was "the same run".
TEST(Sweep, EveryResultChangingSettingIsInTheCellKey) {
  const auto out = fresh_dir("stablerl_sweep_warmup");
  const fs::path axis = write_file(
      "warmup_axis.toml", "out = \"" + out.string() +
                              "\"\n[base]\nsteps = 400\nreps = 2\nevery = 0\n"
                              "[axes]\nwarmup = [0, 150]\ncontrol_variates = [false, true]\n");
  Outcome o = run("sweep " + axis.string());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_NE(o.output.find("4 cells (0 done already)"), std::string::npos) << o.output;
  // The same sweep with warmup moved: its cells are new ones, not "done already".
  auto edited = [&](const std::string& warmup) {
    return write_file("warmup_edit.toml", "out = \"" + (out / "e").string() +
                                              "\"\n[base]\nsteps = 400\nreps = 2\nevery = 0\n"
                                              "warmup = " +
                                              warmup + "\n[axes]\nseed = [1, 2]\n");
  };
  ASSERT_EQ(run("sweep " + edited("0").string()).status, 0);
  Outcome again = run("sweep " + edited("150").string() + " --force");
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_NE(again.output.find("2 cells (0 done already)"), std::string::npos) << again.output;
  fs::remove_all(out);
}

TEST(Sweep, ARewardGivenTwiceIsRefusedAsOnTheCommandLine) {
  const fs::path f = write_file("twice_sweep.toml",
                                "[base]\nsteps = 100\nmodel = \"lu_kumar\"\nreward = \"linear\"\n"
                                "set = [\"reward=bounded\"]\n[axes]\npolicy = [\"cmu\"]\n");
  Outcome o = run("sweep " + f.string() + " --list");
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("set once"), std::string::npos) << o.output;
}

TEST(Sweep, ABadNestedPolicySpecIsRefusedByListNamingItsParameter) {
  const fs::path f = write_file(
      "nested_sweep.toml",
      "[base]\nsteps = 100\n[axes]\npolicy = [\"value-iteration(cap=5,outside=bogus)\"]\n");
  Outcome o = run("sweep " + f.string() + " --list");
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("outside"), std::string::npos) << o.output;
}

// A sweep folder is new or holds only a sweep's files: the user's results.md is never
// overwritten, and --merge reads the manifest before anything.
TEST(Sweep, AFolderHoldingAUsersFilesIsRefusedAndMergeNeedsTheManifest) {
  const auto out = fresh_dir("stablerl_sweep_foreign");
  fs::create_directories(out);
  std::ofstream(out / "results.md") << "my notes";
  const fs::path f = write_file("foreign_sweep.toml", "out = \"" + out.string() +
                                                          "\"\n[base]\nsteps = 100\n[axes]\n"
                                                          "policy = [\"cmu\"]\n");
  Outcome o = run("sweep " + f.string());
  EXPECT_EQ(o.status, 2) << o.output;
  EXPECT_NE(o.output.find("sweep.json"), std::string::npos) << o.output;
  Outcome m = run("sweep " + f.string() + " --merge");
  EXPECT_EQ(m.status, 2) << m.output;
  EXPECT_EQ(slurp(out / "results.md"), "my notes");
  std::ofstream(out / "thesis.tex") << "precious";
  fs::remove(out / "results.md");
  EXPECT_EQ(run("sweep " + f.string()).status, 2);
  EXPECT_EQ(slurp(out / "thesis.tex"), "precious");
  // An out that is a file.
  fs::remove_all(out);
  std::ofstream(out) << "a file";
  EXPECT_EQ(run("sweep " + f.string()).status, 2);
  EXPECT_EQ(slurp(out), "a file");
  fs::remove(out);
  // A merge of a folder no sweep ran into.
  EXPECT_EQ(run("sweep " + f.string() + " --merge").status, 2);
}

// Series labels reach the charts as gnuplot arguments: a file name with backquotes is shown,
// never run (the old region chart ran `touch PWNED` from a spec axis).
TEST(Sweep, ChartLabelsFromTheAxesAreDataNeverGnuplotCode) {
  const auto base = fresh_dir("stablerl_sweep_chart_labels");
  fs::create_directories(base);
  fs::copy_file(fs::path(STABLERL_SOURCE_DIR) / "networks" / "lu_kumar.toml",
                base / "a`touch PWNED`.toml");
  std::ofstream(base / "s.toml")
      << "out = \"o\"\nplot = true\n[base]\nsteps = 500\nreps = 2\nevery = 0\n"
         "reward = \"linear\"\nmodel = \"network\"\n[axes]\nspec = [\"a`touch PWNED`.toml\"]\n"
         "policy = [\"maxweight\", \"lbfs\"]\nload = [0.5, 0.9]\n";
  Outcome o = run_argv({"sweep", "s.toml"}, base.c_str());
  ASSERT_EQ(o.status, 0) << o.output;
  EXPECT_TRUE(fs::exists(base / "o" / "plots" / "region-network.png"));
  EXPECT_TRUE(fs::exists(base / "o" / "plots" / "cost-network.png"));
  for (const auto& e : fs::recursive_directory_iterator(base)) {
    EXPECT_NE(e.path().filename().string(), "PWNED") << e.path();
  }
  EXPECT_EQ(slurp(base / "o" / "plots" / "region-network.gp").find("PWNED"), std::string::npos);
  fs::remove_all(base);
}

}  // namespace
