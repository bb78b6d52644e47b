#include "stablerl/models/network_spec.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "stablerl/core/error.hpp"
#include "stablerl/core/model.hpp"

namespace stablerl {

namespace {
constexpr double kMaxCost = 1e12;
}  // namespace

std::vector<std::pair<std::string_view, std::string_view>> builtin_network_sources();

namespace {

std::string at(const std::string& source, const toml::node& n) {
  return fmt::format("{}:{}", source, n.source().begin.line);
}

void only_keys(const std::string& source, const toml::table& t, const std::set<std::string>& ok,
               const std::string& where) {
  for (const auto& [k, v] : t) {
    if (!ok.count(std::string(k.str()))) {
      std::string allowed;
      for (const auto& a : ok) allowed += (allowed.empty() ? "" : ", ") + a;
      throw Error(fmt::format("{}: unknown key '{}' in {}; allowed: {}", at(source, v), k.str(),
                              where, allowed));
    }
  }
}

double number(const std::string& source, const toml::node& n, const std::string& key) {
  if (auto i = n.as_integer()) return static_cast<double>(i->get());
  if (auto f = n.as_floating_point()) {
    if (!std::isfinite(f->get())) {
      throw Error(fmt::format("{}: '{}' must be finite", at(source, n), key));
    }
    return f->get() + 0.0;  // -0.0 becomes 0, so that the spec writes back as it reads
  }
  throw Error(fmt::format("{}: '{}' must be a number", at(source, n), key));
}

std::vector<double> numbers(const std::string& source, const toml::node& n,
                            const std::string& key) {
  const toml::array* arr = n.as_array();
  if (!arr) throw Error(fmt::format("{}: '{}' must be an array of numbers", at(source, n), key));
  std::vector<double> out;
  for (const auto& x : *arr) out.push_back(number(source, x, key));
  return out;
}

std::string text(const std::string& source, const toml::node& n, const std::string& key) {
  if (auto s = n.as_string()) return s->get();
  throw Error(fmt::format("{}: '{}' must be a string", at(source, n), key));
}

// A TOML basic string ("..."), escaped so that every name a file can hold reads back
// unchanged: quote and backslash escaped, every control character as \uXXXX, the rest (valid
// UTF-8, since the name came from a parsed file) as it is. Not toml++'s writer: for a name with a
// newline and a run of single quotes it writes a multi-line literal string containing ''', which
// no parser reads back (the fuzzer found it). Numbers are written by hand too, as the shortest
// text that parses back to the same double (toml++ prints 0.4 as 0.40000000000000002).
std::string quoted(const std::string& x) {
  std::string out = "\"";
  for (const char ch : x) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20 || c == 0x7f) {
      out += fmt::format("\\u{:04X}", static_cast<unsigned>(c));
    } else {
      out += ch;
    }
  }
  out += '"';
  return out;
}

}  // namespace

double NetworkSpec::event_rate() const {
  if (uniformization > 0) return uniformization;
  double b = 0;
  for (const auto& c : classes) b += c.lambda;
  for (const auto& s : servers) {
    for (double m : s.mu) b += m;
  }
  return b;
}

