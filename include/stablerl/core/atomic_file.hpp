#pragma once
// Output files are written to a temporary file in the same folder and renamed into place, so a
// reader (or a crash) never sees a half-written result and an earlier file is replaced whole.

#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string_view>

namespace stablerl {

/// Writes what `fill` streams to `path` atomically; throws stablerl::Error (with the system's
/// reason) on any I/O failure, leaving an existing file at `path` untouched. A character device
/// or FIFO at `path` (/dev/stdout, a pipe) is written in place and never replaced; a symbolic
/// link to a regular file replaces the file, not the link; a directory or other special file is
/// refused.
void write_file_atomic(const std::filesystem::path& path,
                       const std::function<void(std::ostream&)>& fill);
/// Convenience overload for a string.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

/// Creates `dir` (and parents) or throws stablerl::Error naming the option `field`.
void ensure_directory(std::string_view field, const std::filesystem::path& dir);

}  // namespace stablerl
