#pragma once

#include <cstdio>
#include <stdexcept>
#include <string>

namespace scm {

// The options structs' Check(): one condition per field, and a message that
// names the struct, the field, its value and the rule, e.g.
// "pose: ransac_reproj_px = nan, must be > 0".
// Throws std::invalid_argument unless ok.
inline void RequireOption(bool ok, const char* scope, const char* field,
                          double value, const char* rule) {
  if (ok) return;
  char text[64];
  std::snprintf(text, sizeof(text), "%g", value);
  throw std::invalid_argument(std::string(scope) + ": " + field + " = " + text +
                              ", must be " + rule);
}

}  // namespace scm