void NetworkSpec::validate() const {
  const std::size_t k = classes.size();
  if (k == 0) throw Error("class", "none", "at least one [[class]]");
  if (servers.empty()) throw Error("server", "none", "at least one [[server]]");
  const bool slotted = time == TimeModel::kSlotted;
  const std::string rate_range =
      slotted ? "a probability in [0, 1] (slotted time)" : "a rate >= 0 (uniformized time)";
  for (std::size_t i = 0; i < k; ++i) {
    const auto& c = classes[i];
    const std::string field = fmt::format("class {} ({})", i + 1, c.name);
    if (!(c.lambda >= 0) || (slotted && c.lambda > 1) || !std::isfinite(c.lambda)) {
      throw Error(field + " lambda", format_double(c.lambda), rate_range);
    }
    if (c.route.size() != k) {
      throw Error(field + " route", format_double_list(c.route),
                  fmt::format("{} probabilities, one per class", k));
    }
    double total = 0;
    for (double p : c.route) {
      if (!(p >= 0 && p <= 1))
        throw Error(field + " route", format_double_list(c.route), "probabilities in [0, 1]");
      total += p;
    }
    if (total > 1 + 1e-12) {
      throw Error(field + " route", format_double_list(c.route),
                  "a row summing to at most 1 (the rest exits)");
    }
    // Costs weigh queue lengths of up to 1e15 jobs: 1e12 keeps every weighted sum finite.
    if (!(c.cost > 0) || !(c.cost <= kMaxCost))
      throw Error(field + " cost", format_double(c.cost), "a holding cost in (0, 1e12]");
    if (!(c.init >= 0) || c.init != std::floor(c.init) || !(c.init <= kMaxInitialCoordinate)) {
      throw Error(field + " init", format_double(c.init), "an integer in [0, 1e15]");
    }
  }
  for (std::size_t s = 0; s < servers.size(); ++s) {
    const auto& sv = servers[s];
    const std::string field = fmt::format("server {} ({}) mu", s + 1, sv.name);
    if (sv.mu.size() != k) {
      throw Error(field, format_double_list(sv.mu), fmt::format("{} rates, one per class", k));
    }
    for (double m : sv.mu) {
      if (!(m >= 0) || (slotted && m > 1) || !std::isfinite(m)) {
        throw Error(field, format_double_list(sv.mu), rate_range);
      }
    }
  }
  for (std::size_t i = 0; i < k; ++i) {
    bool served = false;
    for (const auto& sv : servers) served |= sv.mu[i] > 0;
    if (!served) {
      throw Error(fmt::format("class {} ({})", i + 1, classes[i].name), "no server",
                  "a class that some server can serve (a positive mu)");
    }
  }
  // Every class must be able to reach the exit; otherwise jobs circulate forever. Backwards
  // from the classes that leave with positive probability, over the reversed routing edges:
  // O(K^2) to read the dense rows, then linear in the edges.
  std::vector<std::vector<std::size_t>> into(k);
  std::vector<std::size_t> frontier;
  std::vector<bool> exits(k, false);
  for (std::size_t i = 0; i < k; ++i) {
    double total = 0;
    for (std::size_t j = 0; j < k; ++j) {
      total += classes[i].route[j];
      if (classes[i].route[j] > 0) into[j].push_back(i);
    }
    if (total < 1 - 1e-12) {
      exits[i] = true;
      frontier.push_back(i);
    }
  }
  while (!frontier.empty()) {
    const std::size_t j = frontier.back();
    frontier.pop_back();
    for (std::size_t i : into[j]) {
      if (!exits[i]) {
        exits[i] = true;
        frontier.push_back(i);
      }
    }
  }
  for (std::size_t i = 0; i < k; ++i) {
    if (!exits[i]) {
      throw Error(fmt::format("class {} ({}) route", i + 1, classes[i].name), "a cycle",
                  "routing from which jobs can eventually leave the network");
    }
  }
  if (!slotted) {
    double sum = 0;
    for (const auto& c : classes) sum += c.lambda;
    for (const auto& sv : servers) {
      for (double m : sv.mu) sum += m;
    }
    // Rates near the largest double overflow the uniformization constant B (their sum) to
    // infinity, and every event probability rate / B then reads 0: refuse before that.
    if (!std::isfinite(sum)) {
      throw Error("rates", "a sum of all rates beyond the largest double",
                  "rates whose sum (the uniformization constant) is finite");
    }
    if (!std::isfinite(uniformization)) {
      throw Error("uniformization", format_double(uniformization), "a finite B");
    }
    if (uniformization != 0 && uniformization < sum * (1 - 1e-12)) {
      throw Error("uniformization", format_double(uniformization),
                  fmt::format("0 (the default, B = {}) or a B >= the sum of all rates", sum));
    }
    if (sum <= 0) throw Error("rates", "all zero", "some positive rate");
  }
  if (uniformization < 0) throw Error("uniformization", format_double(uniformization), ">= 0");
  for (const auto& g : exclusive) {
    if (g.size() < 2)
      throw Error("exclusive", std::to_string(g.size()) + " classes",
                  "groups of at least 2 classes");
    for (std::size_t c : g) {
      if (c >= k) throw Error("exclusive", std::to_string(c + 1), fmt::format("classes 1..{}", k));
    }
  }
}

