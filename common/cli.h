#pragma once

// What every command-line tool of the project shares: how it starts and ends
// (one exit-code rule) and the checks of numeric option values. Used by the
// *_main.cc files only; not installed.

#include <cmath>
#include <string>

#include <CLI/CLI.hpp>

namespace scm {

// Runs a tool's body the same way for every tool:
// - SIGPIPE is ignored, so a closed pipe (`scm-detect ... | head`) is a
//   write error that is reported, not a silent death;
// - an exception that escapes the body is "NAME: error: WHAT", exit 1;
// - standard output is flushed and checked at the end: when a write to it
//   failed (a full disk, /dev/full, a closed pipe) and the body returned 0,
//   the tool says so and exits 1 (a body that failed has given its reason).
// Exit codes: 0 success, 1 failure (a file, the data, a write), 2 a bad
// command line (an unknown option, a value out of range).
int RunTool(const char* name, int (*body)(int, char**), int argc, char** argv);

// Option checks that accept only finite numbers (CLI11's own range checks
// let "inf" and "nan" through): a bad value is a usage error, exit 2, with a
// message naming the option.
inline const CLI::Validator& FiniteNumber() {
  static const CLI::Validator v(
      [](std::string& text) -> std::string {
        double x;
        if (!CLI::detail::lexical_cast(text, x) || !std::isfinite(x))
          return "must be a finite number, got '" + text + "'";
        return std::string();
      },
      "FINITE");
  return v;
}

inline const CLI::Validator& PositiveFinite() {
  static const CLI::Validator v(
      [](std::string& text) -> std::string {
        double x;
        if (!CLI::detail::lexical_cast(text, x) || !std::isfinite(x) ||
            !(x > 0))
          return "must be a positive finite number, got '" + text + "'";
        return std::string();
      },
      "POSITIVE");
  return v;
}

inline const CLI::Validator& NonNegativeFinite() {
  static const CLI::Validator v(
      [](std::string& text) -> std::string {
        double x;
        if (!CLI::detail::lexical_cast(text, x) || !std::isfinite(x) ||
            !(x >= 0))
          return "must be a finite number of 0 or more, got '" + text + "'";
        return std::string();
      },
      "NONNEGATIVE");
  return v;
}

}  // namespace scm
