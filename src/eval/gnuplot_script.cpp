#include "stablerl/eval/gnuplot_script.hpp"

#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {

namespace fs = std::filesystem;

namespace {

// Control characters (newlines, escapes, NUL) become '?'; with keep_tabs, tabs stay.
void replace_controls(std::string& s, bool keep_tabs) {
  for (char& c : s) {
    const auto u = static_cast<unsigned char>(c);
    if ((u < 0x20 && !(keep_tabs && c == '\t')) || u == 0x7F) c = '?';
  }
}

}  // namespace

std::string plot_label(std::string_view text, std::size_t max_bytes) {
  std::size_t keep = std::min(text.size(), max_bytes);
  // A cut just before a continuation byte (10xxxxxx) split a UTF-8 character: drop all of it.
  while (keep > 0 && keep < text.size() &&
         (static_cast<unsigned char>(text[keep]) & 0xC0) == 0x80) {
    --keep;
  }
  std::string s(text.substr(0, keep));
  replace_controls(s, false);
  return s;
}

std::string_view gnuplot_label_function() {
  return "label(s, i) = i <= 1 ? (strstrt(s, \"\\t\") ? s[1:strstrt(s, \"\\t\") - 1] : s) : "
         "label(s[strstrt(s, \"\\t\") + 1:], i - 1)\n";
}

std::string join_plot_labels(const std::vector<std::string>& labels) {
  std::string out;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (i) out += '\t';
    out += plot_label(labels[i]);
  }
  return out;
}

bool gnuplot_available() {
  const char* path = std::getenv("PATH");
  std::string_view rest = path ? path : "";
  while (true) {
    const std::size_t colon = rest.find(':');
    const std::string dir(rest.substr(0, colon));
    const fs::path exe = fs::path(dir.empty() ? "." : dir) / "gnuplot";
    if (::access(exe.c_str(), X_OK) == 0) return true;
    if (colon == std::string_view::npos) return false;
    rest.remove_prefix(colon + 1);
  }
}

void render_gnuplot(const fs::path& folder, const std::string& file_name,
                    const GnuplotScript& script) {
  if (script.args.size() > 9) {
    throw Error(fmt::format("plot: {} takes {} arguments; gnuplot passes at most 9", file_name,
                            script.args.size()));
  }
  write_file_atomic(folder / file_name, script.code);
  int out[2];
  if (::pipe(out) != 0) throw Error("plot: cannot create a pipe for gnuplot");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addchdir_np(&actions, folder.c_str());
  posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, out[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, out[0]);
  std::vector<std::string> words = {"gnuplot", "-c", file_name};
  for (std::string a : script.args) {
    // argv ends at NUL; tabs stay (they separate label(s, i)'s labels), other controls go.
    replace_controls(a, true);
    // Linux caps one argv string at 128 KiB.
    if (a.size() > 100000) {
      throw Error(fmt::format("plot: {} passes {} bytes of labels; at most 100000 fit", file_name,
                              a.size()));
    }
    words.push_back(std::move(a));
  }
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out[1]);
  if (rc != 0) {
    ::close(out[0]);
    throw Error(rc == ENOENT
                    ? std::string("plot: gnuplot is not installed (scripts/install-deps.sh "
                                  "installs gnuplot-nox)")
                    : fmt::format("plot: cannot start gnuplot: {}", std::strerror(rc)));
  }
  std::string text;
  char buf[512];
  for (ssize_t n; (n = ::read(out[0], buf, sizeof buf)) != 0;) {
    if (n < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (text.size() < 64 * 1024) text.append(buf, static_cast<std::size_t>(n));
  }
  ::close(out[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw Error("plot: gnuplot failed on " + (folder / file_name).string() + ": " + text);
  }
}

}  // namespace stablerl