NetworkSpec parse_network_toml(std::string_view text_in, const std::string& source) {
  toml::table doc;
  try {
    doc = toml::parse(text_in, source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}: {}", source, e.source().begin.line, e.description()));
  }
  only_keys(source, doc,
            {"name", "description", "time", "slot_order", "reward", "uniformization", "class",
             "server", "exclusive"},
            "the network");
  NetworkSpec spec;
  if (auto n = doc.get("name")) spec.name = text(source, *n, "name");
  if (auto n = doc.get("description")) spec.description = text(source, *n, "description");
  if (auto n = doc.get("time")) {
    std::string t = text(source, *n, "time");
    if (t == "slotted") {
      spec.time = TimeModel::kSlotted;
    } else if (t == "uniformized") {
      spec.time = TimeModel::kUniformized;
    } else {
      throw Error(fmt::format("{}: time", at(source, *n)), t, "slotted or uniformized");
    }
  }
  if (auto n = doc.get("slot_order")) {
    spec.slot_order =
        parse_slot_order(at(source, *n) + ": slot_order", text(source, *n, "slot_order"));
  }
  if (auto n = doc.get("reward")) {
    spec.reward = parse_reward_kind(at(source, *n) + ": reward", text(source, *n, "reward"));
  }
  if (auto n = doc.get("uniformization"))
    spec.uniformization = number(source, *n, "uniformization");
  const toml::array* classes = doc.get("class") ? doc.get("class")->as_array() : nullptr;
  const toml::array* servers = doc.get("server") ? doc.get("server")->as_array() : nullptr;
  if (!classes || !classes->is_array_of_tables() || classes->empty()) {
    throw Error(fmt::format("{}: a network needs [[class]] tables", source));
  }
  if (!servers || !servers->is_array_of_tables() || servers->empty()) {
    throw Error(fmt::format("{}: a network needs [[server]] tables", source));
  }
  const std::size_t k = classes->size();
  // Routing is stored as a dense K x K matrix: refuse before allocating it.
  if (k > NetworkSpec::kMaxClasses) {
    throw Error(fmt::format("{}: class", source), fmt::format("{} classes", k),
                fmt::format("at most {} classes", NetworkSpec::kMaxClasses));
  }
  for (std::size_t i = 0; i < k; ++i) {
    const toml::table& t = *classes->get(i)->as_table();
    const std::string where = fmt::format("[[class]] {}", i + 1);
    only_keys(source, t, {"name", "lambda", "next", "route", "cost", "init"}, where);
    NetworkClass c;
    c.name = t.get("name") ? text(source, *t.get("name"), "name") : fmt::format("k{}", i + 1);
    if (auto n = t.get("lambda")) c.lambda = number(source, *n, "lambda");
    if (auto n = t.get("cost")) c.cost = number(source, *n, "cost");
    if (auto n = t.get("init")) c.init = number(source, *n, "init");
    c.route.assign(k, 0.0);
    if (t.get("next") && t.get("route")) {
      throw Error(fmt::format("{}: {} has both 'next' and 'route'; give one",
                              at(source, *t.get("route")), where));
    }
    if (auto n = t.get("next")) {
      double next = number(source, *n, "next");
      if (next != std::floor(next) || next < 0 || next > static_cast<double>(k)) {
        throw Error(fmt::format("{}: next", at(source, *n)), format_double(next),
                    fmt::format("0 (exit) or a class 1..{}", k));
      }
      if (next > 0) c.route[static_cast<std::size_t>(next) - 1] = 1.0;
    }
    if (auto n = t.get("route")) {
      c.route = numbers(source, *n, "route");
      if (c.route.size() != k) {
        throw Error(fmt::format("{}: route", at(source, *n)), format_double_list(c.route),
                    fmt::format("{} probabilities, one per class", k));
      }
    }
    spec.classes.push_back(std::move(c));
  }
  for (std::size_t s = 0; s < servers->size(); ++s) {
    const toml::table& t = *servers->get(s)->as_table();
    const std::string where = fmt::format("[[server]] {}", s + 1);
    only_keys(source, t, {"name", "mu"}, where);
    NetworkServer sv;
    sv.name = t.get("name") ? text(source, *t.get("name"), "name") : fmt::format("s{}", s + 1);
    if (!t.get("mu"))
      throw Error(fmt::format("{}: {} needs 'mu' (one rate per class)", source, where));
    sv.mu = numbers(source, *t.get("mu"), "mu");
    spec.servers.push_back(std::move(sv));
  }
  if (auto n = doc.get("exclusive")) {
    const toml::array* groups = n->as_array();
    if (!groups)
      throw Error(fmt::format("{}: 'exclusive' must be an array of class lists", at(source, *n)));
    for (const auto& g : *groups) {
      std::vector<std::size_t> group;
      for (double c : numbers(source, g, "exclusive")) {
        if (c != std::floor(c) || c < 1 || c > static_cast<double>(k)) {
          throw Error(fmt::format("{}: exclusive", at(source, g)), format_double(c),
                      fmt::format("classes 1..{}", k));
        }
        group.push_back(static_cast<std::size_t>(c) - 1);
      }
      spec.exclusive.push_back(std::move(group));
    }
  }
  spec.validate();
  return spec;
}

