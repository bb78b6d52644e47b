#include "stablerl/core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <ostream>
#include <sstream>
#include <system_error>

#include "stablerl/core/error.hpp"

namespace stablerl {
namespace fs = std::filesystem;

namespace {

std::string reason() {
  return std::strerror(errno);
}

// Streams straight into a character device or a FIFO (/dev/stdout, a pipe): such a file cannot
// be replaced by a rename, and must never be (as root, renaming over /dev/null would replace it
// with a regular file).
void write_in_place(const fs::path& path, const std::function<void(std::ostream&)>& fill) {
  std::ostringstream buffer;
  fill(buffer);
  const std::string text = buffer.str();
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open '" + path.string() + "' for writing: " + reason());
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = reason();
      ::close(fd);
      throw Error("write to '" + path.string() + "' failed: " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
}

}  // namespace

void write_file_atomic(const fs::path& given, const std::function<void(std::ostream&)>& fill) {
  fs::path path = given;
  struct stat st {};
  if (::stat(given.c_str(), &st) == 0) {
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
      write_in_place(given, fill);
      return;
    }
    if (!S_ISREG(st.st_mode)) {
      throw Error("output file", given.string(),
                  std::string("a regular file, a character device (/dev/stdout) or a FIFO; this "
                              "is a ") +
                      (S_ISDIR(st.st_mode) ? "directory" : "special file"));
    }
    // A symbolic link to a regular file: replace the file it names, not the link.
    std::error_code ec;
    if (fs::is_symlink(fs::symlink_status(given, ec))) path = fs::canonical(given, ec);
    if (ec) path = given;
  }
  fs::path tmp = path;
  tmp += ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot open '" + tmp.string() + "' for writing: " + reason());
    fill(out);
    out.flush();
    if (!out) {
      const std::string why = reason();
      std::error_code ignored;
      fs::remove(tmp, ignored);
      throw Error("write to '" + tmp.string() + "' failed (" + why + "; disk full?)");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw Error("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  }
}

void write_file_atomic(const fs::path& path, std::string_view content) {
  write_file_atomic(path, [&](std::ostream& out) {
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
  });
}

void ensure_directory(std::string_view field, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw Error(std::string(field), dir.string(),
                "a folder that exists or can be created (" +
                    (ec ? ec.message() : std::string("a file of that name exists")) + ")");
  }
}

}  // namespace stablerl
