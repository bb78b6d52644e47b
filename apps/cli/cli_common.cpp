#include "cli_common.hpp"

#include <unistd.h>

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <memory>
#include <mutex>
#include <thread>

#include "stablerl/core/error.hpp"
#include "stablerl/core/param_spec.hpp"

namespace stablerl::cli {

std::atomic<bool> g_stop_requested{false};

namespace {
std::atomic<int> g_signal{SIGINT};
void on_stop(int sig) {
  g_signal.store(sig);
  g_stop_requested.store(true);
}
}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
}

int stop_signal() {
  return g_signal.load();
}

std::string command_line(int argc, char** argv) {
  std::string out;
  for (int i = 0; i < argc; ++i) out += (i ? " " : "") + quote_argument(argv[i]);
  return out;
}

void add_set_options(const std::vector<std::string>& set, ParamMap& params) {
  for (const std::string& kv : set) {
    auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw Error("--set", kv, "key=value, e.g. --set p=0.8");
    }
    params[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
}

ParamMap ParamOptions::given() const {
  ParamMap out;
  for (const auto& [name, option] : options) {
    if (option->count() > 0) out[name] = values.at(name);
  }
  return out;
}

CLI::Option* add_param_option(CLI::App& cmd, const ParamDef& def, const std::string& help,
                              bool validate, ParamOptions& into) {
  const std::string name = def.name(), flag = flag_name(name);
  std::string& value = into.values[name];
  CLI::Option* opt = nullptr;
  if (def.type() == ParamType::kBool && validate) {
    opt = cmd.add_flag_function(
        flag, [&value](std::int64_t) { value = "true"; }, help);
  } else {
    opt = cmd.add_option(flag, value, help);
    opt->type_name(validate ? def.type_name() : "VALUE");
    if (validate) {
      opt->check(CLI::Validator(
          [def, flag](std::string& text) -> std::string {
            try {
              def.parse(text, flag);
              return "";
            } catch (const Error& e) {
              return e.what();  // "--lambda[2]: got ..."; main drops CLI11's "--lambda: "
            }
          },
          ""));
    }
  }
  into.options[name] = opt;
  return opt;
}

struct ProgressBar::Impl {
  const std::atomic<std::uint64_t>& done;
  std::uint64_t total;
  std::mutex mu;
  std::condition_variable cv;
  bool finished = false;
  std::thread worker;

  void draw() {
    double f = total ? static_cast<double>(done.load()) / static_cast<double>(total) : 1.0;
    int filled = static_cast<int>(f * 40);
    std::fprintf(stderr, "\r[%-40.*s] %5.1f%%", filled, "########################################",
                 100.0 * f);
    std::fflush(stderr);
  }
};

ProgressBar::ProgressBar(const std::atomic<std::uint64_t>& done, std::uint64_t total)
    : impl_(nullptr) {
  if (!::isatty(STDERR_FILENO)) return;
  impl_ = new Impl{done, total, {}, {}, false, {}};
  impl_->worker = std::thread([this] {
    std::unique_lock lock(impl_->mu);
    while (!impl_->finished) {
      impl_->draw();
      impl_->cv.wait_for(lock, std::chrono::milliseconds(200));
    }
    impl_->draw();
    std::fprintf(stderr, "\n");
  });
}

ProgressBar::~ProgressBar() {
  if (!impl_) return;
  {
    std::lock_guard lock(impl_->mu);
    impl_->finished = true;
  }
  impl_->cv.notify_all();
  impl_->worker.join();
  delete impl_;
}

stablerl::TrainingCallback training_printer() {
  using Clock = std::chrono::steady_clock;
  const bool terminal = ::isatty(STDERR_FILENO);
  struct State {
    Clock::time_point start = Clock::now(), last{};
  };
  auto state = std::make_shared<State>();
  return [terminal, state](const stablerl::TrainingProgress& p) {
    const auto now = Clock::now();
    const bool last = p.fraction >= 1;
    if (!terminal && !last && now - state->last < std::chrono::seconds(10)) return;
    state->last = now;
    const double elapsed = std::chrono::duration<double>(now - state->start).count();
    std::string left = "?";
    if (p.fraction > 0) {
      const auto s = static_cast<long>(elapsed * (1 - p.fraction) / p.fraction);
      left = s >= 3600 ? fmt::format("{}h{:02}m", s / 3600, s / 60 % 60)
             : s >= 60 ? fmt::format("{}m{:02}s", s / 60, s % 60)
                       : fmt::format("{}s", s);
    }
    const std::string best =
        std::isnan(p.best) ? std::string() : fmt::format(", best reward {:.4g} per step", p.best);
    std::fprintf(stderr, "%straining  %s: %.0f%% done%s, %s%s", terminal ? "\r" : "",
                 p.stage.c_str(), 100 * p.fraction, best.c_str(),
                 last       ? fmt::format("{:.1f} s in all", elapsed).c_str()
                 : terminal ? ("about " + left + " left   ").c_str()
                            : ("about " + left + " left").c_str(),
                 terminal && !last ? "" : "\n");
    std::fflush(stderr);
  };
}

}  // namespace stablerl::cli