std::string NetworkSpec::to_toml() const {
  std::string out;
  out += fmt::format("name = {}\n", quoted(name));
  if (!description.empty()) out += fmt::format("description = {}\n", quoted(description));
  out += fmt::format("time = \"{}\"\n", time == TimeModel::kSlotted ? "slotted" : "uniformized");
  out += fmt::format("slot_order = \"{}\"\n", to_string(slot_order));
  out += fmt::format("reward = \"{}\"\n", to_string(reward));
  if (uniformization > 0)
    out += fmt::format("uniformization = {}\n", format_double(uniformization));
  auto list = [](const std::vector<double>& xs) {
    std::string s = "[";
    for (std::size_t i = 0; i < xs.size(); ++i) s += (i ? ", " : "") + format_double(xs[i]);
    return s + "]";
  };
  if (!exclusive.empty()) {
    out += "exclusive = [";
    for (std::size_t g = 0; g < exclusive.size(); ++g) {
      std::vector<double> one;
      for (std::size_t c : exclusive[g]) one.push_back(static_cast<double>(c + 1));
      out += (g ? ", " : "") + list(one);
    }
    out += "]\n";
  }
  for (const auto& c : classes) {
    out += fmt::format("\n[[class]]\nname = {}\nlambda = {}\nroute = {}\ncost = {}\ninit = {}\n",
                       quoted(c.name), format_double(c.lambda), list(c.route),
                       format_double(c.cost), format_double(c.init));
  }
  for (const auto& s : servers) {
    out += fmt::format("\n[[server]]\nname = {}\nmu = {}\n", quoted(s.name), list(s.mu));
  }
  return out;
}

std::vector<std::string> builtin_network_names() {
  std::vector<std::string> names;
  for (const auto& [name, text] : builtin_network_sources()) names.emplace_back(name);
  return names;
}

