#pragma once

// What every command-line tool of the project shares: how it starts and ends
// (one exit-code rule) and the checks of numeric option values. Used by the
// *_main.cc files only; not installed.

#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

namespace scm {

// Runs a tool's body the same way for every tool:
// - OpenCV's decoder limit is set to the project's (SetDecoderPixelLimit);
// - SIGPIPE is ignored, so a closed pipe (`scm-detect ... | head`) is a
//   write error that is reported, not a silent death;
// - an exception that escapes the body is "NAME: error: WHAT", exit 1;
// - standard output is flushed and checked at the end: when a write to it
//   failed (a full disk, /dev/full, a closed pipe) and the body returned 0,
//   the tool says so and exits 1 (a body that failed has given its reason).
// Exit codes: 0 success, 1 failure (a file, the data, a write), 2 a bad
// command line (an unknown option, a value out of range).
int RunTool(const char* name, int (*body)(int, char**), int argc, char** argv);

// Runs `work` and turns what it throws into the exit code, said as
// "NAME: error: WHAT": std::invalid_argument (an option value that a stage
// checks itself) is a usage error, 2; any other exception a failure, 1;
// otherwise work's own code.
int ExitCodeOf(const char* name, const std::function<int()>& work);

// A check of a numeric option: the value must parse, be finite and satisfy
// `ok`; otherwise "must be RULE, got 'TEXT'" (CLI11 names the option).
template <typename Predicate>
CLI::Validator NumberCheck(Predicate ok, const std::string& rule,
                           const std::string& name) {
  return CLI::Validator(
      [ok, rule](std::string& text) -> std::string {
        double x;
        if (!CLI::detail::lexical_cast(text, x) || !std::isfinite(x) || !ok(x))
          return "must be " + rule + ", got '" + text + "'";
        return std::string();
      },
      name);
}

// Option checks that accept only finite numbers (CLI11's own range checks
// let "inf" and "nan" through): a bad value is a usage error, exit 2, with a
// message naming the option.
inline const CLI::Validator& FiniteNumber() {
  static const CLI::Validator v =
      NumberCheck([](double) { return true; }, "a finite number", "FINITE");
  return v;
}

inline const CLI::Validator& PositiveFinite() {
  static const CLI::Validator v = NumberCheck(
      [](double x) { return x > 0; }, "a positive finite number", "POSITIVE");
  return v;
}

inline const CLI::Validator& NonNegativeFinite() {
  static const CLI::Validator v =
      NumberCheck([](double x) { return x >= 0; },
                  "a finite number of 0 or more", "NONNEGATIVE");
  return v;
}

// An option that names one value of an enumeration: `names` pairs each
// accepted name with its value, in the order --help lists them. Any other
// text (the enumeration's numbers too) is a usage error listing the names;
// the default shown is the name of *value as it is.
template <typename Enum>
CLI::Option* AddEnumOption(
    CLI::App& app, const std::string& flag, Enum* value,
    const std::vector<std::pair<std::string, Enum>>& names,
    const std::string& description) {
  std::string initial;
  for (const auto& [name, v] : names) {
    if (v == *value) {
      initial = name;
      break;
    }
  }
  // Transforms run in the reverse order of adding: the name is checked
  // first, then turned into the value (CLI11's CheckedTransformer alone
  // would also accept the numbers).
  return app.add_option(flag, *value, description)
      ->transform(CLI::Transformer(names).description(""))
      ->transform(CLI::IsMember(names))
      ->type_name("TEXT")
      ->default_str(initial);
}

}  // namespace scm
