#include "stablerl/planning/quadratic_file.hpp"

#include <fmt/format.h>

#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"
#include "stablerl/core/param_spec.hpp"
#include "stablerl/core/params.hpp"

namespace stablerl {

namespace {

constexpr const char* kFormat = "stablerl-quadratic-policy";
constexpr std::int64_t kVersion = 1;
constexpr std::uintmax_t kMaxBytes = 64u << 20;

// A TOML basic string: quotes, backslashes and control characters escaped.
std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (u < 0x20 || u == 0x7F) {
      out += fmt::format("\\u{:04X}", u);
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string array(const std::vector<double>& xs) {
  std::string out = "[";
  for (std::size_t i = 0; i < xs.size(); ++i) out += (i ? ", " : "") + format_double(xs[i]);
  return out + "]";
}

const std::string& text_of(const ParamMap& p, const char* key, const std::string& field,
                           const std::string& policy) {
  const auto it = p.find(key);
  if (it == p.end()) {
    throw Error(
        field, policy,
        "a quadratic, policy-search or planner policy (it records " + std::string(key) + ")");
  }
  return it->second;
}

}  // namespace

bool saves_quadratic_policy(std::string_view policy_name) {
  return policy_name == "quadratic" || policy_name == "policy-search" || policy_name == "planner";
}

QuadraticPolicyFile quadratic_policy_file(const Model& model, const Policy& policy,
                                          const std::string& field) {
  const ParamMap p = policy.params();
  const std::string name = policy.name();
  if (!saves_quadratic_policy(name)) {
    throw Error(field, name, "a quadratic, policy-search or planner policy (others have no h)");
  }
  // A trained policy records its h as trained_coefficients; one given or loaded as coefficients.
  const bool trained = p.count("trained_coefficients") > 0;
  QuadraticPolicyFile f;
  f.model = format_component_spec(model.name(), model.params());
  f.trained_by = format_component_spec(name, p);
  const std::string& c = text_of(p, trained ? "trained_coefficients" : "coefficients", field, name);
  f.h = QuadraticValue::from_coefficients(model.dim(), parse_double_list("coefficients", c));
  if (p.count("outside")) {
    f.outside =
        OutsideValue{QuadraticValue::from_coefficients(
                         model.dim(), parse_double_list("outside", p.at("outside"))),
                     parse_double("outside_level", text_of(p, "outside_level", field, name))};
  }
  f.work_conserving = text_of(p, "work_conserving", field, name) == "on";
  const std::string greedy = p.count("greedy") ? p.at("greedy") : "auto";
  f.method = parse_greedy_method(greedy).value_or(GreedyMethod::kAuto);
  return f;
}

void save_quadratic_policy(const std::filesystem::path& path, const QuadraticPolicyFile& f,
                           const std::string& field) {
  std::string out = fmt::format(
      "# A trained policy: run it with --policy 'quadratic(file=THIS_FILE)' on the model below.\n"
      "format = {}\nversion = {}\nmodel = {}\ntrained_by = {}\nwork_conserving = {}\n"
      "greedy = {}\ncoefficients = {}\n",
      toml_string(kFormat), kVersion, toml_string(f.model), toml_string(f.trained_by),
      f.work_conserving ? "true" : "false", toml_string(greedy_method_name(f.method)),
      array(f.h.coefficients()));
  if (f.outside) {
    out += fmt::format(
        "outside = {}\noutside_level = {}\n", array(f.outside->h.coefficients()),
        std::isinf(f.outside->level) ? std::string("inf") : format_double(f.outside->level));
  }
  try {
    write_file_atomic(path, out);
  } catch (const Error& e) {
    throw Error(field, path.string(), std::string("a file that can be written (") + e.what() + ")");
  }
}

QuadraticPolicyFile load_quadratic_policy(const std::filesystem::path& path, const Model& model,
                                          const std::string& field) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || !std::filesystem::is_regular_file(path, ec)) {
    throw Error(field, path.string(), "a policy file written by --save-policy (it cannot be read)");
  }
  if (size > kMaxBytes) {
    throw Error(field, path.string(), "a policy file of at most 64 MiB");
  }
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  toml::table doc;
  try {
    doc = toml::parse(text.str(), path.string());
  } catch (const toml::parse_error& e) {
    throw Error(field, path.string(),
                fmt::format("a policy file (line {}: {})", e.source().begin.line, e.description()));
  }
  auto bad = [&](const std::string& what) {
    return Error(field, path.string(), "a policy file written by --save-policy (" + what + ")");
  };
  if (doc["format"].value<std::string>() != std::string(kFormat)) {
    throw bad("format is not '" + std::string(kFormat) + "'");
  }
  if (doc["version"].value<std::int64_t>() != kVersion) {
    throw bad(fmt::format("version is not {}", kVersion));
  }
  QuadraticPolicyFile f;
  const auto model_spec = doc["model"].value<std::string>();
  if (!model_spec) throw bad("no model");
  f.model = *model_spec;
  const std::string here = format_component_spec(model.name(), model.params());
  if (f.model != here) {
    throw Error(field, path.string(),
                fmt::format("a policy trained for this model, {}; the file's was trained for {}",
                            here, f.model));
  }
  f.trained_by = doc["trained_by"].value<std::string>().value_or("");
  const auto wc = doc["work_conserving"].value<bool>();
  if (!wc) throw bad("work_conserving is not true or false");
  f.work_conserving = *wc;
  const std::string greedy = doc["greedy"].value<std::string>().value_or("auto");
  const auto method = parse_greedy_method(greedy);
  if (!method) throw bad("greedy is not auto, closed-form or outcomes");
  f.method = *method;
  auto numbers = [&](const char* key) {
    const toml::array* a = doc[key].as_array();
    if (!a) throw bad(std::string(key) + " is not an array of numbers");
    std::vector<double> xs;
    xs.reserve(a->size());
    for (const auto& n : *a) {
      const auto x = n.value<double>();
      if (!x || !std::isfinite(*x)) throw bad(std::string(key) + " holds a non-finite entry");
      xs.push_back(*x);
    }
    if (xs.size() != QuadraticValue::num_coefficients(model.dim())) {
      throw bad(fmt::format("{} has {} entries, not the {} of this model", key, xs.size(),
                            QuadraticValue::num_coefficients(model.dim())));
    }
    return xs;
  };
  f.h = QuadraticValue::from_coefficients(model.dim(), numbers("coefficients"));
  if (doc.contains("outside")) {
    const auto level = doc["outside_level"].value<double>();
    if (!level || !(*level >= 0)) throw bad("outside_level is not a number >= 0");
    f.outside =
        OutsideValue{QuadraticValue::from_coefficients(model.dim(), numbers("outside")), *level};
  }
  return f;
}

}  // namespace stablerl
