// The run API: a RunSpec in, a typed RunResult out, the cost guard before anything is built,
// errors named the caller's way, interrupted runs averaged over what ran, and run folders that
// are written as one unit.

#include <gtest/gtest.h>
#include <atomic>

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "stablerl/core/error.hpp"
#include "stablerl/eval/experiment.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/eval/run.hpp"
#include "stablerl/eval/run_folder.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {
namespace {

namespace fs = std::filesystem;

RunSpec small(const std::string& policy = "longest-queue") {
  RunSpec s;
  s.model = "two_queue(lambda=[0.4,0.3])";
  s.policy = policy;
  s.simulation.steps = 400;
  s.simulation.reps = 3;
  s.simulation.threads = 1;
  return s;
}

TEST(Run, ReturnsTypedAggregatesDiagnosticsAndTheory) {
  RunResult r = run(small("sparse-sampling(C=2,H=3)"));
  EXPECT_EQ(r.model->name(), "two_queue");
  EXPECT_EQ(r.policy->name(), "sparse-sampling");
  EXPECT_EQ(r.aggregate.replications, 3u);
  EXPECT_EQ(r.aggregate.decisions, 1200u);
  EXPECT_DOUBLE_EQ(r.aggregate.samples_per_decision, 4 + 16);
  ASSERT_TRUE(r.stability);
  EXPECT_EQ(r.stability->replications, 3u);
  EXPECT_FALSE(r.stability->tail.empty());
  EXPECT_EQ(r.stability->slope, r.stability->growth.slope);
  // delta = tau^2 (Theorem 1) by default; Lemma 1 at gamma 0.9.
  ASSERT_TRUE(r.theory.lemma1);
  EXPECT_DOUBLE_EQ(r.theory.lemma1->delta, 1e-4);
  EXPECT_EQ(*r.theory.width, 2);
  EXPECT_DOUBLE_EQ(r.theory.v_max, 10.0);
  // A baseline has no discount and no Lemma 1 figures.
  RunResult b = run(small("cmu"));
  EXPECT_FALSE(b.theory.lemma1);
  EXPECT_TRUE(std::isnan(b.theory.gamma));
}

TEST(Run, TheSameSpecGivesTheSameResultWhateverTheThreads) {
  RunSpec a = small("grid-sparse-sampling(C=4,H=4)");
  RunSpec b = a;
  b.simulation.threads = 2;
  RunResult ra = run(a), rb = run(b);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(ra.simulation.reps[i].states, rb.simulation.reps[i].states);
  }
}

TEST(Run, TheCostGuardRefusesFromTheParametersAloneNamingTheBudget) {
  RunSpec s = small("sparse-sampling(C=1e9,H=1e9)");
  try {
    prepare_run(s, flag_name);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "--budget");
    EXPECT_NE(e.allowed().find("samples per decision"), std::string::npos) << e.what();
  }
  s.policy = "sparse-sampling(C=20,H=10)";
  s.budget = 1e15;
  EXPECT_NO_THROW(validate_run(s));
  s.budget = 0.5;
  EXPECT_THROW(validate_run(s), Error);
}

TEST(Run, ErrorsNameParametersTheWayTheCallerSpellsThem) {
  auto field = [](RunSpec s, const FieldNamer& namer) {
    try {
      validate_run(s, namer);
    } catch (const Error& e) {
      return e.field();
    }
    return std::string("no error");
  };
  RunSpec s = small();
  s.model = "two_queue";
  s.model_params = {{"lambda", "0.3,1.5"}};
  EXPECT_EQ(field(s, flag_name), "--lambda[2]");
  EXPECT_EQ(field(s, {}), "lambda[2]");
  s.model_params = {{"lambda", "0.3,0.3,0.3"}};  // the model's own check, respelled
  EXPECT_EQ(field(s, flag_name), "--lambda");
  s.model_params.clear();
  s.policy = "adaptive";
  s.policy_params = {{"H_max", "0"}};
  EXPECT_EQ(field(s, flag_name), "--H-max");
  s.policy_params.clear();
  s.model = "two_queue(lambda=[0.3,0.3])";
  s.model_params = {{"lambda", "0.2,0.2"}};
  EXPECT_EQ(field(s, flag_name), "--lambda");  // set twice
}

