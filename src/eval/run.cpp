#include "stablerl/eval/run.hpp"

#include <fmt/format.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "stablerl/core/error.hpp"
#include "stablerl/core/memory.hpp"
#include "stablerl/core/version.hpp"
#include "stablerl/eval/report.hpp"
#include "stablerl/models/registry.hpp"

namespace stablerl {

const ParamSchema& run_schema() {
  static const ParamSchema schema{
      ParamDef("steps", ParamType::kUInt)
          .def(std::int64_t{1000})
          .at_least(1)
          .doc("time steps T per replication"),
      ParamDef("reps", ParamType::kUInt).def(std::int64_t{4}).at_least(1).doc("replications R"),
      ParamDef("seed", ParamType::kUInt).def(std::int64_t{1}).doc("random seed (any 64-bit value)"),
      ParamDef("threads", ParamType::kInt)
          .def(std::int64_t{0})
          .range(0, 1024)
          .doc("worker threads (0: one per core); results do not depend on it"),
      ParamDef("every", ParamType::kUInt)
          .def(std::int64_t{1})
          .doc("keep every N-th step in trajectory.csv (0: none)"),
      ParamDef("warmup", ParamType::kUInt)
          .def(std::int64_t{0})
          .doc("steps at the start left out of the averages (steady state after a warm-up)"),
      ParamDef("levels", ParamType::kDoubleList)
          .def(std::vector<double>{10, 20, 50})
          .at_least(0)
          .doc("report P(||q||_1 > b) for these b"),
      ParamDef("control_variates", ParamType::kBool)
          .def(false)
          .doc("also report the mean reward with shadow-function control variates (monomials "
               "of the state up to degree 3, fewer above 6 coordinates; exact where the "
               "relative value is in their span; each block of a replication weighted by the "
               "fit on the steps before it, read within twice the queues that fit saw); "
               "models with explicit transitions"),
      ParamDef("budget", ParamType::kDouble)
          .def(1e8)
          .at_least(1)
          .doc("refuse planners expected to draw more samples per decision"),
      ParamDef("delta", ParamType::kDouble)
          .derived()
          .open_range(0, 1)
          .doc("delta of the theory figures in the summary (default tau^2, Theorem 1)"),
      ParamDef("memory", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("bytes the run may hold, checked before it starts (default half the physical "
               "memory)")};
  return schema;
}

void apply_run_params(RunSpec& spec, const ParamMap& params, const FieldNamer& namer) {
  const Params p = run_schema().resolve(params, "run", namer);
  spec.simulation.steps = p.count("steps");
  spec.simulation.reps = p.count("reps");
  spec.simulation.seed = p.count("seed");
  spec.simulation.threads = static_cast<int>(p.integer("threads"));
  spec.simulation.every = p.count("every");
  spec.simulation.warmup = p.count("warmup");
  spec.simulation.levels = p.list("levels");
  spec.simulation.control_variates = p.flag("control_variates");
  spec.budget = p.real("budget");
  if (p.has("delta")) spec.delta = p.real("delta");
  if (p.has("memory")) spec.memory = p.real("memory");
}

ParamMap run_param_texts(const RunSpec& spec) {
  const SimulationConfig& c = spec.simulation;
  const ParamSchema& s = run_schema();
  ParamMap m;
  auto put = [&](const char* name, ParamValue v) { m[name] = s[name].format(v); };
  put("steps", c.steps);
  put("reps", c.reps);
  put("seed", c.seed);
  put("threads", std::int64_t{c.threads});
  put("every", c.every);
  put("warmup", c.warmup);
  put("levels", c.levels);
  put("control_variates", c.control_variates);
  put("budget", spec.budget);
  if (spec.delta) put("delta", *spec.delta);
  if (spec.memory) put("memory", *spec.memory);
  for (const auto& name : s.names()) {
    const bool optional = s[name].is_derived();
    if (!optional && !m.count(name)) {
      throw std::logic_error("run_param_texts: run setting '" + name + "' has no text");
    }
  }
  return m;
}

bool run_setting_changes_results(std::string_view name) {
  // The thread count never changes results (the streams are per replication and task); the
  // memory limit only decides whether a run may start.
  return name != "threads" && name != "memory";
}

namespace {

std::string field_of(const FieldNamer& namer, std::string_view name) {
  return namer ? namer(name) : std::string(name);
}

// Runs f; an Error naming a parameter of `schema` (or an entry of one, "lambda[2]") is
// rethrown naming it as the caller spells it.
template <class F>
auto renaming(const ParamSchema& schema, const FieldNamer& namer, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    if (!namer || !e.has_field()) throw;
    const std::string& field = e.field();
    const std::string base = field.substr(0, field.find('['));
    if (!schema.find(base)) throw;
    throw e.renamed(namer(base) + field.substr(base.size()));
  }
}

ComponentSpec merged(const std::string& text, const std::string& what, const ParamMap& extra,
                     const FieldNamer& namer) {
  ComponentSpec spec = parse_component_spec(text, what);
  for (const auto& [key, value] : extra) {
    if (spec.params.count(key)) {
      throw Error(field_of(namer, key), value,
                  fmt::format("a value set once (the {} spec sets it too)", what));
    }
    spec.params[key] = value;
  }
  return spec;
}

struct Parts {
  std::unique_ptr<Model> model;
  ResolvedPolicy policy;
  PolicyContext context;
  double memory_bytes = 0, memory_limit = 0;
};

// Replications run at once: one per worker thread, at most one per replication.
double concurrent_replications(const SimulationConfig& c) {
  const double threads = c.threads > 0 ? static_cast<double>(c.threads)
                                       : static_cast<double>(std::thread::hardware_concurrency());
  return std::max(1.0, std::min(threads, static_cast<double>(c.reps)));
}

Parts resolve_parts(const RunSpec& spec, const FieldNamer& namer) {
  run_schema()["budget"].check(ParamValue{spec.budget}, field_of(namer, "budget"));
  Parts parts;
  const ComponentSpec m = merged(spec.model, "model", spec.model_params, namer);
  const ModelEntry& entry = builtin_models().entry(m.name);
  parts.model = renaming(entry.params, namer, [&] { return builtin_models().create(m, namer); });
  renaming(run_schema(), namer, [&] {
    spec.simulation.validate(*parts.model);
    return 0;
  });
  const ComponentSpec p = merged(spec.policy, "policy", spec.policy_params, namer);
  parts.context.budget = spec.budget;
  parts.memory_limit = spec.memory.value_or(default_memory_limit());
  run_schema()["memory"].check(ParamValue{parts.memory_limit}, field_of(namer, "memory"));
  parts.policy = builtin_policies().resolve(*parts.model, p, {}, parts.context, namer);
  const double expected = parts.policy.samples_per_decision;
  if (expected > spec.budget) {
    const std::string what = p.name == "adaptive" ? "adaptive (after its first halving)"
                                                  : format_component_spec(p.name, p.params);
    throw Error(field_of(namer, "budget"), format_double(spec.budget),
                fmt::format("at least the {:.3g} samples per decision (log10 = {:.2f}) that "
                            "policy {} on {} ({} actions) would draw; lower C or H (H_max, "
                            "C_max for adaptive), or raise the budget",
                            expected, std::log10(expected), what, parts.model->name(),
                            parts.model->num_actions()));
  }
  // Memory: the stored rows, what the policy shares, and its tables once per replication
  // running at a time. What is left is each instance's share for its runtime guard.
  const double rows = simulation_bytes(spec.simulation, parts.model->dim(), Decision::kMaxColumns);
  const double instances = concurrent_replications(spec.simulation);
  const MemoryEstimate& pm = parts.policy.memory;
  parts.memory_bytes = rows + pm.shared + instances * pm.per_instance;
  check_memory(
      field_of(namer, "memory"), parts.memory_bytes, parts.memory_limit,
      fmt::format("this run ({} of trajectory and diagnostics, {} of policy tables{})",
                  format_bytes(rows), format_bytes(pm.shared + instances * pm.per_instance),
                  instances > 1 ? fmt::format(" for {:.0f} replications at a time", instances)
                                : std::string()));
  parts.context.memory = (parts.memory_limit - rows - pm.shared) / instances;
  return parts;
}

TheoryFigures theory_figures(const Model& model, const Policy& policy, const ResolvedPolicy& rp,
                             std::optional<double> delta) {
  TheoryFigures t;
  t.actions = static_cast<std::int64_t>(model.num_actions());
  const RewardBounds rb = model.reward_bounds();
  t.r_max = rb.bounded() ? rb.r_max() : NAN;
  t.gamma = rp.params.has("gamma") ? rp.params.real("gamma") : NAN;
  t.v_max = std::isfinite(t.gamma) && std::isfinite(t.r_max) && t.r_max > 0
                ? theory::v_max(t.r_max, t.gamma)
                : NAN;
  t.policy = policy.name();
  if (rp.params.has("C") && rp.params.has("H")) {
    t.width = rp.params.integer("C");
    t.depth = rp.params.integer("H");
  }
  t.samples_per_decision = rp.samples_per_decision;
  if (!delta && rp.params.has("tau")) {
    // Theorem 1's delta = tau^2; a temperature so small that its square underflows has no
    // Lemma 1 figures.
    const double tau = rp.params.real("tau");
    if (tau > 0 && tau < 1 && tau * tau > 0) delta = tau * tau;
  }
  if (delta && std::isfinite(t.gamma)) {
    t.lemma1 = theory::lemma1(t.gamma, *delta, t.actions, t.r_max > 0 ? t.r_max : NAN);
  }
  return t;
}

}  // namespace

void validate_run(const RunSpec& spec, const FieldNamer& namer) {
  resolve_parts(spec, namer);
}

RunEstimate estimate_run(const RunSpec& spec, const FieldNamer& namer) {
  const Parts parts = resolve_parts(spec, namer);
  RunEstimate e;
  e.samples_per_decision = parts.policy.samples_per_decision;
  e.memory_bytes = parts.memory_bytes;
  const SimulationConfig& c = spec.simulation;
  e.decisions = static_cast<double>(c.steps) * static_cast<double>(c.reps);
  // Every run setting that can change a result, read from the schema, so that a new setting
  // enters the key without being listed here.
  std::string settings;
  const ParamMap texts = run_param_texts(spec);
  for (const auto& name : run_schema().names()) {
    if (!run_setting_changes_results(name)) continue;
    const auto it = texts.find(name);
    settings += fmt::format("{} {}\n", name, it == texts.end() ? std::string("-") : it->second);
  }
  e.fingerprint =
      fmt::format("stablerl {}\nmodel {}\npolicy {}\n{}initial {}\n", version(),
                  format_component_spec(parts.model->name(), parts.model->params()),
                  format_component_spec(parts.policy.entry->name, parts.policy.params.texts()),
                  settings, format_double_list(c.initial_state));
  return e;
}

RunResult prepare_run(const RunSpec& spec, const FieldNamer& namer, const std::atomic<bool>* stop,
                      const TrainingCallback& training) {
  Parts parts = resolve_parts(spec, namer);
  parts.context.stop = stop;
  parts.context.progress = training;
  const auto began = std::chrono::steady_clock::now();
  RunResult r;
  r.spec = spec;
  // Built inside an arena of the run's threads: a policy that trains before the run
  // (policy-search) uses as many cores as the run will.
  const int threads =
      spec.simulation.threads > 0 ? spec.simulation.threads : tbb::info::default_concurrency();
  tbb::task_arena arena(threads);
  arena.execute([&] {
    r.policy = renaming(parts.policy.entry->params, namer,
                        [&] { return parts.policy.build(*parts.model, parts.context); });
  });
  r.build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
  r.theory = theory_figures(*parts.model, *r.policy, parts.policy, spec.delta);
  r.theory.memory_bytes = parts.memory_bytes;
  r.theory.memory_limit = parts.memory_limit;
  r.model = std::move(parts.model);
  return r;
}

void simulate_run(RunResult& r, const RunControl& control) {
  r.simulation = simulate(*r.model, *r.policy, r.spec.simulation, control.stop, control.progress);
  r.aggregate = aggregate(r.simulation);
  r.stability = diagnose_result(r.simulation);
}

RunResult run(const RunSpec& spec, const RunControl& control, const FieldNamer& namer) {
  RunResult r = prepare_run(spec, namer, control.stop);
  simulate_run(r, control);
  return r;
}

}  // namespace stablerl
