#pragma once
// Memory guards (DESIGN.md section 4b: guards run before allocation). Components estimate the
// bytes they will hold from their parameters alone, overflow-safe in doubles; a run adds them up
// and refuses, before allocating, what exceeds its limit.

#include <string>
#include <string_view>

namespace stablerl {

/// Physical memory of this machine in bytes (0 when the system does not say).
double physical_memory_bytes();
/// The default memory limit of a run: half the physical memory (8 GiB when unknown).
double default_memory_limit();
/// "1.25 GB", "36 MB", "512 B".
std::string format_bytes(double bytes);

/// Throws stablerl::Error naming `field` when `bytes` (what `what` would hold) exceeds
/// `limit`: "FIELD: got '59.5 GB for WHAT', allowed: at most the memory limit, 12.6 GB ...".
void check_memory(std::string_view field, double bytes, double limit, std::string_view what);

}  // namespace stablerl