// The sweep's cell key is estimate_run's fingerprint: every run setting that can change a
// result must move it, and the others (threads, memory) must not. The table names an
// alternative for every setting of run_schema(), so a new setting fails here until it is
// classified.
TEST(Run, TheFingerprintMovesWithEverySettingThatCanChangeAResult) {
  const std::map<std::string, std::string> alternative{
      {"steps", "401"},  {"reps", "4"},      {"seed", "8"},     {"threads", "2"},
      {"every", "7"},    {"warmup", "150"},  {"levels", "3,9"}, {"control_variates", "true"},
      {"budget", "1e7"}, {"delta", "0.001"}, {"memory", "1e9"}};
  RunSpec base = small("sparse-sampling(C=2,H=2)");
  const std::string reference = estimate_run(base).fingerprint;
  for (const std::string& name : run_schema().names()) {
    ASSERT_TRUE(alternative.count(name)) << "no alternative value for run setting " << name;
    // run_param_texts is apply_run_params' inverse: the base's settings with one changed.
    ParamMap texts = run_param_texts(base);
    texts[name] = alternative.at(name);
    RunSpec changed = base;
    apply_run_params(changed, texts);
    const std::string fingerprint = estimate_run(changed).fingerprint;
    if (run_setting_changes_results(name)) {
      EXPECT_NE(fingerprint, reference) << name << " changes results but not the key";
    } else {
      EXPECT_EQ(fingerprint, reference) << name << " does not change results";
    }
  }
  EXPECT_EQ(alternative.size(), run_schema().names().size());
  // And a setting that does change results does change them: warmup moves the means.
  ParamMap texts = run_param_texts(base);
  RunSpec same = base;
  apply_run_params(same, texts);
  EXPECT_EQ(estimate_run(same).fingerprint, reference);
  texts["warmup"] = "150";
  RunSpec warm = base;
  apply_run_params(warm, texts);
  EXPECT_NE(run(warm).aggregate.time_avg_l1.mean, run(base).aggregate.time_avg_l1.mean);
}

TEST(Run, ValidateRunBuildsNothing) {
  // A policy whose factory would fail if called: validation must not reach it.
  if (!builtin_policies().find("test-never-built")) {
    policy_registry().add(
        {"test-never-built",
         "a policy that refuses to be built",
         {},
         "",
         {},
         {},
         [](const Model&, const Params&, const PolicyContext&) -> std::unique_ptr<Policy> {
           throw Error("built");
         }});
  }
  RunSpec s = small("test-never-built");
  EXPECT_NO_THROW(validate_run(s));
  EXPECT_THROW(prepare_run(s), Error);
}

// Asks for a stop after its 50th decision: an interrupt in the middle of the first replication.
class StopAfter final : public Policy {
 public:
  explicit StopAfter(std::atomic<bool>* stop) : stop_(stop) {}
  std::string name() const override { return "test-stop-after"; }
  Decision decide(State s, Rng&, Rng&) override {
    if (++n_ == 50) stop_->store(true);
    Decision d;
    d.action = s[0] > 0 ? 0 : 1;
    return d;
  }
  std::unique_ptr<Policy> clone() const override { return std::make_unique<StopAfter>(stop_); }

 private:
  std::atomic<bool>* stop_;
  int n_ = 0;
};

