#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/stat.h>
#include <unistd.h>

#include <thread>

#include "stablerl/core/atomic_file.hpp"
#include "stablerl/core/error.hpp"

namespace stablerl {
namespace {

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(AtomicFile, ReplacesWholeAndLeavesNoTemporary) {
  auto dir = std::filesystem::temp_directory_path() / "stablerl_atomic_test";
  std::filesystem::remove_all(dir);
  ensure_directory("--out", dir);
  write_file_atomic(dir / "a.txt", "first");
  write_file_atomic(dir / "a.txt", "second");
  EXPECT_EQ(slurp(dir / "a.txt"), "second");
  std::size_t files = 0;
  for ([[maybe_unused]] auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, FailureKeepsTheEarlierFile) {
  auto dir = std::filesystem::temp_directory_path() / "stablerl_atomic_test2";
  std::filesystem::remove_all(dir);
  ensure_directory("--out", dir);
  write_file_atomic(dir / "keep.txt", "kept");
  // A folder where the temporary file should go cannot be opened as a file.
  std::filesystem::create_directories(dir / ("keep.txt.tmp." + std::to_string(::getpid())));
  EXPECT_THROW(write_file_atomic(dir / "keep.txt", "lost"), Error);
  EXPECT_EQ(slurp(dir / "keep.txt"), "kept");
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, WritesIntoAFifoInsteadOfReplacingIt) {
  auto fifo = std::filesystem::temp_directory_path() / "stablerl_atomic_fifo";
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string received;
  std::thread reader([&] { received = slurp(fifo); });
  write_file_atomic(fifo, "through the pipe");
  reader.join();
  EXPECT_EQ(received, "through the pipe");
  EXPECT_TRUE(std::filesystem::is_fifo(fifo)) << "the FIFO was replaced by a regular file";
  std::filesystem::remove(fifo);
}

TEST(AtomicFile, RefusesADirectoryAndFollowsALinkToAFile) {
  auto dir = std::filesystem::temp_directory_path() / "stablerl_atomic_test3";
  std::filesystem::remove_all(dir);
  ensure_directory("--out", dir / "sub");
  EXPECT_THROW(write_file_atomic(dir / "sub", "x"), Error);
  EXPECT_TRUE(std::filesystem::is_directory(dir / "sub"));
  write_file_atomic(dir / "target.txt", "old");
  std::filesystem::create_symlink(dir / "target.txt", dir / "link.txt");
  write_file_atomic(dir / "link.txt", "new");
  EXPECT_TRUE(std::filesystem::is_symlink(dir / "link.txt"));
  EXPECT_EQ(slurp(dir / "target.txt"), "new");
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, UnusableFolderNamesTheOption) {
  auto file = std::filesystem::temp_directory_path() / "stablerl_atomic_plainfile";
  write_file_atomic(file, "x");
  try {
    ensure_directory("--out", file / "sub");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "--out");
  }
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace stablerl
