#include "stablerl/core/memory.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include "stablerl/core/error.hpp"

namespace stablerl {

double physical_memory_bytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), size = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || size <= 0) return 0;
  return static_cast<double>(pages) * static_cast<double>(size);
}

double default_memory_limit() {
  const double physical = physical_memory_bytes();
  return physical > 0 ? physical / 2 : 8.0 * (1ull << 30);
}

std::string format_bytes(double bytes) {
  if (!(bytes < 1e300)) return "more than 1e300 B";
  if (bytes >= 1e9) return fmt::format("{:.3g} GB", bytes / 1e9);
  if (bytes >= 1e6) return fmt::format("{:.3g} MB", bytes / 1e6);
  if (bytes >= 1e3) return fmt::format("{:.3g} kB", bytes / 1e3);
  return fmt::format("{:.0f} B", bytes);
}

void check_memory(std::string_view field, double bytes, double limit, std::string_view what) {
  if (bytes <= limit) return;
  throw Error(std::string(field), fmt::format("{} for {}", format_bytes(bytes), what),
              fmt::format("at most the memory limit, {} (default: half the physical memory, {}); "
                          "lower the parameters or raise the limit",
                          format_bytes(limit), format_bytes(default_memory_limit())));
}

}  // namespace stablerl
