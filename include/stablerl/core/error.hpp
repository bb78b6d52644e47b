#pragma once
// The one exception type for bad input: it always names the field, the offending value and what
// would have been allowed, so that a user can fix the call without reading the source.

#include <stdexcept>
#include <string>

namespace stablerl {

/// Bad input: a parameter, option, file or state the library cannot accept.
class Error : public std::runtime_error {
 public:
  /// field: the option or parameter name; value: what was given; allowed: what is accepted.
  Error(std::string field, std::string value, std::string allowed);
  /// A free-form message, for failures that are not about one field (I/O, a refused budget).
  explicit Error(const std::string& message);

  const std::string& field() const { return field_; }
  const std::string& value() const { return value_; }
  const std::string& allowed() const { return allowed_; }
  /// Whether the error names a field (the three-part form).
  bool has_field() const { return !field_.empty(); }
  /// The same error naming `field` instead (for a caller that spells its fields differently,
  /// e.g. "--H-max" for "H_max").
  Error renamed(std::string field) const { return Error(std::move(field), value_, allowed_); }

 private:
  std::string field_, value_, allowed_;
};

}  // namespace stablerl