TEST(Run, AnInterruptedRunAveragesOnlyTheStepsThatRan) {
  static std::atomic<bool> stop{false};
  if (!builtin_policies().find("test-stop-after")) {
    policy_registry().add(
        {"test-stop-after",
         "stops the run after 50 decisions",
         {},
         "",
         {},
         {},
         [](const Model&, const Params&, const PolicyContext&) -> std::unique_ptr<Policy> {
           return std::make_unique<StopAfter>(&stop);
         }});
  }
  RunSpec s = small("test-stop-after");
  s.simulation.reps = 4;
  RunResult r = prepare_run(s);
  simulate_run(r, {&stop, nullptr});
  ASSERT_TRUE(r.simulation.interrupted);
  std::size_t started = 0;
  for (const auto& rep : r.simulation.reps) started += rep.steps_done > 0;
  ASSERT_GE(started, 1u);
  EXPECT_EQ(r.aggregate.replications, started);
  // Replications that never started are not averaged in as zeros.
  double sum = 0;
  for (const auto& rep : r.simulation.reps) {
    if (rep.steps_done) sum += rep.time_avg_l1;
  }
  EXPECT_DOUBLE_EQ(r.aggregate.time_avg_l1.mean, sum / static_cast<double>(started));
  EXPECT_GT(r.aggregate.time_avg_l1.mean, 0.0);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(RunFolder, IsWrittenAsOneUnitAndAShorterRerunLeavesNoStaleFile) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_run_folder_test";
  fs::remove_all(dir);
  RunSpec s = small();
  s.command = "first";
  write_run_folder(dir, run(s));
  EXPECT_TRUE(fs::exists(dir / "diagnostics.json"));
  EXPECT_NE(slurp(dir / "summary.json").find("\"first\""), std::string::npos);
  // Two steps give no diagnostics: the earlier diagnostics.json must not survive beside the
  // new summary.
  s.simulation.steps = 2;
  s.command = "second";
  write_run_folder(dir, run(s));
  EXPECT_FALSE(fs::exists(dir / "diagnostics.json"));
  EXPECT_NE(slurp(dir / "summary.json").find("\"second\""), std::string::npos);
  // No temporary siblings are left behind.
  for (const auto& e : fs::directory_iterator(dir.parent_path())) {
    EXPECT_EQ(e.path().filename().string().find(".stablerl_run_folder_test."), std::string::npos)
        << e.path();
  }
  fs::remove_all(dir);
}

TEST(RunFolder, NeverReplacesAFolderThatHoldsSomethingElse) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_run_folder_foreign";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "thesis.tex") << "precious";
  EXPECT_THROW(check_run_folder(dir, "--out"), Error);
  EXPECT_THROW(write_run_folder(dir, run(small())), Error);
  EXPECT_EQ(slurp(dir / "thesis.tex"), "precious");
  EXPECT_THROW(check_run_folder(dir / "thesis.tex", "--out"), Error);  // a file
  fs::remove_all(dir);
}

// Writes an experiment file whose out is dir, then body (its [defaults] and [[run]] tables).
void write_experiment(const fs::path& file, const fs::path& dir, const std::string& body) {
  std::ofstream(file) << "out = \"" << dir.string() << "\"\n" << body;
}

// A stop while a run's policy trains (policy-search) ends the experiment there: that run's
// folder is not written, the summary is, and nothing crashes on the run that never ran.
TEST(Experiment, AStopWhileAPolicyTrainsWritesNothingForThatRun) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_experiment_train_stop";
  fs::remove_all(dir);
  const fs::path file = fs::temp_directory_path() / "stablerl_experiment_train_stop.toml";
  write_experiment(file, dir,
                   "[defaults]\nsteps = 100\n"
                   "[[run]]\nname = \"trained\"\nmodel = \"n_model_harrison\"\n"
                   "policy = \"planner\"\n");
  const Experiment ex = load_experiment(file);
  std::atomic<bool> stop{true};
  const std::string md = run_experiment(ex, {&stop, nullptr});
  EXPECT_FALSE(fs::exists(dir / "trained"));
  EXPECT_TRUE(fs::exists(dir / "summary.md"));
  EXPECT_EQ(md.find("| trained |"), std::string::npos) << md;
  fs::remove_all(dir);
  fs::remove(file);
}

TEST(Experiment, EveryRunIsValidatedBeforeTheFirstStarts) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_experiment_validate";
  fs::remove_all(dir);
  const fs::path file = fs::temp_directory_path() / "stablerl_experiment_validate.toml";
  write_experiment(file, dir,
                   "[defaults]\nsteps = 100\nC = 2\n"
                   "[[run]]\nname = \"a\"\npolicy = \"cmu\"\n"
                   "[[run]]\nname = \"b\"\npolicy = \"sparse-sampling\"\ngamma = nan\n");
  try {
    load_experiment(file);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("gamma"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "a"));
  // The [defaults] key C applies to the planner only; cmu does not take it.
  write_experiment(file, dir,
                   "[defaults]\nsteps = 100\nC = 2\n"
                   "[[run]]\nname = \"a\"\npolicy = \"cmu\"\n"
                   "[[run]]\nname = \"b\"\npolicy = \"sparse-sampling\"\nH = 2\n");
  const Experiment ex = load_experiment(file);
  ASSERT_EQ(ex.runs.size(), 2u);
  EXPECT_TRUE(ex.runs[0].spec.policy_params.empty());
  EXPECT_EQ(ex.runs[1].spec.policy_params.at("C"), "2");
  EXPECT_EQ(ex.runs[1].spec.simulation.steps, 100u);
  EXPECT_NE(ex.runs[1].spec.command.find("--C 2"), std::string::npos) << ex.runs[1].spec.command;
  for (const char* bad : {".", "..", "summary.md", "a/b"}) {
    std::ofstream(file) << "[[run]]\nname = \"" << bad << "\"\n";
    EXPECT_THROW(load_experiment(file), Error) << bad;
  }
  fs::remove(file);
}

