// `stablerl theory`: the paper's parameter formulas for given (gamma, delta, |A|) and, with
// alpha, Theorem 1's tau(alpha).

#include <fmt/format.h>

#include <iostream>

#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/params.hpp"
#include "stablerl/core/theory.hpp"

namespace stablerl::cli {
namespace {

// The formulas' inputs; alpha, nu, gap and the grid's zeta, nu_prime, dim are asked for only
// when the figures that need them are.
const ParamSchema& theory_schema() {
  static const ParamSchema schema{
      ParamDef("gamma", ParamType::kDouble).def(0.9).open_range(0, 1).doc("discount factor"),
      ParamDef("delta", ParamType::kDouble)
          .def(0.1)
          .open_range(0, 1)
          .doc("accuracy/confidence delta"),
      ParamDef("actions", ParamType::kInt)
          .def(std::int64_t{2})
          .at_least(1)
          .doc("number of actions |A|"),
      ParamDef("rmax", ParamType::kDouble)
          .def(1.0)
          .range(0, INFINITY, true, true)
          .doc("reward range R_max"),
      ParamDef("alpha", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("Lyapunov drift alpha of the optimal policy"),
      ParamDef("nu", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("Lyapunov increment bound nu"),
      ParamDef("gap", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("minimum Q gap Delta_min"),
      ParamDef("oracle", ParamType::kChoice)
          .choices({"vanilla", "grid"})
          .def(std::string("vanilla"))
          .doc("vanilla, or grid for Lemma 2's figures too"),
      ParamDef("zeta", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("Lipschitz constant of V* (grid)"),
      ParamDef("nu_prime", ParamType::kDouble)
          .derived()
          .range(0, INFINITY, true, true)
          .doc("bound on ||s' - s|| per step (grid)"),
      ParamDef("dim", ParamType::kInt).derived().at_least(1).doc("state dimension d (grid)")};
  return schema;
}

struct TheoryArgs {
  ParamOptions params;
  bool json = false;
};

double required(const Params& p, const char* name, const char* why) {
  if (!p.has(name)) throw Error(flag_name(name), "", why);
  return p.real(name);
}

int execute(const TheoryArgs& a) {
  const Params p = theory_schema().resolve(a.params.given(), "theory",
                                           [](std::string_view n) { return flag_name(n); });
  const double gamma = p.real("gamma"), delta = p.real("delta"), rmax = p.real("rmax");
  const std::int64_t actions = p.integer("actions");
  const theory::Lemma1 l1 = theory::lemma1(gamma, delta, actions, rmax);
  nlohmann::json j{{"gamma", gamma},
                   {"delta", delta},
                   {"actions", actions},
                   {"rmax", rmax},
                   {"H", l1.horizon},
                   {"C", l1.width},
                   {"C_ceil", std::ceil(l1.width)},
                   {"log10_samples", l1.log10_samples},
                   {"v_max", l1.v_max},
                   {"error_bound", l1.error_bound}};
  std::optional<theory::TauAlpha> t;
  if (p.has("alpha")) {
    const double nu = required(p, "nu", "the increment bound nu > 0, required with --alpha");
    const double gap = required(p, "gap", "Delta_min > 0, required with --alpha");
    t = theory::tau_alpha(p.real("alpha"), nu, gamma, rmax, actions, gap);
    j["tau_alpha"] = t->tau;
    j["delta_alpha"] = t->delta();
    j["tau_terms"] = {{"drift", t->drift_term},
                      {"reward", t->reward_term},
                      {"mixed", t->mixed_term},
                      {"gap", t->gap_term}};
  } else if (p.has("nu") || p.has("gap")) {
    throw Error("--alpha", "", "the drift alpha > 0, required with --nu and --gap");
  }
  std::optional<theory::Lemma2> grid;
  double zeta = 0, nu_prime = 0;
  std::int64_t dim = 0;
  if (p.text("oracle") == "grid") {
    zeta = required(p, "zeta", "the Lipschitz constant of V* > 0 (--oracle grid)");
    nu_prime = required(p, "nu_prime", "the increment bound nu' > 0 (--oracle grid)");
    if (!p.has("dim")) throw Error("--dim", "", "the state dimension d >= 1 (--oracle grid)");
    dim = p.integer("dim");
    grid = theory::lemma2(l1, zeta, nu_prime, dim);
    j["eps"] = grid->eps;
    j["log10_grid_states"] = grid->log10_grid_states;
    j["C_grid"] = grid->width;
    j["log10_samples_grid"] = grid->log10_samples;
  }
  const std::int64_t h = l1.horizon;
  const double c = l1.width, log10_samples = l1.log10_samples, v_max = l1.v_max;
  if (a.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << fmt::format("Lemma 1, gamma = {:g}, delta = {:g}, |A| = {}\n", gamma, delta,
                           actions);
  std::cout << fmt::format("  H = ceil(log_gamma delta)          = {}\n", h);
  std::cout << fmt::format("  C (eq. spare_oracle_C)             = {:.7g}\n", c);
  std::cout << fmt::format("  log10 sum_h (|A| C)^h, h = 1..H    = {:.4f}\n", log10_samples);
  std::cout << fmt::format("  V_max = R_max / (1 - gamma)        = {:g}\n", v_max);
  std::cout << fmt::format("  error bound 2 V_max delta          = {:g} (w.p. >= {:g})\n",
                           2 * v_max * delta, 1 - delta);
  if (grid) {
    std::cout << fmt::format("Lemma 2 (grid oracle), zeta = {:g}, nu' = {:g}, d = {}\n", zeta,
                             nu_prime, dim);
    std::cout << fmt::format("  eps = delta V_max (1-gamma) / (2 zeta gamma sqrt d) = {:.6g}\n",
                             grid->eps);
    std::cout << fmt::format("  log10 N(H, eps) = d log10(H nu' / eps)             = {:.4f}\n",
                             grid->log10_grid_states);
    std::cout << fmt::format("  C = 8 gamma^2 ln(2|A|N/delta) / (delta^2 (1-gamma)^2) = {:.7g}\n",
                             grid->width);
    std::cout << fmt::format(
        "  log10 C |A| N                                      = {:.4f}"
        " (vanilla: {:.4f})\n",
        grid->log10_samples, log10_samples);
  }
  if (t) {
    std::cout << fmt::format("Theorem 1, tau(alpha) = min of\n");
    std::cout << fmt::format("  sqrt(alpha / (24 nu))              = {:.6g}\n", t->drift_term);
    std::cout << fmt::format("  (1 - gamma) / (8 R_max)            = {:.6g}\n", t->reward_term);
    std::cout << fmt::format("  (1 - gamma) alpha / (48 R_max |A|^2 nu) = {:.6g}\n", t->mixed_term);
    std::cout << fmt::format("  Delta_min / ln(24 nu |A| / alpha)  = {:.6g}\n", t->gap_term);
    std::cout << fmt::format("  tau(alpha) = {:.6g}, delta(alpha) = tau^2 = {:.6g}\n", t->tau,
                             t->delta());
  }
  return 0;
}

}  // namespace

Runner add_theory_command(CLI::App& app) {
  auto args = std::make_shared<TheoryArgs>();
  CLI::App* cmd = app.add_subcommand("theory", "the paper's parameter formulas");
  for (const auto& d : theory_schema().defs()) {
    std::string help = d.help();
    if (d.default_text()) help += " (default " + *d.default_text() + ")";
    add_param_option(*cmd, d, help, true, args->params);
  }
  cmd->add_flag("--json", args->json, "print one JSON object");
  return [args] { return execute(*args); };
}

}  // namespace stablerl::cli
