#pragma once
// How the CLI tests run the stablerl command: as a child process started with an argv vector
// (no shell), in the foreground or the background, with its output captured.

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace stablerl::testing {

struct Outcome {
  int status;
  std::string output;  // stdout and stderr together
};

// Splits a command line into words the way a shell would for these tests' needs: blanks
// separate words, single quotes group (and '' is an empty word). The command then starts with an
// argv vector and no shell, as stablerl starts its own helpers.
inline std::vector<std::string> words(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool in_word = false, quoted = false;
  for (char c : line) {
    if (quoted) {
      if (c == '\'') {
        quoted = false;
      } else {
        cur += c;
      }
    } else if (c == '\'') {
      quoted = in_word = true;
    } else if (c == ' ') {
      if (in_word) out.push_back(cur);
      cur.clear();
      in_word = false;
    } else {
      cur += c;
      in_word = true;
    }
  }
  if (in_word) out.push_back(cur);
  return out;
}

// What the child's stderr joins: the captured output, or nothing (/dev/null).
enum class Stderr { kCaptured, kDiscarded };

// Any program with an argv vector (argv[0] its path).
inline Outcome run_program(std::vector<std::string> all, const char* cwd = nullptr,
                           Stderr err = Stderr::kCaptured) {
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  int fds[2];
  if (::pipe(fds) != 0) return {-1, "pipe failed"};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (cwd) posix_spawn_file_actions_addchdir_np(&actions, cwd);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
  if (err == Stderr::kCaptured) {
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
  } else {
    posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  }
  posix_spawn_file_actions_addclose(&actions, fds[0]);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, all[0].c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  std::string out;
  std::array<char, 4096> buf{};
  for (ssize_t n; (n = ::read(fds[0], buf.data(), buf.size())) > 0;) {
    out.append(buf.data(), static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (rc != 0) return {-1, "spawn failed"};
  int status = 0;
  ::waitpid(pid, &status, 0);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

inline Outcome run_argv(const std::vector<std::string>& args, const char* cwd = nullptr) {
  std::vector<std::string> all{STABLERL_BIN};
  all.insert(all.end(), args.begin(), args.end());
  return run_program(all, cwd);
}

inline Outcome run(const std::string& args) {
  return run_argv(words(args));
}

inline std::filesystem::path fresh_dir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(dir);
  return dir;
}

inline std::filesystem::path write_file(const std::string& name, const std::string& text) {
  auto p = std::filesystem::temp_directory_path() / name;
  std::ofstream(p) << text;
  return p;
}

// A stablerl process running in the background, for the signal tests.
struct Background {
  pid_t pid = 0;
  int out = -1;
  std::string read_all() {
    std::string text;
    std::array<char, 4096> buf{};
    for (ssize_t n; (n = ::read(out, buf.data(), buf.size())) > 0;) {
      text.append(buf.data(), static_cast<std::size_t>(n));
    }
    ::close(out);
    return text;
  }
  int wait() {
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

inline Background start(const std::string& args) {
  std::vector<std::string> all{STABLERL_BIN};
  for (auto& w : words(args)) all.push_back(w);
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, fds[0]);
  Background b;
  EXPECT_EQ(posix_spawn(&b.pid, STABLERL_BIN, &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  b.out = fds[0];
  return b;
}

// Waits until `path` exists (the run has started), at most ~20 s.
inline bool wait_for(const std::filesystem::path& path) {
  for (int i = 0; i < 400 && !std::filesystem::exists(path); ++i) ::usleep(50000);
  return std::filesystem::exists(path);
}

inline nlohmann::json read_summary(const std::filesystem::path& dir) {
  std::ifstream in(dir / "summary.json");
  return nlohmann::json::parse(in);
}

}  // namespace stablerl::testing