// An experiment checks every run's folder before the first run starts: a foreign file in
// the last run's folder, or a "folder" that is a regular file, costs no simulation.
TEST(Experiment, EveryRunFolderIsCheckedBeforeTheFirstRunStarts) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_experiment_targets";
  fs::remove_all(dir);
  const fs::path file = fs::temp_directory_path() / "stablerl_experiment_targets.toml";
  write_experiment(file, dir,
                   "[defaults]\nsteps = 100\n"
                   "[[run]]\nname = \"a\"\npolicy = \"cmu\"\n"
                   "[[run]]\nname = \"b\"\npolicy = \"maxweight\"\n");
  const Experiment ex = load_experiment(file);
  fs::create_directories(dir / "b");
  std::ofstream(dir / "b" / "notes.txt") << "mine";
  EXPECT_THROW(run_experiment(ex, {}), Error);
  EXPECT_FALSE(fs::exists(dir / "a"));
  fs::remove_all(dir / "b");
  std::ofstream(dir / "b") << "a file";
  EXPECT_THROW(run_experiment(ex, {}), Error);
  EXPECT_FALSE(fs::exists(dir / "a"));
  fs::remove(dir / "b");
  run_experiment(ex, {});
  EXPECT_TRUE(fs::exists(dir / "a" / "summary.json"));
  EXPECT_TRUE(fs::exists(dir / "b" / "summary.json"));
  fs::remove_all(dir);
  fs::remove(file);
}

// One rule for every front end: a model parameter written as its own key and inside `set`
// is refused (the command line refuses --reward with --set reward=...), never silently won.
TEST(Experiment, AModelParameterSetTwiceIsRefusedNamingBothLines) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_experiment_twice";
  const fs::path file = fs::temp_directory_path() / "stablerl_experiment_twice.toml";
  write_experiment(file, dir,
                   "[[run]]\nname = \"a\"\nmodel = \"lu_kumar\"\npolicy = \"cmu\"\n"
                   "reward = \"linear\"\nset = [\"reward=bounded\"]\n");
  try {
    load_experiment(file);
    FAIL() << "accepted reward twice";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("reward"), std::string::npos) << what;
    EXPECT_NE(what.find("set once"), std::string::npos) << what;
  }
  fs::remove(file);
}

TEST(Experiment, EveryShippedExperimentFileValidates) {
  for (const auto& e : fs::directory_iterator(fs::path(STABLERL_SOURCE_DIR) / "experiments")) {
    if (e.path().extension() != ".toml") continue;
    EXPECT_NO_THROW(load_experiment(e.path())) << e.path();
  }
}

}  // namespace
}  // namespace stablerl

namespace stablerl {
namespace {

TEST(RunFolder, ALockHeldByALiveProcessRefusesAndOneLeftByADeadProcessIsTakenOver) {
  const fs::path dir = fs::temp_directory_path() / "stablerl_lock_test";
  const fs::path lock = fs::temp_directory_path() / ".stablerl_lock_test.lock";
  fs::remove(lock);
  {
    FolderLock held(dir, "--out");
    EXPECT_TRUE(fs::exists(lock));
    EXPECT_THROW(FolderLock(dir, "--out"), Error);  // this very process holds it
  }
  EXPECT_FALSE(fs::exists(lock));
  // A pid that no longer runs: a child that has exited and been reaped.
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);
  std::ofstream(lock) << child << "\n";
  EXPECT_NO_THROW(FolderLock(dir, "--out"));
  EXPECT_FALSE(fs::exists(lock));
}

}  // namespace
}  // namespace stablerl