NetworkSpec load_network(const std::string& name_or_file) {
  for (const auto& [name, body] : builtin_network_sources()) {
    if (name == name_or_file)
      return parse_network_toml(body, "networks/" + std::string(name) + ".toml");
  }
  std::error_code ec;
  if (std::filesystem::is_directory(name_or_file, ec)) {
    throw Error("network", name_or_file,
                "a built-in network name or a TOML file (this is a directory)");
  }
  std::ifstream in(name_or_file);
  if (!in) {
    std::string names;
    for (const auto& n : builtin_network_names()) names += (names.empty() ? "" : ", ") + n;
    throw Error("network", name_or_file,
                "a built-in network (" + names + ") or a readable TOML file");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_network_toml(ss.str(), name_or_file);
}

namespace {

// Solves (I - R_SS^T) a_S = b for the classes of one strongly connected component S.
// Small components by Gaussian elimination with partial pivoting (validate() guarantees that
// jobs leave, so the matrix is nonsingular); large ones by Gauss-Seidel on a = b + R^T a, which
// converges because R_SS is substochastic with spectral radius below 1.
void solve_component(const NetworkSpec& spec, const std::vector<std::size_t>& comp,
                     const std::vector<std::size_t>& position, std::vector<double>& a,
                     const std::vector<double>& b) {
  const std::size_t m = comp.size();
  if (m == 0) return;
  if (m <= 400) {
    const auto n = static_cast<unsigned>(m);  // small: keeps the sizes below in plain range
    std::vector<double> g(static_cast<std::size_t>(n) * (n + 1), 0.0);
    auto at = [&](std::size_t r, std::size_t c) -> double& { return g[r * (n + 1) + c]; };
    for (std::size_t r = 0; r < n; ++r) {
      for (std::size_t c = 0; c < n; ++c) {
        at(r, c) = (r == c ? 1.0 : 0.0) - spec.classes[comp[c]].route[comp[r]];
      }
      at(r, n) = b[comp[r]];
    }
    for (std::size_t col = 0; col < n; ++col) {
      std::size_t pivot = col;
      for (std::size_t r = col + 1; r < n; ++r) {
        if (std::fabs(at(r, col)) > std::fabs(at(pivot, col))) pivot = r;
      }
      if (pivot != col) {
        for (std::size_t c = 0; c <= n; ++c) std::swap(at(col, c), at(pivot, c));
      }
      for (std::size_t r = 0; r < n; ++r) {
        if (r == col || at(r, col) == 0) continue;
        const double f = at(r, col) / at(col, col);
        for (std::size_t c = col; c <= n; ++c) at(r, c) -= f * at(col, c);
      }
    }
    for (std::size_t r = 0; r < n; ++r) a[comp[r]] = at(r, n) / at(r, r);
    return;
  }
  // Incoming edges within the component, sparse.
  std::vector<std::vector<std::pair<std::size_t, double>>> in(m);
  for (std::size_t r = 0; r < m; ++r) {
    for (std::size_t j = 0; j < spec.num_classes(); ++j) {
      const double p = spec.classes[comp[r]].route[j];
      if (p > 0 && position[j] < m && comp[position[j]] == j) in[position[j]].push_back({r, p});
    }
  }
  for (std::size_t r = 0; r < m; ++r) a[comp[r]] = b[comp[r]];
  // Until no flow changes in its 14th digit (every flow, not only the largest: a small flow far
  // down a route is as much a result as the first).
  for (int sweep = 0; sweep < 1000000; ++sweep) {
    bool settled = true;
    for (std::size_t r = 0; r < m; ++r) {
      double x = b[comp[r]];
      for (const auto& [from, p] : in[r]) x += p * a[comp[from]];
      settled = settled && std::fabs(x - a[comp[r]]) <= 1e-14 * std::fabs(x);
      a[comp[r]] = x;
    }
    if (settled) return;
  }
  throw Error("route", fmt::format("a cycle of {} classes", m),
              "routing whose flows the iterative solve can settle (jobs leave too rarely)");
}

}  // namespace

TrafficReport traffic_equations(const NetworkSpec& spec) {
  const std::size_t k = spec.num_classes();
  // a = lambda + R^T a, one strongly connected component of the routing graph at a time in
  // topological order (Tarjan's algorithm, iterative): a chain of K classes costs O(K^2) to read
  // the dense rows and O(K) to solve, not the O(K^3) of one elimination over all classes.
  std::vector<std::vector<std::size_t>> out(k);
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = 0; j < k; ++j) {
      if (spec.classes[i].route[j] > 0) out[i].push_back(j);
    }
  }
  const std::size_t none = k;
  std::vector<std::size_t> index(k, none), low(k, 0), stack, comp_of(k, none);
  std::vector<bool> on_stack(k, false);
  std::vector<std::vector<std::size_t>> comps;  // in reverse topological order
  std::size_t counter = 0;
  for (std::size_t root = 0; root < k; ++root) {
    if (index[root] != none) continue;
    std::vector<std::pair<std::size_t, std::size_t>> call{{root, 0}};
    index[root] = low[root] = counter++;
    stack.push_back(root);
    on_stack[root] = true;
    while (!call.empty()) {
      auto& [v, e] = call.back();
      if (e < out[v].size()) {
        const std::size_t w = out[v][e++];
        if (index[w] == none) {
          index[w] = low[w] = counter++;
          stack.push_back(w);
          on_stack[w] = true;
          call.push_back({w, 0});
        } else if (on_stack[w]) {
          low[v] = std::min(low[v], index[w]);
        }
        continue;
      }
      if (low[v] == index[v]) {
        std::vector<std::size_t> comp;
        std::size_t w = none;
        do {
          w = stack.back();
          stack.pop_back();
          on_stack[w] = false;
          comp_of[w] = comps.size();
          comp.push_back(w);
        } while (w != v);
        comps.push_back(std::move(comp));
      }
      const std::size_t done = v;
      call.pop_back();
      if (!call.empty()) low[call.back().first] = std::min(low[call.back().first], low[done]);
    }
  }
  std::vector<double> a(k, 0.0), b(k, 0.0);
  std::vector<std::size_t> position(k, none);
  for (std::size_t i = 0; i < k; ++i) b[i] = spec.classes[i].lambda;
  for (std::size_t c = comps.size(); c-- > 0;) {  // sources first
    auto& comp = comps[c];
    std::sort(comp.begin(), comp.end());  // routes mostly run forward: sweeps follow them
    for (std::size_t r = 0; r < comp.size(); ++r) position[comp[r]] = r;
    solve_component(spec, comp, position, a, b);
    for (std::size_t i : comp) {
      for (std::size_t j : out[i]) {
        if (comp_of[j] != c) b[j] += spec.classes[i].route[j] * a[i];
      }
    }
  }
  TrafficReport rep;
  rep.arrival = a;
  rep.load.assign(spec.num_servers(), 0.0);
  for (std::size_t c = 0; c < k; ++c) {
    std::size_t servers = 0, only = 0;
    for (std::size_t s = 0; s < spec.num_servers(); ++s) {
      if (spec.servers[s].mu[c] > 0) {
        ++servers;
        only = s;
      }
    }
    if (servers == 1) {
      rep.load[only] += rep.arrival[c] / spec.servers[only].mu[c];
    } else {
      rep.flexible.push_back(c);
    }
  }
  return rep;
}

}  // namespace stablerl
