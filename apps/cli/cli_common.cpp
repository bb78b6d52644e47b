#include "cli_common.hpp"

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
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

}  // namespace stablerl::cli
