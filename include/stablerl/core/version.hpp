#pragma once
// The library's version, recorded in every summary so that a result names what produced it.

namespace stablerl {

/// "MAJOR.MINOR.PATCH" of the stablerl build.
const char* version();

}  // namespace stablerl
