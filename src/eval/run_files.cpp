#include "stablerl/eval/run_files.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "stablerl/core/error.hpp"

namespace stablerl {
namespace {

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    out.push_back(line.substr(start, comma == std::string_view::npos ? comma : comma - start));
    if (comma == std::string_view::npos) return out;
    start = comma + 1;
  }
}

template <class T>
bool parse_integer(std::string_view s, T& out) {
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && ec == std::errc() && ptr == s.data() + s.size();
}

bool parse_finite(std::string_view s, double& out) {
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && ec == std::errc() && ptr == s.data() + s.size() && std::isfinite(out);
}

std::string slurp(const std::filesystem::path& path, const char* what) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw Error(what, path.string(), "a readable file (this is a directory)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(what, path.string(), "a readable file (is this a stablerl run folder?)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const nlohmann::json* find(const nlohmann::json& doc, std::string_view path) {
  const nlohmann::json* node = &doc;
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t dot = std::min(path.find('.', start), path.size());
    const std::string key(path.substr(start, dot - start));
    if (!node->is_object()) return nullptr;
    auto it = node->find(key);
    if (it == node->end()) return nullptr;
    node = &*it;
    start = dot + 1;
  }
  return node;
}

[[noreturn]] void bad_key(std::string_view path, const std::string& source, const char* want) {
  throw Error(fmt::format("{}: key '{}' is missing or not {} (is this a stablerl file?)", source,
                          path, want));
}

}  // namespace

TrajectoryTable parse_trajectory_csv(std::string_view text, const std::string& source) {
  TrajectoryTable tt;
  std::size_t line_no = 0, start = 0;
  auto next_line = [&](std::string_view& line) {
    if (start >= text.size()) return false;
    const std::size_t end = std::min(text.find('\n', start), text.size());
    line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    start = end + 1;
    ++line_no;
    return true;
  };
  std::string_view line;
  if (!next_line(line)) throw Error(fmt::format("{}: empty file, no trajectory header", source));
  for (std::string_view c : split(line)) tt.columns.emplace_back(c);
  tt.delta_column = tt.columns.size();
  for (std::size_t i = 0; i < tt.columns.size(); ++i) {
    const std::string& c = tt.columns[i];
    std::size_t k = 0;
    if (c.size() > 1 && c[0] == 'q' && parse_integer(std::string_view(c).substr(1), k)) {
      tt.queue_columns.push_back(i);
    }
    if (c == "delta") tt.delta_column = i;
  }
  if (tt.columns.size() < 3 || tt.columns[0] != "rep" || tt.columns[1] != "t" ||
      tt.queue_columns.empty()) {
    throw Error(fmt::format("{}:1: not a stablerl trajectory header (rep,t,q1,...)", source));
  }
  std::vector<std::string_view> f;
  while (next_line(line)) {
    if (line.empty()) continue;
    f = split(line);
    if (f.size() != tt.columns.size()) {
      throw Error(fmt::format("{}:{}: {} fields where the header has {}", source, line_no, f.size(),
                              tt.columns.size()));
    }
    std::uint32_t rep = 0;
    std::uint64_t t = 0;
    if (!parse_integer(f[0], rep) || rep >= (1u << 31)) {
      throw Error(fmt::format("{}:{}: rep '{}' is not a replication index in [0, 2^31)", source,
                              line_no, f[0]));
    }
    if (!parse_integer(f[1], t)) {
      throw Error(
          fmt::format("{}:{}: t '{}' is not a step (an integer >= 0)", source, line_no, f[1]));
    }
    double l1 = 0;
    for (std::size_t i : tt.queue_columns) {
      double x = 0;
      if (!parse_finite(f[i], x)) {
        throw Error(fmt::format("{}:{}: {} '{}' is not a finite number", source, line_no,
                                tt.columns[i], f[i]));
      }
      l1 += std::fabs(x);
    }
    if (tt.delta_column < tt.columns.size()) {
      double d = 0;
      if (!parse_finite(f[tt.delta_column], d)) {
        throw Error(fmt::format("{}:{}: delta '{}' is not a finite number", source, line_no,
                                f[tt.delta_column]));
      }
      tt.delta.push_back(d);
    }
    tt.rep.push_back(rep);
    tt.t.push_back(t);
    tt.l1.push_back(l1);
    tt.reps = std::max(tt.reps, rep + 1);
  }
  return tt;
}

TrajectoryTable read_trajectory_csv(const std::filesystem::path& path) {
  return parse_trajectory_csv(slurp(path, "trajectory file"), path.string());
}

nlohmann::json read_json_file(const std::filesystem::path& path) {
  const std::string text = slurp(path, "JSON file");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(fmt::format("{}: not valid JSON: {}", path.string(), e.what()));
  }
}

std::string json_string(const nlohmann::json& doc, std::string_view path,
                        const std::string& source) {
  const nlohmann::json* v = find(doc, path);
  if (!v || !v->is_string()) bad_key(path, source, "a string");
  return v->get<std::string>();
}

double json_number(const nlohmann::json& doc, std::string_view path, const std::string& source) {
  const nlohmann::json* v = find(doc, path);
  if (!v || !v->is_number()) bad_key(path, source, "a number");
  return v->get<double>();
}

const nlohmann::json& json_array(const nlohmann::json& doc, std::string_view path,
                                 const std::string& source) {
  const nlohmann::json* v = find(doc, path);
  if (!v || !v->is_array()) bad_key(path, source, "an array");
  return *v;
}

}  // namespace stablerl
